//! The geodesic distance the metrics use: the shortest path over the navigable floor at
//! any angle, not along the grid's eight directions (which is longer by up to 8 %,
//! and pushed 11 of 210 sampled pairs across a success threshold).
//!
//! Theta* (Nash et al., 2007) searches the grid's free cells and lets a cell take its
//! parent's parent whenever the straight segment between them stays on free cells, so
//! a path is a polyline with turns only at obstacle corners; in its lazy form (2010),
//! which checks that segment once per expanded cell instead of once per neighbour. The polyline is then pulled
//! tight from the exact end points. Line of sight walks every cell a segment crosses
//! (Amanatides–Woo), both side cells where it passes exactly through a corner. The
//! result is the shortest path over the free cells within about a cell per corner it
//! turns, the free cells being those whose centre has the body's clearance.

use std::collections::BinaryHeap;

use super::{GRID_RESOLUTION, NavGrid, Node, PathOptions};

const O: PathOptions = PathOptions::GEODESIC;

fn dist(a: (f64, f64), b: (f64, f64)) -> f64 {
    (b.0 - a.0).hypot(b.1 - a.1)
}

impl NavGrid {
    /// Whether the segment from `a` to `b` crosses only free cells.
    pub(crate) fn visible(&self, a: (f64, f64), b: (f64, f64)) -> bool {
        let to_grid = |p: (f64, f64)| {
            (
                (p.0 - self.origin[0]) / GRID_RESOLUTION,
                (p.1 - self.origin[1]) / GRID_RESOLUTION,
            )
        };
        let ((x0, y0), (x1, y1)) = (to_grid(a), to_grid(b));
        let (mut i, mut j) = (x0.floor() as isize, y0.floor() as isize);
        let (ie, je) = (x1.floor() as isize, y1.floor() as isize);
        if !self.free_at(i, j, &O) {
            return false;
        }
        let (dx, dy) = (x1 - x0, y1 - y0);
        let (si, sj) = (dx.signum() as isize, dy.signum() as isize);
        let first = |p: f64, d: f64, cell: isize| {
            if d > 0.0 {
                (cell as f64 + 1.0 - p) / d
            } else if d < 0.0 {
                (p - cell as f64) / -d
            } else {
                f64::INFINITY
            }
        };
        let (mut tx, mut ty) = (first(x0, dx, i), first(y0, dy, j));
        let (ddx, ddy) = (1.0 / dx.abs(), 1.0 / dy.abs());
        let steps = (ie - i).unsigned_abs() + (je - j).unsigned_abs();
        for _ in 0..steps {
            if (i, j) == (ie, je) || tx.min(ty) > 1.0 {
                break;
            }
            if (tx - ty).abs() < 1e-12 {
                // Exactly through a corner: both cells beside it must be free.
                if !self.free_at(i + si, j, &O) || !self.free_at(i, j + sj, &O) {
                    return false;
                }
                i += si;
                j += sj;
                tx += ddx;
                ty += ddy;
            } else if tx < ty {
                i += si;
                tx += ddx;
            } else {
                j += sj;
                ty += ddy;
            }
            if !self.free_at(i, j, &O) {
                return false;
            }
        }
        true
    }

    /// The end point of a path from `p`: `p` itself on a free cell, else the nearest
    /// free cell's centre within 0.6 m; with that cell and the snap's length.
    fn end(&self, p: (f64, f64)) -> Option<(usize, (f64, f64), f64)> {
        if let Some((i, j)) = self.cell(p.0, p.1)
            && self.free(j * self.nx + i, &O)
        {
            return Some((j * self.nx + i, p, 0.0));
        }
        let k = self.snap(p.0, p.1, &O, 0.6)?;
        let c = self.center(k % self.nx, k / self.nx);
        Some((k, c, dist(p, c)))
    }

