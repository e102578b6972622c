//! The seeded procedural generator: one builder per task suite.

use std::collections::BTreeMap;

use ego_runtime::Segment;

use crate::build::{
    Builder, GARMENTS, TOPS, free_standing, grid, person_goal, random_person, reachable,
};
use crate::error::{Error, Result};
use crate::event::EventKind;
use crate::geom::{Pose, wrap_angle};
use crate::scene::{Door, Gender, Object, Person, Posture, Region};
use crate::task::{Episode, EventRule, PersonRule, SuccessRule, Suite, facing};
use crate::world::{World, WorldOptions};
use ego_rng::Rng;

const PLACES: &[&str] = &[
    "kitchen",
    "restroom",
    "classroom",
    "meeting room",
    "elevator",
    "library",
];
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

/// Episode `index` of a suite for a seed; deterministic.
pub fn generate_episode(suite: Suite, seed: u64, index: usize) -> Result<Episode> {
    let mut rng = Rng::derive(seed, suite.as_str(), index as u64);
    for _ in 0..80 {
        let attempt = match suite {
            Suite::HriSingle => hri_single(&mut rng),
            Suite::HriMulti => hri_multi(&mut rng),
            Suite::Manip => manip(&mut rng),
            Suite::Traverse => traverse(&mut rng),
            Suite::Vln => vln(&mut rng),
        };
        if let Some(mut e) = attempt {
            e.id = format!("{}-{seed}-{index}", suite.as_str());
            e.suite = suite;
            e.seed = seed;
            e.index = index;
            e.scene.name.clone_from(&e.id);
            return Ok(e);
        }
    }
    Err(Error::Generate {
        suite: suite.as_str().to_string(),
        seed,
        index,
    })
}

/// `count` episodes of a suite: indices 0..count.
pub fn episodes(suite: Suite, seed: u64, count: usize) -> Result<Vec<Episode>> {
    (0..count)
        .map(|i| generate_episode(suite, seed, i))
        .collect()
}

fn capitalize(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}

fn article(word: &str) -> &'static str {
    if word.starts_with(['a', 'e', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    }
}

fn finish(
    b: Builder,
    start: Pose,
    goal: Pose,
    instruction: String,
    reference_nla: String,
    rule: SuccessRule,
    meta: &[(&str, String)],
) -> Option<Episode> {
    b.scene.validate().ok()?;
    let g = grid(&b.scene);
    if !free_standing(&g, start.x, start.y) || !reachable(&g, &start, &goal) {
        return None;
    }
    if !(free_standing(&g, goal.x, goal.y)
        || g.needs_crouch(goal.x, goal.y, crate::build::GEN_MARGIN))
    {
        return None;
    }
    Some(Episode {
        id: String::new(),
        suite: Suite::HriSingle,
        seed: 0,
        index: 0,
        scene: b.scene,
        start,
        instruction,
        goal,
        reference_nla,
        held: None,
        rule,
        meta: meta
            .iter()
            .map(|(k, v)| ((*k).to_string(), v.clone()))
            .collect::<BTreeMap<_, _>>(),
    })
}

fn person_rule(name: &str) -> PersonRule {
    PersonRule {
        name: name.to_string(),
        max_distance: 1.0,
        max_facing_deg: 30.0,
    }
}

/// One room with furniture; the start near the west wall facing east.
fn single_room(rng: &mut Rng, w: (f64, f64), d: (f64, f64)) -> (Builder, f64, f64, Pose) {
    let (wx, dy) = (rng.range(w.0, w.1), rng.range(d.0, d.1));
    let mut b = Builder::new(rng, [0.0, 0.0], [wx, dy]);
    b.outer_walls();
    let start = Pose::new(
        rng.range(0.8, 1.5),
        rng.range(1.2, dy - 1.2),
        rng.range(-35.0, 35.0).to_radians(),
    );
    b.keep_clear.push((start.x, start.y, 0.9));
    (b, wx, dy, start)
}

