//! The navigable occupancy grid: clearance per cell for a standing and a
//! crouched body, A* paths (the oracle's), and the any-angle geodesic distance the
//! metrics use (`geodesic`).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::body::BodyConfig;
use crate::collide::Obstacles;
use crate::scene::Scene;

mod geodesic;

/// Cell size of the grid, m.
pub const GRID_RESOLUTION: f64 = 0.05;

/// Clearance of every cell centre to the nearest obstacle, for a standing
/// and for a fully crouched body.
#[derive(Debug, Clone, PartialEq)]
pub struct NavGrid {
    origin: [f64; 2],
    nx: usize,
    ny: usize,
    stand: Vec<f32>,
    crouch: Vec<f32>,
    radius: f64,
    /// Each cell's connected region of the navigable floor under
    /// [`PathOptions::GEODESIC`] (the most permissive options), [`NO_REGION`] for a
    /// blocked cell: two cells of different regions have no path under any options, so
    /// a search for an unreachable goal ends at once instead of filling the grid.
    regions: Vec<u32>,
}

/// The region of a blocked cell.
const NO_REGION: u32 = u32::MAX;

/// How a path may use the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathOptions {
    /// Extra clearance beyond the body radius, m.
    pub margin: f64,
    /// Whether cells that need a crouch are allowed.
    pub crouch: bool,
    /// Extra cost per metre in cells that need a crouch.
    pub crouch_penalty: f64,
    /// Extra cost per metre for passing close to obstacles (keeps paths
    /// centred in doorways); 0 for pure geodesic distance.
    pub proximity_penalty: f64,
}

impl PathOptions {
    /// Shortest paths on the navigable floor (the metric's geodesic).
    pub const GEODESIC: PathOptions = PathOptions {
        margin: 0.0,
        crouch: true,
        crouch_penalty: 0.0,
        proximity_penalty: 0.0,
    };
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Node {
    f: f64,
    i: usize,
}
impl Eq for Node {}
impl Ord for Node {
    fn cmp(&self, o: &Node) -> Ordering {
        o.f.total_cmp(&self.f).then_with(|| o.i.cmp(&self.i))
    }
}
impl PartialOrd for Node {
    fn partial_cmp(&self, o: &Node) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

impl NavGrid {
    /// The grid of a scene for a body.
    pub fn new(scene: &Scene, body: &BodyConfig) -> NavGrid {
        let obstacles = Obstacles::build(scene);
        NavGrid::from_obstacles(&obstacles, body)
    }

    pub(crate) fn from_obstacles(obstacles: &Obstacles, body: &BodyConfig) -> NavGrid {
        let origin = obstacles.floor_min;
        let nx = ((obstacles.floor_max[0] - origin[0]) / GRID_RESOLUTION)
            .ceil()
            .max(1.0) as usize;
        let ny = ((obstacles.floor_max[1] - origin[1]) / GRID_RESOLUTION)
            .ceil()
            .max(1.0) as usize;
        let mut stand = vec![0f32; nx * ny];
        let mut crouch = vec![0f32; nx * ny];
        let (ts, tc) = (body.top(body.max_height), body.top(body.min_height));
        for j in 0..ny {
            for i in 0..nx {
                let x = origin[0] + (i as f64 + 0.5) * GRID_RESOLUTION;
                let y = origin[1] + (j as f64 + 0.5) * GRID_RESOLUTION;
                stand[j * nx + i] = obstacles.clearance(x, y, ts).0 as f32;
                crouch[j * nx + i] = obstacles.clearance(x, y, tc).0 as f32;
            }
        }
        let mut grid = NavGrid {
            origin,
            nx,
            ny,
            stand,
            crouch,
            radius: body.radius,
            regions: Vec::new(),
        };
        grid.regions = grid.label_regions();
        grid
    }