    /// The shortest path on the navigable floor (crouching allowed, the body's radius,
    /// no margin) as a polyline from `from` to `to`, and its length. Points off the
    /// navigable floor are snapped to the nearest navigable cell within 0.6 m and the
    /// snap is part of the path. `None` when unreachable.
    pub fn geodesic_path(
        &self,
        from: (f64, f64),
        to: (f64, f64),
    ) -> Option<(Vec<(f64, f64)>, f64)> {
        let (s, sp, s_snap) = self.end(from)?;
        let (g, gp, g_snap) = self.end(to)?;
        if !self.connected(s, g) {
            return None;
        }
        let n = self.nx * self.ny;
        let pos = |k: usize| {
            if k == s {
                sp
            } else {
                self.center(k % self.nx, k / self.nx)
            }
        };
        let mut cost = vec![f64::INFINITY; n];
        let mut parent = vec![usize::MAX; n];
        let mut closed = vec![false; n];
        let mut heap = BinaryHeap::new();
        cost[s] = 0.0;
        parent[s] = s;
        heap.push(Node {
            f: dist(sp, gp),
            i: s,
        });
        // Lazy Theta* (Nash, Koenig and Tovey, 2010): a cell takes its expander's parent
        // on trust, and line of sight is checked once, when the cell is expanded, not for
        // each of its eight neighbours (35 s for one 100 m path before).
        while let Some(Node { i, .. }) = heap.pop() {
            if closed[i] {
                continue;
            }
            let p = parent[i];
            if p != i && !self.visible(pos(p), pos(i)) {
                // No sight to the trusted parent: the best expanded neighbour instead.
                let best = self
                    .neighbours(i, &O)
                    .filter(|&(k, _)| closed[k])
                    .map(|(k, _)| (cost[k] + dist(pos(k), pos(i)), k))
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                let Some((c, k)) = best else { continue };
                cost[i] = c;
                parent[i] = k;
            }
            closed[i] = true;
            if i == g {
                break;
            }
            let p = parent[i];
            for (k, _) in self.neighbours(i, &O) {
                if closed[k] {
                    continue;
                }
                let c = cost[p] + dist(pos(p), pos(k));
                if c < cost[k] {
                    cost[k] = c;
                    parent[k] = p;
                    heap.push(Node {
                        f: c + dist(pos(k), gp),
                        i: k,
                    });
                }
            }
        }
        if !cost[g].is_finite() {
            return None;
        }
        let mut cells = vec![g];
        while *cells.last()? != s {
            let k = parent[*cells.last()?];
            if k == usize::MAX || cells.len() > n {
                return None;
            }
            cells.push(k);
        }
        cells.reverse();
        let mut pts: Vec<(f64, f64)> = cells.iter().map(|&k| pos(k)).collect();
        pts.push(gp);
        let pts = self.pull_tight(&pts);
        let length: f64 = pts.windows(2).map(|w| dist(w[0], w[1])).sum::<f64>() + s_snap + g_snap;
        let mut path = Vec::with_capacity(pts.len() + 2);
        if s_snap > 0.0 {
            path.push(from);
        }
        path.extend(pts);
        if g_snap > 0.0 {
            path.push(to);
        }
        Some((path, length))
    }