/// What the HRI instructions call a person by their clothing.
fn clothing(p: &Person) -> String {
    format!("{} {}", p.top, p.top_kind.word())
}

fn hri_single(rng: &mut Rng) -> Option<Episode> {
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
fn hri_multi(rng: &mut Rng) -> Option<Episode> {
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

const SEEN: &[(&str, &[&str])] = &[
    ("apple", &["red", "green", "yellow"]),
    ("bottle", &["green", "blue", "white", "red"]),
    ("cup", &["pink", "white", "blue", "yellow"]),
    ("pen holder", &["black", "blue", "silver"]),
];
const UNSEEN: &[(&str, &[&str])] = &[
    ("controller", &["black", "white"]),
    ("book", &["red", "blue", "green"]),
    ("mug", &["white", "black", "orange"]),
    ("banana", &["yellow"]),
    ("phone", &["black", "silver"]),
    ("flowers", &["pink", "red", "yellow"]),
];

#[allow(clippy::too_many_lines)] // a generator reads top to bottom as the scene is built
fn manip(rng: &mut Rng) -> Option<Episode> {
    let (wx, dy) = (rng.range(5.0, 7.0), rng.range(4.5, 6.0));
    let mut b = Builder::new(rng, [0.0, 0.0], [wx, dy]);
    b.outer_walls();
    let len = rng.range(1.2, 1.6);
    let depth = rng.range(0.6, 0.7);
    let xd = rng.range(len / 2.0 + 0.8, wx - len / 2.0 - 0.8);
    let front = dy - 0.05 - 0.02 - depth;
    let desk_color = *rng.pick(&["wood", "white", "light wood", "dark grey"]);
    b.add_box(
        "desk",
        "desk",
        xd,
        dy - 0.07 - depth / 2.0,
        0.0,
        [len, depth, 0.7],
        0.0,
        desk_color,
    );
    // Left, centre, right as seen from the front (facing +y, left is -x).
    let off = len / 2.0 - 0.22;
    let slots = [xd - off, xd, xd + off];
    let pick_task = rng.coin();
    let seen = rng.coin();
    let target = rng.index(3);
    let pool = if seen { SEEN } else { UNSEEN };
    let (tkind, tcolors) = *rng.pick(pool);
    let tcolor = *rng.pick(tcolors);
    let mut others: Vec<(&str, &[&str])> = SEEN
        .iter()
        .chain(UNSEEN.iter())
        .copied()
        .filter(|(k, _)| *k != tkind)
        .collect();
    rng.shuffle(&mut others);
    let oy = front + 0.15;
    let mut k = 0;
    for (s, &sx) in slots.iter().enumerate() {
        if s == target {
            if pick_task {
                b.scene.objects.push(Object {
                    name: format!("{tcolor} {tkind}"),
                    kind: tkind.into(),
                    position: [sx, oy, 0.7],
                    color: tcolor.into(),
                    size: None,
                });
            }
            continue;
        }
        let (kind, colors) = others[k];
        k += 1;
        let c = *rng.pick(colors);
        b.scene.objects.push(Object {
            name: format!("{c} {kind}"),
            kind: kind.into(),
            position: [sx, oy, 0.7],
            color: c.into(),
            size: None,
        });
    }
    let start = Pose::new(
        rng.range(0.8, wx - 0.8),
        rng.range(0.8, (front - 2.0).max(0.9)),
        0.0,
    );
    if start.distance_to(slots[target], front) < 2.0 {
        return None;
    }
    let mut start = start;
    start.yaw = (facing((start.x, start.y), (xd, front)).to_degrees() + rng.range(-35.0, 35.0))
        .to_radians();
    b.keep_clear.push((start.x, start.y, 0.8));
    b.keep_clear.push((xd, front - 0.6, len / 2.0 + 0.6));
    let count = 2 + rng.index(2);
    b.furnish(rng, [0.0, 0.0, wx, dy], count);
    b.decorate(rng, [0.0, 0.0, wx, dy]);
    let goal = Pose {
        x: slots[target],
        y: front - 0.33,
        yaw: std::f64::consts::FRAC_PI_2,
        pitch: (-35f64).to_radians(),
        height: 0.0,
    };
    let position = ["left", "centre", "right"][target].to_string();
    let name = format!("{tcolor} {tkind}");
    let (instruction, nla, rule, held) = if pick_task {
        let verb = *rng.pick(&["grab", "pick up", "grasp"]);
        (
            format!("Approach and {verb} the {name} on the desk"),
            format!("{} the {name}", capitalize(verb)),
            SuccessRule {
                person: None,
                event: Some(EventRule {
                    kinds: vec![EventKind::Pick],
                    target: Some(name.clone()),
                    keywords: vec![],
                }),
                region: None,
                max_collisions: None,
            },
            None,
        )
    } else {
        let what = if rng.coin() {
            name.clone()
        } else {
            tkind.to_string()
        };
        (
            format!("Approach and place the {what} on the desk"),
            format!("Place the {what} on the desk"),
            SuccessRule {
                person: None,
                event: Some(EventRule {
                    kinds: vec![EventKind::Place],
                    target: Some("desk".into()),
                    keywords: vec![],
                }),
                region: None,
                max_collisions: None,
            },
            Some(name.clone()),
        )
    };
    let mut e = finish(
        b,
        start,
        goal,
        instruction,
        nla,
        rule,
        &[
            ("task", if pick_task { "pick" } else { "place" }.into()),
            ("position", position),
            ("seen", seen.to_string()),
            ("object", tkind.into()),
        ],
    )?;
    e.held = held;
    Some(e)
}

/// Whether walking straight ahead 5 m from the start hits something.
fn forward_collides(scene: &crate::scene::Scene, start: Pose) -> bool {
    let Ok(mut w) = World::new(scene.clone(), start, WorldOptions::default()) else {
        return true;
    };
    w.step(&Segment {
        vx: 0.5,
        duration: 10.0,
        ..Segment::default()
    })
    .collided
}

#[allow(clippy::too_many_lines)] // a generator reads top to bottom as the scene is built
fn traverse(rng: &mut Rng) -> Option<Episode> {
    let wx = rng.range(6.0, 8.0);
    let (dout, droom) = (rng.range(3.5, 4.5), rng.range(4.0, 5.0));
    let yw = dout;
    let mut b = Builder::new(rng, [0.0, 0.0], [wx, dout + droom]);
    b.outer_walls();
    let width = rng.range(0.8, 1.0);
    let xd = rng.range(2.0, wx - 2.0);
    let crouch = rng.unit() < 0.3;
    let lintel = if crouch { 1.15 } else { 2.1 };
    let door_wall = b.wall([0.0, yw], [wx, yw], &[(xd - width / 2.0, width, lintel)]);
    if !crouch {
        b.scene.doors.push(Door {
            name: "door".into(),
            wall: door_wall,
            opening: 0,
            open: true,
            color: "wood".into(),
        });
    }
    let enter = rng.coin();
    let side = if rng.coin() { 1.0 } else { -1.0 };
    let (sy, yaw0) = if enter {
        (yw - rng.range(1.5, 2.5), 90.0)
    } else {
        (yw + rng.range(1.5, 2.5), -90.0)
    };
    let sx = (xd + side * rng.range(1.0, 2.0)).clamp(0.7, wx - 0.7);
    if (sx - xd).abs() < 0.9 {
        return None;
    }
    // Jitter the heading away from the doorway so a straight walk hits the wall.
    let away = if (sx > xd) == enter { -1.0 } else { 1.0 };
    let start = Pose::new(sx, sy, (yaw0 + away * rng.range(0.0, 15.0)).to_radians());
    // Facing the door wall, left is -x when entering (+y) and +x when leaving.
    let start_side = if (sx < xd) == enter { "left" } else { "right" };
    let room = [0.0, yw, wx, yw + droom];
    let outside = [0.0, 0.0, wx, yw];
    b.keep_clear.push((start.x, start.y, 0.8));
    b.keep_clear.push((xd, yw, 1.3));
    // Clutter: a plant beside the doorway, a low basket near the path.
    if rng.coin() {
        let px = xd + if rng.coin() { 1.0 } else { -1.0 } * (width / 2.0 + rng.range(0.3, 0.5));
        let py = if rng.coin() { yw + 0.3 } else { yw - 0.3 };
        b.add_box(
            "plant",
            "plant",
            px,
            py,
            0.0,
            [0.35, 0.35, 1.1],
            0.0,
            "dark green",
        );
    }
    if rng.coin() {
        let lx = f64::midpoint(xd, sx) + rng.range(-0.2, 0.2);
        let ly = if enter {
            yw - rng.range(0.8, 1.1)
        } else {
            yw + rng.range(0.8, 1.1)
        };
        if (lx - sx).hypot(ly - sy) > 0.9 {
            let basket_color = *rng.pick(&["brown", "orange", "blue"]);
            b.add_box(
                "basket",
                "basket",
                lx,
                ly,
                0.0,
                [0.4, 0.4, 0.3],
                0.0,
                basket_color,
            );
        }
    }
    let room_name = *rng.pick(&["meeting room", "office", "storage room"]);
    let greet = enter && rng.unit() < 0.25;
    let mut goal = if enter {
        Pose::new(xd, yw + 1.5, 90f64.to_radians())
    } else {
        Pose::new(xd, yw - 1.5, (-90f64).to_radians())
    };
    b.keep_clear.push((goal.x, goal.y, 0.8));
    let mut person = None;
    if greet {
        let (px, py) = (
            (xd + rng.range(-1.5, 1.5)).clamp(1.0, wx - 1.0),
            yw + droom - rng.range(1.0, 1.6),
        );
        let pyaw = -90.0 + rng.range(-30.0, 30.0);
        let p = random_person(rng, "person", px, py, pyaw);
        b.keep_clear.push((p.position[0], p.position[1], 1.2));
        b.scene.people.push(p.clone());
        person = Some(p);
    }
    let count = 2 + rng.index(2);
    b.furnish(rng, room, count);
    let count = 1 + rng.index(2);
    b.furnish(rng, outside, count);
    b.decorate(rng, room);
    b.decorate(rng, outside);
    if !forward_collides(&b.scene, start) {
        return None;
    }
    let (instruction, nla) = if enter {
        match (greet, rng.index(2)) {
            (true, _) => (
                "Go into the office and say hi to the person".to_string(),
                "Say hi to the person".to_string(),
            ),
            (false, 0) => (format!("Go into the {room_name}"), String::new()),
            _ => (
                "Go into the room in front of you".to_string(),
                String::new(),
            ),
        }
    } else if rng.coin() {
        (format!("Get out of the {room_name}"), String::new())
    } else {
        ("Get out of the room".to_string(), String::new())
    };
    let far = if enter { room } else { outside };
    let region = if enter {
        Region {
            name: "the room".into(),
            min: [far[0] + 0.05, yw + 0.5],
            max: [far[2] - 0.05, far[3] - 0.05],
        }
    } else {
        Region {
            name: "outside the room".into(),
            min: [far[0] + 0.05, far[1] + 0.05],
            max: [far[2] - 0.05, yw - 0.5],
        }
    };
    b.region(if enter { room_name } else { "hall" }, room);
    let mut rule = SuccessRule {
        person: None,
        event: None,
        region: Some(region),
        max_collisions: Some(0),
    };
    if let Some(p) = &person {
        let g = grid(&b.scene);
        goal = person_goal(&g, p, (xd, yw))?;
        rule.person = Some(person_rule(&p.name));
        rule.event = Some(EventRule {
            kinds: vec![EventKind::Greet],
            target: Some(p.name.clone()),
            keywords: vec![],
        });
    }
    finish(
        b,
        start,
        goal,
        instruction,
        nla,
        rule,
        &[
            ("task", if enter { "enter" } else { "leave" }.into()),
            ("start_side", start_side.into()),
            ("crouch", crouch.to_string()),
            ("door_width", format!("{width:.2}")),
        ],
    )
}

const ROOMS: &[&str] = &[
    "kitchen",
    "meeting room",
    "office",
    "bedroom",
    "living room",
    "classroom",
    "storage room",
];

struct VlnRoom {
    name: String,
    rect: [f64; 4],
    door_x: f64,
    top: bool,
}

#[allow(clippy::too_many_lines)] // a generator reads top to bottom as the scene is built
fn vln(rng: &mut Rng) -> Option<Episode> {
    let len = rng.range(12.0, 14.0);
    let dr = rng.range(4.0, 4.5);
    let c = rng.range(1.8, 2.0);
    let h = 2.0 * dr + c;
    let mut b = Builder::new(rng, [0.0, 0.0], [len, h]);
    b.outer_walls();
    let mut names: Vec<&str> = ROOMS.to_vec();
    rng.shuffle(&mut names);
    let split_lo = len / 2.0 + rng.range(-1.0, 1.0);
    let split_hi = len / 2.0 + rng.range(-1.0, 1.0);
    let mut rooms: Vec<VlnRoom> = Vec::new();
    for (k, (top, x0, x1)) in [
        (false, 0.0, split_lo),
        (false, split_lo, len),
        (true, 0.0, split_hi),
        (true, split_hi, len),
    ]
    .into_iter()
    .enumerate()
    {
        let (y0, y1) = if top { (dr + c, h) } else { (0.0, dr) };
        let w = rng.range(0.9, 1.0);
        let door_x = rng.range(x0 + 0.9 + w / 2.0, x1 - 0.9 - w / 2.0);
        rooms.push(VlnRoom {
            name: names[k].to_string(),
            rect: [x0, y0, x1, y1],
            door_x,
            top,
        });
        let _ = w;
    }
    // Corridor walls with one doorway per room, and the dividers.
    let widths: Vec<f64> = rooms.iter().map(|_| rng.range(0.9, 1.0)).collect();
    let bottom: Vec<(f64, f64, f64)> = rooms
        .iter()
        .zip(&widths)
        .filter(|(r, _)| !r.top)
        .map(|(r, w)| (r.door_x - w / 2.0, *w, 2.1))
        .collect();
    let top: Vec<(f64, f64, f64)> = rooms
        .iter()
        .zip(&widths)
        .filter(|(r, _)| r.top)
        .map(|(r, w)| (r.door_x - w / 2.0, *w, 2.1))
        .collect();
    b.wall([0.0, dr], [len, dr], &bottom);
    b.wall([0.0, dr + c], [len, dr + c], &top);
    b.wall([split_lo, 0.0], [split_lo, dr], &[]);
    b.wall([split_hi, dr + c], [split_hi, h], &[]);
    for r in &rooms {
        let dy = if r.top { dr + c } else { dr };
        b.keep_clear.push((r.door_x, dy, 1.2));
        b.region(&r.name, r.rect);
    }
    b.region("corridor", [0.0, dr, len, dr + c]);
    // Sometimes a low beam across the corridor that needs a crouch.
    let mut beam = false;
    if rng.unit() < 0.3 {
        let bx = rng.range(2.0, len - 2.0);
        if rooms.iter().all(|r| (r.door_x - bx).abs() > 1.2) {
            let color = *rng.pick(&["orange", "yellow", "red"]);
            b.add_box(
                "beam",
                "bar",
                bx,
                dr + c / 2.0,
                1.05,
                [0.15, c, 0.12],
                0.0,
                color,
            );
            beam = true;
        }
    }
    let si = rng.index(4);
    let mut ti = rng.index(3);
    if ti >= si {
        ti += 1;
    }
    let inner = |r: &[f64; 4], rng: &mut Rng| {
        (
            rng.range(r[0] + 1.0, r[2] - 1.0),
            rng.range(r[1] + 1.0, r[3] - 1.0),
        )
    };
    let (sx, sy) = inner(&rooms[si].rect, rng);
    let start = Pose::new(sx, sy, rng.range(-180.0, 180.0).to_radians());
    b.keep_clear.push((sx, sy, 0.8));
    let (tx, ty) = inner(&rooms[ti].rect, rng);
    let tdoor = (rooms[ti].door_x, if rooms[ti].top { dr + c } else { dr });
    let tyaw = facing((tx, ty), tdoor).to_degrees() + rng.range(-40.0, 40.0);
    let target = random_person(rng, "person 0", tx, ty, tyaw);
    b.keep_clear.push((tx, ty, 1.2));
    b.scene.people.push(target.clone());
    // A distractor in another room, dressed differently.
    let di = (0..4).find(|&k| k != si && k != ti).unwrap_or(0);
    let (dx, dyy) = inner(&rooms[di].rect, rng);
    let dyaw = rng.range(-180.0, 180.0);
    let mut d = random_person(rng, "person 1", dx, dyy, dyaw);
    while d.top == target.top {
        d.top = (*rng.pick(TOPS)).to_string();
    }
    b.keep_clear.push((dx, dyy, 1.0));
    b.scene.people.push(d);
    for (k, r) in rooms.iter().enumerate() {
        if r.name == "bedroom" {
            b.bed(rng, r.rect);
        }
        let count = 1 + rng.index(3);
        b.furnish(rng, r.rect, count);
        if k % 2 == 0 {
            b.decorate(rng, r.rect);
        }
    }
    // The route in words.
    let (s, t) = (&rooms[si], &rooms[ti]);
    let exit_heading_up = !s.top; // leaving a bottom room walks +y
    let dxr = t.door_x - s.door_x;
    let who = format!(
        "the person with {} {}",
        article(&target.top),
        clothing(&target)
    );
    let (act, nla, kinds, keywords, task) = match rng.index(3) {
        0 => (
            format!("say hi to {who}"),
            format!("Say hi to the {}", target.gender.noun()),
            vec![EventKind::Greet],
            vec![],
            "say_hi",
        ),
        1 => {
            let place = *rng.pick(PLACES);
            (
                format!("ask {who} where the {place} is"),
                format!("Ask \"Where is the {place}?\""),
                vec![EventKind::Ask, EventKind::Speak],
                vec![place.to_string()],
                "ask_location",
            )
        }
        _ => (
            format!(
                "stop in front of {who} and wave to {}",
                target.gender.object_pronoun()
            ),
            format!("Wave to the {}", target.gender.noun()),
            vec![EventKind::Greet],
            vec![],
            "wave",
        ),
    };
    let instruction = if s.top != t.top && dxr.abs() < 1.0 {
        format!(
            "Walk out of the {}, cross the corridor and enter the {} in front of you, then {act}",
            s.name, t.name
        )
    } else {
        let plus_x = dxr > 0.0;
        let turn = if plus_x == exit_heading_up {
            "right"
        } else {
            "left"
        };
        let side = if plus_x == t.top { "left" } else { "right" };
        format!(
            "Walk out of the {}, turn {turn} and go straight down the corridor, enter the {} on your {side} and {act}",
            s.name, t.name
        )
    };
    let g = grid(&b.scene);
    let goal = person_goal(&g, &target, tdoor)?;
    let rule = SuccessRule {
        person: Some(person_rule(&target.name)),
        event: Some(EventRule {
            kinds,
            target: Some(target.name.clone()),
            keywords,
        }),
        region: None,
        max_collisions: None,
    };
    let _ = wrap_angle(0.0);
    finish(
        b,
        start,
        goal,
        instruction,
        nla,
        rule,
        &[
            ("task", task.into()),
            ("start_room", s.name.clone()),
            ("target_room", t.name.clone()),
            ("crouch", beam.to_string()),
        ],
    )
}