    /// Labels the connected regions of free cells, by the searches' own step.
    fn label_regions(&self) -> Vec<u32> {
        let o = PathOptions::GEODESIC;
        let mut regions = vec![NO_REGION; self.nx * self.ny];
        let mut next = 0u32;
        let mut stack = Vec::new();
        for start in 0..regions.len() {
            if regions[start] != NO_REGION || !self.free(start, &o) {
                continue;
            }
            regions[start] = next;
            stack.push(start);
            while let Some(i) = stack.pop() {
                for (k, _) in self.neighbours(i, &o) {
                    if regions[k] == NO_REGION {
                        regions[k] = next;
                        stack.push(k);
                    }
                }
            }
            next += 1;
        }
        regions
    }

    /// Whether some path joins cells `a` and `b` (under options no stricter than
    /// [`PathOptions::GEODESIC`]).
    pub(crate) fn connected(&self, a: usize, b: usize) -> bool {
        self.regions[a] != NO_REGION && self.regions[a] == self.regions[b]
    }

    /// Grid size in cells (x, y).
    pub fn size(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// The cell of a point, if on the grid.
    pub fn cell(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let i = ((x - self.origin[0]) / GRID_RESOLUTION).floor();
        let j = ((y - self.origin[1]) / GRID_RESOLUTION).floor();
        if i < 0.0 || j < 0.0 || i >= self.nx as f64 || j >= self.ny as f64 {
            return None;
        }
        Some((i as usize, j as usize))
    }

    /// The centre of a cell.
    pub fn center(&self, i: usize, j: usize) -> (f64, f64) {
        (
            self.origin[0] + (i as f64 + 0.5) * GRID_RESOLUTION,
            self.origin[1] + (j as f64 + 0.5) * GRID_RESOLUTION,
        )
    }

    /// Clearance (m) at a point for a standing body and for a crouched one.
    pub fn clearance(&self, x: f64, y: f64) -> (f64, f64) {
        match self.cell(x, y) {
            Some((i, j)) => (
                f64::from(self.stand[j * self.nx + i]),
                f64::from(self.crouch[j * self.nx + i]),
            ),
            None => (-1.0, -1.0),
        }
    }

    fn free(&self, k: usize, o: &PathOptions) -> bool {
        let need = (self.radius + o.margin) as f32;
        self.stand[k] >= need || (o.crouch && self.crouch[k] >= need)
    }

    /// Whether a point is navigable under the options.
    pub fn is_free(&self, x: f64, y: f64, o: &PathOptions) -> bool {
        self.cell(x, y)
            .is_some_and(|(i, j)| self.free(j * self.nx + i, o))
    }

    /// Whether a standing body fits at a cell with the margin.
    pub fn needs_crouch(&self, x: f64, y: f64, margin: f64) -> bool {
        let (s, c) = self.clearance(x, y);
        s < self.radius + margin && c >= self.radius + margin
    }

    /// The free cell nearest to a point, within `max` metres.
    fn snap(&self, x: f64, y: f64, o: &PathOptions, max: f64) -> Option<usize> {
        let (ci, cj) = self.cell(x, y).or_else(|| {
            let i =
                ((x - self.origin[0]) / GRID_RESOLUTION).clamp(0.0, self.nx as f64 - 1.0) as usize;
            let j =
                ((y - self.origin[1]) / GRID_RESOLUTION).clamp(0.0, self.ny as f64 - 1.0) as usize;
            Some((i, j))
        })?;
        if self.free(cj * self.nx + ci, o) {
            return Some(cj * self.nx + ci);
        }
        let r = (max / GRID_RESOLUTION).ceil() as isize;
        let mut best: Option<(f64, usize)> = None;
        for dj in -r..=r {
            for di in -r..=r {
                let (i, j) = (ci as isize + di, cj as isize + dj);
                if i < 0 || j < 0 || i >= self.nx as isize || j >= self.ny as isize {
                    continue;
                }
                let k = j as usize * self.nx + i as usize;
                if !self.free(k, o) {
                    continue;
                }
                let (cx, cy) = self.center(i as usize, j as usize);
                let d = (cx - x).hypot(cy - y);
                if d <= max && best.is_none_or(|b| d < b.0) {
                    best = Some((d, k));
                }
            }
        }
        best.map(|b| b.1)
    }

    /// Whether cell (i, j), which may be off the grid, is free.
    fn free_at(&self, i: isize, j: isize, o: &PathOptions) -> bool {
        i >= 0
            && j >= 0
            && (i as usize) < self.nx
            && (j as usize) < self.ny
            && self.free(j as usize * self.nx + i as usize, o)
    }

    /// The free cells next to cell `i` (eight directions, no cutting of a blocked
    /// corner), each with whether it is diagonal: the step both searches take.
    fn neighbours<'a>(
        &'a self,
        i: usize,
        o: &'a PathOptions,
    ) -> impl Iterator<Item = (usize, bool)> + 'a {
        const STEPS: [(isize, isize); 8] = [
            (1, 0),
            (-1, 0),
            (0, 1),
            (0, -1),
            (1, 1),
            (1, -1),
            (-1, 1),
            (-1, -1),
        ];
        let (x, y) = ((i % self.nx) as isize, (i / self.nx) as isize);
        let free = move |a: isize, b: isize| self.free_at(a, b, o);
        STEPS.into_iter().filter_map(move |(dx, dy)| {
            let (a, b) = (x + dx, y + dy);
            let diagonal = dx != 0 && dy != 0;
            (free(a, b) && (!diagonal || (free(a, y) && free(x, b))))
                .then(|| (b as usize * self.nx + a as usize, diagonal))
        })
    }

