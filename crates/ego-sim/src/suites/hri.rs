//! Human–robot interaction with one person and with several (the paper's
//! HRI suites): approach, greet, ask, request.

use crate::build::{GARMENTS, TOPS, grid, person_goal, random_person};
use crate::event::EventKind;
use crate::scene::{Gender, Person, Posture};
use crate::task::{Episode, EventRule, SuccessRule, facing};
use ego_rng::Rng;

use super::{PLACES, article, clothing, finish, person_rule, single_room};

const REQUESTS: &[(&str, &str, &str)] = &[
    (
        "give you some flowers",
        "Could you give me some flowers?",
        "flowers",
    ),
    ("give you a cup", "Could you give me a cup?", "cup"),
    (
        "hand you a controller",
        "Could you hand me a controller?",
        "controller",
    ),
    (
        "give you a bottle of water",
        "Could you give me a bottle of water?",
        "bottle",
    ),
    ("hand you the book", "Could you hand me the book?", "book"),
];

pub(super) fn hri_single(rng: &mut Rng) -> Option<Episode> {
    let (mut b, wx, dy, start) = single_room(rng, (6.0, 9.0), (5.0, 7.0));
    let (px, py) = (
        rng.range(wx * 0.5 + 0.3, wx - 1.0),
        rng.range(1.0, dy - 1.0),
    );
    if start.distance_to(px, py) < 2.5 {
        return None;
    }
    let yaw = facing((px, py), (start.x, start.y)).to_degrees() + rng.range(-60.0, 60.0);
    let mut person = random_person(rng, "person", px, py, yaw);
    let task = rng.index(4);
    let (instruction, nla, event) = {
        let who = clothing(&person);
        let pr = person.gender.object_pronoun();
        match task {
            0 => (
                format!("Approach the person with the {who}"),
                String::new(),
                None,
            ),
            1 => (
                format!(
                    "Approach the person with {} {who} and say hi to {pr}",
                    article(&person.top)
                ),
                format!("Say hi to the {}", person.gender.noun()),
                Some(EventRule {
                    kinds: vec![EventKind::Greet],
                    target: Some(person.name.clone()),
                    keywords: vec![],
                }),
            ),
            2 => {
                let place = *rng.pick(PLACES);
                (
                    format!(
                        "Approach the person with {} {who} and ask {pr} the location of the {place}",
                        article(&person.top)
                    ),
                    format!("Ask \"Where is the {place}?\""),
                    Some(EventRule {
                        kinds: vec![EventKind::Ask, EventKind::Speak],
                        target: Some(person.name.clone()),
                        keywords: vec![place.to_string()],
                    }),
                )
            }
            _ => {
                let (ask, say, key) = *rng.pick(REQUESTS);
                person.holding = Some(key.to_string());
                (
                    format!(
                        "Approach the person with {} {who} and ask {pr} to {ask}",
                        article(&person.top)
                    ),
                    format!("Ask \"{say}\""),
                    Some(EventRule {
                        kinds: vec![EventKind::Ask, EventKind::Speak],
                        target: Some(person.name.clone()),
                        keywords: vec![key.to_string()],
                    }),
                )
            }
        }
    };
    b.keep_clear.push((px, py, 1.3));
    b.scene.people.push(person.clone());
    let count = 2 + rng.index(3);
    b.furnish(rng, [0.0, 0.0, wx, dy], count);
    b.decorate(rng, [0.0, 0.0, wx, dy]);
    let g = grid(&b.scene);
    let goal = person_goal(&g, &person, (start.x, start.y))?;
    let task_name = ["approach", "say_hi", "ask_location", "request_item"][task];
    let rule = SuccessRule {
        person: Some(person_rule(&person.name)),
        event,
        region: None,
        max_collisions: None,
    };
    finish(
        b,
        start,
        goal,
        instruction,
        nla,
        rule,
        &[("task", task_name.into())],
    )
}

