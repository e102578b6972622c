//! Building blocks of the procedural generator: walls, furniture, people,
//! decorations, and the checks that a generated episode is solvable.

use crate::body::BodyConfig;
use crate::geom::Pose;
use crate::grid::{NavGrid, PathOptions};
use crate::scene::{
    Bed, BoxItem, Chair, Garment, Gender, Lamp, Opening, Panel, Person, Posture, Region, Scene,
    Wall,
};
use ego_rng::Rng;

/// Clearance beyond the body radius that generated starts and goals keep
/// (and that the oracle plans with).
pub(crate) const GEN_MARGIN: f64 = 0.08;
/// Distance between a person's centre and the expert's stopping point, m.
pub(crate) const PERSON_GOAL_DISTANCE: f64 = 0.75;

pub(crate) const TOPS: &[&str] = &[
    "red", "green", "blue", "yellow", "orange", "purple", "pink", "brown", "black", "white", "grey",
];
const BOTTOMS: &[&str] = &["black", "navy", "blue", "khaki", "dark grey", "brown"];
const SKINS: &[&str] = &["skin", "tan skin", "dark skin"];
const WALLS: &[&str] = &["white", "cream", "light grey", "beige", "light blue"];
const FLOORS: &[&str] = &["light wood", "beige", "grey", "khaki", "wood"];
pub(crate) const GARMENTS: &[Garment] = &[
    Garment::Shirt,
    Garment::Sweater,
    Garment::Coat,
    Garment::TShirt,
];

/// A scene under construction.
pub(crate) struct Builder {
    pub scene: Scene,
    /// Footprints placed so far (x, y, bounding radius), to avoid overlaps.
    placed: Vec<(f64, f64, f64)>,
    /// Areas to keep free (x, y, radius): starts, goals, doorways.
    pub keep_clear: Vec<(f64, f64, f64)>,
    pub wall_color: String,
}

impl Builder {
    pub(crate) fn new(rng: &mut Rng, min: [f64; 2], max: [f64; 2]) -> Builder {
        let mut scene = Scene::empty(min, max);
        scene.floor.color = (*rng.pick(FLOORS)).to_string();
        Builder {
            scene,
            placed: Vec::new(),
            keep_clear: Vec::new(),
            wall_color: (*rng.pick(WALLS)).to_string(),
        }
    }

    /// A wall with openings (offset, width, lintel height); returns its index.
    pub(crate) fn wall(
        &mut self,
        from: [f64; 2],
        to: [f64; 2],
        openings: &[(f64, f64, f64)],
    ) -> usize {
        self.scene.walls.push(Wall {
            from,
            to,
            thickness: 0.1,
            height: 2.5,
            color: self.wall_color.clone(),
            openings: openings
                .iter()
                .map(|&(offset, width, height)| Opening {
                    offset,
                    width,
                    height,
                })
                .collect(),
        });
        self.scene.walls.len() - 1
    }

    /// The four walls around the floor rectangle.
    pub(crate) fn outer_walls(&mut self) {
        let [x0, y0] = self.scene.floor.min;
        let [x1, y1] = self.scene.floor.max;
        self.wall([x0, y0], [x1, y0], &[]);
        self.wall([x1, y0], [x1, y1], &[]);
        self.wall([x1, y1], [x0, y1], &[]);
        self.wall([x0, y1], [x0, y0], &[]);
    }

    fn free_for(&self, x: f64, y: f64, r: f64) -> bool {
        self.placed
            .iter()
            .all(|&(px, py, pr)| (px - x).hypot(py - y) > pr + r + 0.05)
            && self
                .keep_clear
                .iter()
                .all(|&(px, py, pr)| (px - x).hypot(py - y) > pr + r)
    }

    #[allow(clippy::too_many_arguments)] // name, kind, centre, size and colour are what a box is
    pub(crate) fn add_box(
        &mut self,
        name: &str,
        kind: &str,
        cx: f64,
        cy: f64,
        z0: f64,
        size: [f64; 3],
        yaw_deg: f64,
        color: &str,
    ) {
        self.scene.boxes.push(BoxItem {
            name: name.to_string(),
            kind: kind.to_string(),
            center: [cx, cy, z0 + size[2] / 2.0],
            size,
            yaw_deg,
            color: color.to_string(),
            open: None,
            on: None,
        });
        self.placed.push((cx, cy, size[0].hypot(size[1]) / 2.0));
    }