    /// A* from one point to another: the path as cell centres (starting
    /// with the start point itself and ending at the goal point), and its cost.
    pub fn path(
        &self,
        from: (f64, f64),
        to: (f64, f64),
        o: &PathOptions,
    ) -> Option<(Vec<(f64, f64)>, f64)> {
        let s = self.snap(from.0, from.1, o, 0.6)?;
        let g = self.snap(to.0, to.1, o, 0.6)?;
        // Regions are those of the most permissive options: a negative margin is wider.
        if o.margin >= 0.0 && !self.connected(s, g) {
            return None;
        }
        let n = self.nx * self.ny;
        let mut cost = vec![f64::INFINITY; n];
        let mut prev = vec![usize::MAX; n];
        let mut heap = BinaryHeap::new();
        let (gx, gy) = (g % self.nx, g / self.nx);
        let h = |k: usize| {
            let (x, y) = (k % self.nx, k / self.nx);
            let dx = x.abs_diff(gx) as f64;
            let dy = y.abs_diff(gy) as f64;
            (dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy)) * GRID_RESOLUTION
        };
        cost[s] = 0.0;
        heap.push(Node { f: h(s), i: s });
        while let Some(Node { f, i }) = heap.pop() {
            if i == g {
                break;
            }
            if f - h(i) > cost[i] + 1e-9 {
                continue;
            }
            for (k, diagonal) in self.neighbours(i, o) {
                let len = if diagonal {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                } * GRID_RESOLUTION;
                let mut w = 1.0;
                let need = self.radius + o.margin;
                if o.crouch_penalty > 0.0 && f64::from(self.stand[k]) < need {
                    w += o.crouch_penalty;
                }
                if o.proximity_penalty > 0.0 {
                    let c = f64::from(self.stand[k].max(self.crouch[k])) - need;
                    w += o.proximity_penalty * (0.3 - c).max(0.0) / 0.3;
                }
                let nc = cost[i] + len * w;
                if nc < cost[k] {
                    cost[k] = nc;
                    prev[k] = i;
                    heap.push(Node { f: nc + h(k), i: k });
                }
            }
        }
        if !cost[g].is_finite() {
            return None;
        }
        let mut cells = vec![g];
        let mut k = g;
        while k != s {
            k = prev[k];
            if k == usize::MAX {
                return None;
            }
            cells.push(k);
        }
        cells.reverse();
        let mut pts: Vec<(f64, f64)> = Vec::with_capacity(cells.len() + 2);
        pts.push(from);
        pts.extend(cells.iter().map(|&k| self.center(k % self.nx, k / self.nx)));
        pts.push(to);
        Some((pts, cost[g]))
    }