    /// A polyline with every vertex its neighbours can see past removed, greedily.
    fn pull_tight(&self, pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
        let mut out = vec![pts[0]];
        let mut anchor = 0;
        for i in 2..pts.len() {
            if !self.visible(pts[anchor], pts[i]) {
                out.push(pts[i - 1]);
                anchor = i - 1;
            }
        }
        if pts.len() > 1 {
            out.push(pts[pts.len() - 1]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::{FRAC_PI_2, TAU};

    use crate::body::BodyConfig;
    use crate::scene::{BoxItem, Scene};

    use super::*;

    /// Tangent, arc, tangent around a circle of radius `r` at `p` from `a` to `b`, where
    /// `phi` is the angle at `p` from `pa` to `pb` on the side the path goes round.
    fn around(a: (f64, f64), p: (f64, f64), b: (f64, f64), r: f64, phi: f64) -> f64 {
        let (da, db) = (dist(a, p), dist(b, p));
        (da * da - r * r).sqrt()
            + (db * db - r * r).sqrt()
            + r * (phi - (r / da).acos() - (r / db).acos())
    }

    fn close(got: f64, truth: f64) {
        assert!(
            (got - truth).abs() <= GRID_RESOLUTION + 0.005 * truth,
            "{got} against the true {truth}"
        );
    }

    #[test]
    fn open_floor_is_the_straight_line() {
        let g = NavGrid::new(
            &Scene::empty([0.0, 0.0], [8.0, 8.0]),
            &BodyConfig::default(),
        );
        let (a, b) = ((1.0, 1.3), (6.7, 5.1));
        close(g.geodesic_distance(a, b).unwrap(), dist(a, b));
        let (path, _) = g.geodesic_path(a, b).unwrap();
        assert_eq!(path, vec![a, b]);
    }

    #[test]
    fn a_pillar_between_the_points_is_passed_on_its_tangents() {
        let mut s = Scene::empty([0.0, 0.0], [6.0, 6.0]);
        let person: crate::scene::Person =
            serde_json::from_str(r#"{"name": "p", "position": [3.0, 3.0], "yaw_deg": 0, "gender": "man", "top": "brown", "bottom": "black"}"#).unwrap();
        s.people.push(person);
        let body = BodyConfig::default();
        let g = NavGrid::new(&s, &body);
        // The person's 0.25 m footprint grown by the body's 0.25 m radius.
        let r = 0.25 + body.radius;
        let truth = around((1.0, 3.0), (3.0, 3.0), (5.0, 3.0), r, std::f64::consts::PI);
        close(g.geodesic_distance((1.0, 3.0), (5.0, 3.0)).unwrap(), truth);
    }

    #[test]
    fn an_l_shaped_route_turns_on_the_corner() {
        let mut s = Scene::empty([0.0, 0.0], [6.0, 6.0]);
        let block: BoxItem = serde_json::from_str(
            r#"{"name": "block", "kind": "box", "center": [3.5, 3.5, 1.0], "size": [3.0, 3.0, 2.0], "color": "grey"}"#,
        )
        .unwrap();
        s.boxes.push(block);
        let body = BodyConfig::default();
        let g = NavGrid::new(&s, &body);
        // From above the block's left side to right of its bottom side, round the
        // corner (2, 2): the inflated corner is a quarter circle of the body's radius.
        let (a, p, b): ((f64, f64), (f64, f64), (f64, f64)) = ((1.2, 5.5), (2.0, 2.0), (5.5, 1.2));
        // The path goes round the outside of the corner: the reflex angle at p.
        let phi = {
            let (ua, ub) = ((a.0 - p.0, a.1 - p.1), (b.0 - p.0, b.1 - p.1));
            let cross = ua.0 * ub.1 - ua.1 * ub.0;
            std::f64::consts::TAU - cross.atan2(ua.0 * ub.0 + ua.1 * ub.1).abs()
        };
        let truth = around(a, p, b, body.radius, phi);
        close(g.geodesic_distance(a, b).unwrap(), truth);
        // The 8-direction grid path is longer than the truth by more than the bound.
        let (pts, _) = g.path(a, b, &PathOptions::GEODESIC).unwrap();
        let grid: f64 = pts.windows(2).map(|w| dist(w[0], w[1])).sum();
        assert!(
            grid > truth + GRID_RESOLUTION + 0.005 * truth,
            "{grid} vs {truth}"
        );
    }

    #[test]
    fn a_doorway_is_crossed_past_its_jamb() {
        let s: Scene = serde_json::from_str(
            r#"{"version": 1, "floor": {"min": [0, 0], "max": [8, 6]},
                "walls": [{"from": [4, 0], "to": [4, 6], "openings": [{"offset": 2.5, "width": 1.0}]}]}"#,
        )
        .unwrap();
        let body = BodyConfig::default();
        let g = NavGrid::new(&s, &body);
        let t = s.walls[0].thickness;
        // From low on the left to low on the right: round the lower jamb's corners
        // (4 ∓ t/2, 2.5) with the body's radius; between them the path runs along y.
        let (a, b): ((f64, f64), (f64, f64)) = ((1.0, 0.8), (7.0, 0.8));
        let (p, q) = ((4.0 - t / 2.0, 2.5), (4.0 + t / 2.0, 2.5));
        let r = body.radius;
        // On p's circle the path goes from the tangent point (seen from a, left below)
        // up over the left to the top; on q's from the top down the right to b's.
        let (da, db) = (dist(a, p), dist(b, q));
        let beta_a = (a.1 - p.1).atan2(a.0 - p.0).rem_euclid(TAU);
        let beta_b = (b.1 - q.1).atan2(b.0 - q.0);
        let sweep_p = beta_a - (r / da).acos() - FRAC_PI_2;
        let sweep_q = FRAC_PI_2 - (beta_b + (r / db).acos());
        assert!(sweep_p > 0.0 && sweep_q > 0.0);
        let truth =
            (da * da - r * r).sqrt() + r * sweep_p + t + r * sweep_q + (db * db - r * r).sqrt();
        close(g.geodesic_distance(a, b).unwrap(), truth);
    }
}
