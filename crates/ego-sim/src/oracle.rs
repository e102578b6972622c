//! The privileged oracle expert: A* on the inflated occupancy grid plus the
//! task's goal, emitting the next actions in the paper's style from any state.

use ego_action::{Action, Axis, Motion};
use ego_runtime::{PlanStep, Planner, PlannerConfig};

use crate::build::{GEN_MARGIN, plan_options};
use crate::error::{Error, Result};
use crate::geom::wrap_angle;
use crate::grid::{NavGrid, PathOptions};
use crate::task::Episode;
use crate::world::World;

/// Oracle settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OracleConfig {
    /// The planner the actions will be executed with (the oracle checks its
    /// proposals against it, privileged, before emitting them).
    pub planner: PlannerConfig,
    /// Path length one decision covers, m (0.75: about 1.5 s of walking).
    pub lookahead: f64,
    /// Largest turn emitted together with a forward move, degrees (30).
    pub max_turn_with_move_deg: f64,
    /// Distance to the goal position that counts as arrived, m (0.2).
    pub arrive: f64,
    /// Heading error accepted at the goal, degrees (8).
    pub yaw_tolerance_deg: f64,
}

impl Default for OracleConfig {
    fn default() -> OracleConfig {
        OracleConfig {
            planner: PlannerConfig::default(),
            lookahead: 0.75,
            max_turn_with_move_deg: 30.0,
            arrive: 0.2,
            yaw_tolerance_deg: 8.0,
        }
    }
}

/// The oracle expert for one episode.
#[derive(Debug, Clone)]
pub struct Oracle {
    episode: Episode,
    grid: NavGrid,
    planner: Planner,
    config: OracleConfig,
    reference: Vec<Action>,
}

fn turn(rad: f64) -> Option<Action> {
    Motion::along(Axis::Yaw, rad.to_degrees()).map(Action::Motion)
}
fn forward(m: f64) -> Option<Action> {
    Motion::along(Axis::Forward, m).map(Action::Motion)
}
fn look(rad: f64) -> Option<Action> {
    Motion::along(Axis::Pitch, rad.to_degrees()).map(Action::Motion)
}
fn height(m: f64) -> Option<Action> {
    Motion::along(Axis::Height, m).map(Action::Motion)
}

impl Oracle {
    /// The oracle of an episode.
    pub fn new(episode: &Episode, config: OracleConfig) -> Result<Oracle> {
        let planner = Planner::new(config.planner)?;
        let reference = if episode.reference_nla.trim().is_empty() {
            Vec::new()
        } else {
            ego_action::parse(&episode.reference_nla).map_err(|e| Error::Episode {
                id: episode.id.clone(),
                message: format!("reference_nla: {e}"),
            })?
        };
        Ok(Oracle {
            grid: NavGrid::new(&episode.scene, &crate::body::BodyConfig::default()),
            episode: episode.clone(),
            planner,
            config,
            reference,
        })
    }

    /// The navigation grid the oracle plans on.
    pub fn grid(&self) -> &NavGrid {
        &self.grid
    }

    /// The next actions as canonical text.
    pub fn next_text(&self, world: &World) -> String {
        ego_action::print(&self.next_actions(world))
    }