    /// Geodesic distance on the navigable floor (crouching allowed, body radius, no
    /// margin) between two points, at any angle ([`NavGrid::geodesic_path`]); points
    /// off the navigable floor are snapped to the nearest navigable cell within 0.6 m
    /// and the snap added. `None` when unreachable.
    pub fn geodesic_distance(&self, from: (f64, f64), to: (f64, f64)) -> Option<f64> {
        self.geodesic_path(from, to).map(|(_, d)| d)
    }

    /// Whether the straight segment between two points stays free (sampled
    /// every 2.5 cm).
    pub fn line_free(&self, a: (f64, f64), b: (f64, f64), o: &PathOptions) -> bool {
        let len = (b.0 - a.0).hypot(b.1 - a.1);
        let n = (len / 0.025).ceil().max(1.0) as usize;
        (1..=n).all(|k| {
            let s = k as f64 / n as f64;
            self.is_free(a.0 + (b.0 - a.0) * s, a.1 + (b.1 - a.1) * s, o)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Scene, Wall};

    #[test]
    fn geodesic_goes_around_a_wall() {
        let mut s = Scene::empty([0.0, 0.0], [6.0, 6.0]);
        s.walls.push(Wall {
            from: [3.0, 0.0],
            to: [3.0, 4.0],
            thickness: 0.1,
            height: 2.5,
            color: "white".into(),
            openings: Vec::new(),
        });
        let g = NavGrid::new(&s, &BodyConfig::default());
        let d = g.geodesic_distance((1.5, 1.0), (4.5, 1.0)).unwrap();
        assert!(d > 7.0, "{d}");
        let straight = g.geodesic_distance((1.0, 5.0), (5.0, 5.0)).unwrap();
        assert!((straight - 4.0).abs() < 0.15, "{straight}");
    }

    #[test]
    fn a_goal_in_a_closed_room_is_unreachable_by_both_searches() {
        // The searches filled every reachable cell before saying so (a second for A*
        // and minutes for Theta* on a 100 m scan); the regions say it at once.
        let mut s = Scene::empty([0.0, 0.0], [10.0, 10.0]);
        let wall = |from: [f64; 2], to: [f64; 2]| Wall {
            from,
            to,
            thickness: 0.1,
            height: 2.5,
            color: "white".into(),
            openings: Vec::new(),
        };
        s.walls.extend([
            wall([6.0, 6.0], [9.0, 6.0]),
            wall([9.0, 6.0], [9.0, 9.0]),
            wall([9.0, 9.0], [6.0, 9.0]),
            wall([6.0, 9.0], [6.0, 6.0]),
        ]);
        let g = NavGrid::new(&s, &BodyConfig::default());
        let (outside, inside, also_inside) = ((1.0, 1.0), (7.5, 7.5), (8.0, 7.0));
        assert_eq!(g.geodesic_distance(outside, inside), None);
        assert_eq!(g.path(outside, inside, &PathOptions::GEODESIC), None);
        let d = g.geodesic_distance(inside, also_inside).unwrap();
        assert!((d - 0.5f64.hypot(0.5)).abs() < 0.05, "{d}");
        assert!(g.geodesic_distance(outside, (5.0, 1.0)).is_some());
        let (a, b) = (g.cell(1.0, 1.0).unwrap(), g.cell(7.5, 7.5).unwrap());
        let index = |(i, j): (usize, usize)| j * g.nx + i;
        assert!(!g.connected(index(a), index(b)));
    }
}