    /// Up to `n` pieces of furniture against the walls of a rectangular room,
    /// avoiding what is placed or kept clear.
    pub(crate) fn furnish(&mut self, rng: &mut Rng, room: [f64; 4], n: usize) {
        let [x0, y0, x1, y1] = room;
        for k in 0..n * 6 {
            if k / 6 >= n {
                break;
            }
            let kind = rng.index(7);
            let (name, fkind, size, color): (&str, &str, [f64; 3], &str) = match kind {
                0 => (
                    "shelf",
                    "shelf",
                    [1.0, 0.35, 1.8],
                    *rng.pick(&["wood", "white", "dark grey"]),
                ),
                1 => (
                    "cabinet",
                    "cabinet",
                    [0.8, 0.5, 0.9],
                    *rng.pick(&["wood", "white", "light wood"]),
                ),
                2 => ("plant", "plant", [0.4, 0.4, 1.1], "dark green"),
                3 => (
                    "basket",
                    "basket",
                    [0.45, 0.45, 0.3],
                    *rng.pick(&["brown", "orange", "blue"]),
                ),
                4 => (
                    "sofa",
                    "sofa",
                    [1.8, 0.8, 0.8],
                    *rng.pick(&["grey", "navy", "maroon", "olive"]),
                ),
                5 => (
                    "chair",
                    "chair",
                    [0.46, 0.46, 0.9],
                    *rng.pick(&["black", "red", "wood", "blue"]),
                ),
                _ => ("lamp", "lamp", [0.36, 0.36, 1.5], "cream"),
            };
            // Against one of the four walls, its long side along the wall.
            let side = rng.index(4);
            let (w, d) = (size[0], size[1]);
            let along = |lo: f64, hi: f64, rng: &mut Rng| {
                if hi - lo > w + 0.2 {
                    Some(rng.range(lo + w / 2.0 + 0.1, hi - w / 2.0 - 0.1))
                } else {
                    None
                }
            };
            let (cx, cy, yaw) = match side {
                0 => match along(x0, x1, rng) {
                    Some(x) => (x, y0 + 0.05 + d / 2.0 + 0.02, 0.0),
                    None => continue,
                },
                1 => match along(x0, x1, rng) {
                    Some(x) => (x, y1 - 0.05 - d / 2.0 - 0.02, 180.0),
                    None => continue,
                },
                2 => match along(y0, y1, rng) {
                    Some(y) => (x0 + 0.05 + d / 2.0 + 0.02, y, 90.0),
                    None => continue,
                },
                _ => match along(y0, y1, rng) {
                    Some(y) => (x1 - 0.05 - d / 2.0 - 0.02, y, -90.0),
                    None => continue,
                },
            };
            let r = w.hypot(d) / 2.0;
            if !self.free_for(cx, cy, r) {
                continue;
            }
            let count = self.scene.boxes.len() + self.scene.chairs.len() + self.scene.lamps.len();
            let uname = format!("{name} {count}");
            match kind {
                5 => {
                    self.scene.chairs.push(Chair {
                        name: uname,
                        position: [cx, cy],
                        yaw_deg: yaw + 90.0,
                        color: color.to_string(),
                    });
                    self.placed.push((cx, cy, r));
                }
                6 => {
                    self.scene.lamps.push(Lamp {
                        name: uname,
                        position: [cx, cy],
                        height: 1.5,
                        color: color.into(),
                        on: rng.coin(),
                    });
                    self.placed.push((cx, cy, r));
                }
                _ => {
                    let n = if count == 0 { name.to_string() } else { uname };
                    self.add_box(&n, fkind, cx, cy, 0.0, size, yaw, color);
                }
            }
        }
    }

    /// A bed in a room, if it fits.
    pub(crate) fn bed(&mut self, rng: &mut Rng, room: [f64; 4]) {
        let [x0, y0, x1, y1] = room;
        for _ in 0..8 {
            let cx = rng.range(x0 + 1.2, (x1 - 1.2).max(x0 + 1.21));
            let cy = y0 + 0.05 + 1.0;
            if cy + 1.0 > y1 - 0.5 || !self.free_for(cx, cy, 1.2) {
                continue;
            }
            self.scene.beds.push(Bed {
                name: "bed".into(),
                center: [cx, cy],
                size: [2.0, 1.4],
                yaw_deg: 90.0,
                color: (*rng.pick(TOPS)).to_string(),
            });
            self.placed.push((cx, cy, 1.2));
            return;
        }
    }