    /// The next actions from the world's current state.
    pub fn next_actions(&self, w: &World) -> Vec<Action> {
        let p = w.pose_in_world();
        let g = self.episode.goal;
        let dist = p.distance_to(g.x, g.y);
        if dist <= self.config.arrive {
            return self.at_goal(w);
        }
        let opts = plan_options();
        let Some((path, _)) = self.grid.path((p.x, p.y), (g.x, g.y), &opts) else {
            // Nowhere to go from here: look around for a way.
            return turn(30f64.to_radians()).into_iter().collect();
        };
        let radius = w.options().body.radius;
        let body = w.options().body;
        // Crouch before anything overhead; rise once clear of it.
        let needs_crouch = |pt: (f64, f64)| self.grid.clearance(pt.0, pt.1).0 < radius + 0.03;
        let within = |limit: f64| {
            let mut acc = 0.0;
            let mut out = Vec::new();
            for win in path.windows(2) {
                acc += (win[1].0 - win[0].0).hypot(win[1].1 - win[0].1);
                if acc > limit {
                    break;
                }
                out.push(win[1]);
            }
            out
        };
        if p.height > body.min_height + 0.05 && within(0.9).into_iter().any(needs_crouch) {
            return height(body.min_height - p.height).into_iter().collect();
        }
        if p.height < body.max_height - 0.05
            && !within(1.0).into_iter().any(needs_crouch)
            && self.grid.clearance(p.x, p.y).0 >= radius + 0.03
            && w.fits(p.x, p.y, body.max_height)
        {
            return height(body.max_height - p.height).into_iter().collect();
        }
        let mut out = Vec::new();
        let want_pitch = if dist < 1.3 && g.pitch.abs() > 0.05 {
            g.pitch
        } else if Self::low_obstacle_ahead(w) {
            (-20f64).to_radians()
        } else {
            0.0
        };
        let dp = want_pitch - p.pitch;
        if dp.abs().to_degrees() >= 9.5 {
            out.extend(look(dp));
        }
        // The farthest path point within the lookahead that is in straight sight.
        let sight = PathOptions {
            margin: GEN_MARGIN / 2.0,
            ..opts
        };
        let pts = within(self.config.lookahead);
        let last_is_goal = pts.last().is_some_and(|q| *q == (g.x, g.y));
        let wp = pts
            .iter()
            .rev()
            .find(|q| self.grid.line_free((p.x, p.y), **q, &sight))
            .copied();
        let (wp, is_goal) = match wp {
            Some(q) => (q, last_is_goal && q == (g.x, g.y)),
            None => (path.get(1).copied().unwrap_or((g.x, g.y)), false),
        };
        let bearing = p.bearing_to(wp.0, wp.1);
        let mut d = p.distance_to(wp.0, wp.1);
        if is_goal {
            d = dist;
        }
        // Shorter steps where clearance is small.
        if self.min_clearance((p.x, p.y), wp) - radius < 0.12 {
            d = d.min(0.4);
        }
        if bearing.abs().to_degrees() > self.config.max_turn_with_move_deg {
            out.extend(turn(bearing));
            return out;
        }
        for &scale in &[1.0, 0.5, 0.25] {
            let dd = (d * scale).max(0.1);
            let mut cand = out.clone();
            if bearing.abs().to_degrees() >= 5.0 {
                cand.extend(turn(bearing));
            }
            cand.extend(forward(dd));
            if self.safe(w, &cand) {
                return cand;
            }
        }
        // Blocked straight ahead: turn towards the start of the path (or around).
        let b2 = path.get(2).map_or(bearing, |q| p.bearing_to(q.0, q.1));
        let t = if b2.abs().to_degrees() >= 5.0 {
            b2
        } else {
            20f64.to_radians()
        };
        out.extend(turn(t));
        out
    }

    fn at_goal(&self, w: &World) -> Vec<Action> {
        let p = w.pose_in_world();
        let g = self.episode.goal;
        let body = w.options().body;
        if p.height < body.max_height - 0.05 && w.fits(p.x, p.y, body.max_height) {
            return height(body.max_height - p.height).into_iter().collect();
        }
        let mut out = Vec::new();
        let dy = wrap_angle(g.yaw - p.yaw);
        if dy.abs().to_degrees() > self.config.yaw_tolerance_deg {
            out.extend(turn(dy));
        }
        let dp = g.pitch - p.pitch;
        if dp.abs().to_degrees() >= 5.0 {
            out.extend(look(dp));
        }
        if !out.is_empty() {
            return out;
        }
        let tried = w
            .events()
            .iter()
            .any(|e| e.action == self.episode.reference_nla);
        if !self.reference.is_empty() && !tried {
            return self.reference.clone();
        }
        vec![Action::Stop]
    }

    /// Whether executing the actions from the current state collides.
    fn safe(&self, w: &World, actions: &[Action]) -> bool {
        let mut probe = w.probe();
        let before = probe.collision_count();
        for step in self.planner.plan_steps(actions) {
            if let PlanStep::Move(seg) = step {
                probe.step(&seg);
            }
        }
        probe.collision_count() == before
            && self
                .grid
                .clearance(probe.pose_in_world().x, probe.pose_in_world().y)
                .0
                .max(
                    self.grid
                        .clearance(probe.pose_in_world().x, probe.pose_in_world().y)
                        .1,
                )
                >= w.options().body.radius + 0.02
    }

    fn min_clearance(&self, a: (f64, f64), b: (f64, f64)) -> f64 {
        let n = ((b.0 - a.0).hypot(b.1 - a.1) / 0.05).ceil().max(1.0) as usize;
        (0..=n)
            .map(|k| {
                let s = k as f64 / n as f64;
                let (st, cr) = self
                    .grid
                    .clearance(a.0 + (b.0 - a.0) * s, a.1 + (b.1 - a.1) * s);
                st.max(cr)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// A low obstacle (under 0.6 m) within 1.5 m ahead, ±50 degrees.
    fn low_obstacle_ahead(w: &World) -> bool {
        let p = w.pose_in_world();
        let low = w
            .scene()
            .boxes
            .iter()
            .filter(|b| b.center[2] + b.size[2] / 2.0 < 0.6)
            .map(|b| (b.center[0], b.center[1], b.size[0].hypot(b.size[1]) / 2.0));
        let beds = w
            .scene()
            .beds
            .iter()
            .map(|b| (b.center[0], b.center[1], b.size[0].hypot(b.size[1]) / 2.0));
        low.chain(beds).any(|(x, y, r)| {
            p.distance_to(x, y) - r < 1.5 && p.bearing_to(x, y).abs() < 50f64.to_radians()
        })
    }
}