#[allow(clippy::too_many_lines)] // a generator reads top to bottom as the scene is built
pub(super) fn hri_multi(rng: &mut Rng) -> Option<Episode> {
    let (mut b, wx, dy, mut start) = single_room(rng, (7.0, 9.0), (6.0, 8.0));
    start.y = dy / 2.0 + rng.range(-0.5, 0.5);
    start.yaw = rng.range(-20.0, 20.0).to_radians();
    let attribute = rng.index(6);
    let n = if matches!(attribute, 3 | 4) {
        2
    } else {
        2 + rng.index(2)
    };
    let row_x = start.x + rng.range(3.0, 4.5);
    if row_x > wx - 1.0 {
        return None;
    }
    let spacing = rng.range(1.5, 1.9);
    let cy = dy / 2.0 + rng.range(-0.4, 0.4);
    let target = rng.index(n);
    let mut people: Vec<Person> = Vec::new();
    let mut tops: Vec<&str> = TOPS.to_vec();
    rng.shuffle(&mut tops);
    for (k, top) in tops.iter().take(n).enumerate() {
        let y = cy + (k as f64 - (n - 1) as f64 / 2.0) * spacing;
        let x = row_x + rng.range(-0.3, 0.3);
        if y < 1.0 || y > dy - 1.0 {
            return None;
        }
        let yaw = facing((x, y), (start.x, start.y)).to_degrees() + rng.range(-25.0, 25.0);
        let mut p = random_person(rng, &format!("person {k}"), x, y, yaw);
        p.top = (*top).to_string();
        people.push(p);
    }
    let t = target;
    let (desc, attr) = match attribute {
        0 => {
            let g = *rng.pick(GARMENTS);
            for p in &mut people {
                p.top_kind = g;
            }
            (
                format!(
                    "the person with {} {}",
                    article(&people[t].top),
                    clothing(&people[t])
                ),
                "clothing",
            )
        }
        1 => {
            if rng.coin() {
                people[t].hat =
                    Some((*rng.pick(&["red", "black", "white", "blue", "yellow"])).to_string());
                ("the person with a hat".to_string(), "hat")
            } else {
                people[t].mask = true;
                ("the person with a mask".to_string(), "mask")
            }
        }
        2 => {
            let (posture, d) = *rng.pick(&[
                (Posture::HandOnHead, "the person touching their own head"),
                (Posture::OpenPalm, "the person with open palm hand"),
                (Posture::Squatting, "the person squatting"),
            ]);
            people[t].posture = posture;
            (d.to_string(), "posture")
        }
        3 => {
            let g = if rng.coin() {
                Gender::Man
            } else {
                Gender::Woman
            };
            people[t].gender = g;
            people[1 - t].gender = if g == Gender::Man {
                Gender::Woman
            } else {
                Gender::Man
            };
            (format!("the {}", g.noun()), "gender")
        }
        4 => {
            // Left in the start view is +y in the start frame.
            let lat = |p: &Person| {
                let (dx, dy) = (p.position[0] - start.x, p.position[1] - start.y);
                -dx * start.yaw.sin() + dy * start.yaw.cos()
            };
            let left = lat(&people[t]) > lat(&people[1 - t]);
            (
                format!("the person on the {}", if left { "left" } else { "right" }),
                "position",
            )
        }
        _ => {
            for (k, p) in people.iter_mut().enumerate() {
                if k != t {
                    p.yaw_deg += 180.0;
                }
            }
            ("the person facing you".to_string(), "facing")
        }
    };
    let target_p = people[t].clone();
    let pr = target_p.gender.object_pronoun();
    let instruction = format!("Approach {desc} and say hi to {pr}");
    let nla = format!("Say hi to the {}", target_p.gender.noun());
    for p in &people {
        b.keep_clear.push((p.position[0], p.position[1], 1.2));
    }
    b.scene.people = people;
    let count = 2 + rng.index(2);
    b.furnish(rng, [0.0, 0.0, wx, dy], count);
    b.decorate(rng, [0.0, 0.0, wx, dy]);
    let g = grid(&b.scene);
    let goal = person_goal(&g, &target_p, (start.x, start.y))?;
    // The stopping point must single out the target.
    for p in &b.scene.people {
        if p.name != target_p.name && goal.distance_to(p.position[0], p.position[1]) < 1.3 {
            return None;
        }
    }
    let rule = SuccessRule {
        person: Some(person_rule(&target_p.name)),
        event: Some(EventRule {
            kinds: vec![EventKind::Greet],
            target: Some(target_p.name.clone()),
            keywords: vec![],
        }),
        region: None,
        max_collisions: None,
    };
    finish(
        b,
        start,
        goal,
        instruction,
        nla,
        rule,
        &[
            ("task", "say_hi".into()),
            ("attribute", attr.into()),
            ("people", n.to_string()),
        ],
    )
}