    /// Windows and paintings on the walls of a room (no collision).
    pub(crate) fn decorate(&mut self, rng: &mut Rng, room: [f64; 4]) {
        let [x0, y0, x1, y1] = room;
        let n = 1 + rng.index(3);
        for k in 0..n {
            let side = rng.index(4);
            let (cx, cy, yaw, len) = match side {
                0 => (
                    rng.range(x0 + 0.8, (x1 - 0.8).max(x0 + 0.81)),
                    y0 + 0.07,
                    90.0,
                    x1 - x0,
                ),
                1 => (
                    rng.range(x0 + 0.8, (x1 - 0.8).max(x0 + 0.81)),
                    y1 - 0.07,
                    -90.0,
                    x1 - x0,
                ),
                2 => (
                    x0 + 0.07,
                    rng.range(y0 + 0.8, (y1 - 0.8).max(y0 + 0.81)),
                    0.0,
                    y1 - y0,
                ),
                _ => (
                    x1 - 0.07,
                    rng.range(y0 + 0.8, (y1 - 0.8).max(y0 + 0.81)),
                    180.0,
                    y1 - y0,
                ),
            };
            if len < 2.0 {
                continue;
            }
            let count = self.scene.windows.len() + self.scene.paintings.len();
            if rng.coin() {
                self.scene.windows.push(Panel {
                    name: format!("window {count}"),
                    center: [cx, cy, 1.5],
                    width: 1.0,
                    height: 0.9,
                    yaw_deg: yaw,
                    color: "light blue".into(),
                });
            } else {
                let color =
                    (*rng.pick(&["red", "orange", "teal", "purple", "gold", "navy"])).to_string();
                self.scene.paintings.push(Panel {
                    name: format!("painting {k}"),
                    center: [cx, cy, 1.6],
                    width: 0.7,
                    height: 0.5,
                    yaw_deg: yaw,
                    color,
                });
            }
        }
    }

    pub(crate) fn region(&mut self, name: &str, room: [f64; 4]) {
        self.scene.regions.push(Region {
            name: name.to_string(),
            min: [room[0], room[1]],
            max: [room[2], room[3]],
        });
    }
}

/// A random person at a position, standing, plain.
pub(crate) fn random_person(rng: &mut Rng, name: &str, x: f64, y: f64, yaw_deg: f64) -> Person {
    Person {
        name: name.to_string(),
        position: [x, y],
        yaw_deg,
        gender: if rng.coin() {
            Gender::Man
        } else {
            Gender::Woman
        },
        top: (*rng.pick(TOPS)).to_string(),
        top_kind: *rng.pick(GARMENTS),
        bottom: (*rng.pick(BOTTOMS)).to_string(),
        hat: None,
        mask: false,
        glasses: rng.unit() < 0.2,
        posture: Posture::Standing,
        holding: None,
        skin: (*rng.pick(SKINS)).to_string(),
    }
}

/// The grid a generated scene is checked with.
pub(crate) fn grid(scene: &Scene) -> NavGrid {
    NavGrid::new(scene, &BodyConfig::default())
}

pub(crate) fn plan_options() -> PathOptions {
    PathOptions {
        margin: GEN_MARGIN,
        crouch: true,
        crouch_penalty: 0.5,
        proximity_penalty: 1.0,
    }
}

/// Whether a standing body fits at a point with the generator's margin.
pub(crate) fn free_standing(grid: &NavGrid, x: f64, y: f64) -> bool {
    grid.clearance(x, y).0 >= BodyConfig::default().radius + GEN_MARGIN
}

/// A stopping point in front of a person, facing them: preferably on the
/// side of `toward`, otherwise the nearest free direction.
pub(crate) fn person_goal(grid: &NavGrid, p: &Person, toward: (f64, f64)) -> Option<Pose> {
    let (px, py) = (p.position[0], p.position[1]);
    let pref = (toward.1 - py).atan2(toward.0 - px);
    let d = PERSON_GOAL_DISTANCE
        + if p.posture == Posture::Squatting {
            0.05
        } else {
            0.0
        };
    for k in 0..24i32 {
        let step = (f64::from(k) / 2.0).ceil() * if k % 2 == 0 { 1.0 } else { -1.0 };
        let a = pref + step * 15f64.to_radians();
        let (gx, gy) = (px + d * a.cos(), py + d * a.sin());
        if free_standing(grid, gx, gy) {
            return Some(Pose::new(gx, gy, (py - gy).atan2(px - gx)));
        }
    }
    None
}

/// Whether the oracle's planner can get from start to goal.
pub(crate) fn reachable(grid: &NavGrid, start: &Pose, goal: &Pose) -> bool {
    grid.path((start.x, start.y), (goal.x, goal.y), &plan_options())
        .is_some()
}
