//! Traversability: narrow passages, doorways and overhead bars.

use ego_runtime::Segment;

use crate::build::{Builder, grid, person_goal, random_person};
use crate::event::EventKind;
use crate::geom::Pose;
use crate::scene::{Door, Region};
use crate::task::{Episode, EventRule, SuccessRule};
use crate::world::{World, WorldOptions};
use ego_rng::Rng;

use super::{finish, person_rule};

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
pub(super) fn traverse(rng: &mut Rng) -> Option<Episode> {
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
