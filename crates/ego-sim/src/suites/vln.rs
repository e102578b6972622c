//! Route following through rooms (the virtual benchmark's shape).

use crate::build::{Builder, TOPS, grid, person_goal, random_person};
use crate::event::EventKind;
use crate::geom::{Pose, wrap_angle};
use crate::task::{Episode, EventRule, SuccessRule, facing};
use ego_rng::Rng;

use super::{PLACES, article, clothing, finish, person_rule};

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
pub(super) fn vln(rng: &mut Rng) -> Option<Episode> {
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
