//! Mobile manipulation: approach a table and pick or place (seen and unseen objects).

use crate::build::Builder;
use crate::event::EventKind;
use crate::geom::Pose;
use crate::scene::Object;
use crate::task::{Episode, EventRule, SuccessRule, facing};
use ego_rng::Rng;

use super::{capitalize, finish};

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
pub(super) fn manip(rng: &mut Rng) -> Option<Episode> {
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
