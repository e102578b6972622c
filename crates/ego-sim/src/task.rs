//! Task suites, episodes and the success rules the eval crate applies.

use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::event::EventKind;
use crate::geom::{Pose, wrap_angle};
use crate::scene::{Region, Scene};
use crate::world::World;

/// The task families, mirroring the paper's benchmarks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Suite {
    /// Approach one person; say hi; ask the location of a place; ask for an object.
    #[serde(rename = "hri-single")]
    HriSingle,
    /// 2–3 people who differ by one attribute; the instruction names one.
    #[serde(rename = "hri-multi")]
    HriMulti,
    /// Approach a desk and pick up or place an object (left/centre/right).
    #[serde(rename = "manip")]
    Manip,
    /// Enter or leave a room through a narrow doorway without collision.
    #[serde(rename = "traverse")]
    Traverse,
    /// Multi-step route instructions ending in an interaction.
    #[serde(rename = "vln")]
    Vln,
}

impl Suite {
    /// Every suite.
    pub const ALL: [Suite; 5] = [
        Suite::HriSingle,
        Suite::HriMulti,
        Suite::Manip,
        Suite::Traverse,
        Suite::Vln,
    ];

    /// The suite's name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Suite::HriSingle => "hri-single",
            Suite::HriMulti => "hri-multi",
            Suite::Manip => "manip",
            Suite::Traverse => "traverse",
            Suite::Vln => "vln",
        }
    }
}

impl fmt::Display for Suite {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Suite {
    type Err = Error;
    fn from_str(s: &str) -> Result<Suite, Error> {
        Suite::ALL
            .into_iter()
            .find(|x| x.as_str() == s.trim())
            .ok_or_else(|| Error::UnknownSuite(s.to_string()))
    }
}

/// The person part of a rule: end near the right person, facing them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PersonRule {
    /// The person's scene name.
    pub name: String,
    /// Largest final distance between body and person centres, m (1.0).
    pub max_distance: f64,
    /// Largest angle between the heading and the direction to the person, degrees (30).
    pub max_facing_deg: f64,
}

/// The interaction part of a rule: an event that took effect on the right target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventRule {
    /// Accepted event kinds.
    pub kinds: Vec<EventKind>,
    /// The object, fixture or person it must resolve to.
    pub target: Option<String>,
    /// Words of which the utterance must contain at least one (empty: any).
    pub keywords: Vec<String>,
}

/// What success means for an episode. Every present part must hold, and
/// the episode must have been ended by the policy (a terminal NLA or Stop).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuccessRule {
    /// End near and facing this person.
    pub person: Option<PersonRule>,
    /// An event of this kind on this target, that took effect.
    pub event: Option<EventRule>,
    /// End inside this region.
    pub region: Option<Region>,
    /// At most this many collisions.
    pub max_collisions: Option<usize>,
}

/// The outcome of applying a rule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// Whether every part held.
    pub success: bool,
    /// Which parts failed, in words.
    pub failures: Vec<String>,
}

impl SuccessRule {
    /// Applies the rule to a world at the end of an episode.
    pub fn check(&self, world: &World, ended_by_policy: bool) -> Verdict {
        let mut failures = Vec::new();
        if !ended_by_policy {
            failures.push("not ended by the policy".to_string());
        }
        let pose = world.pose_in_world();
        if let Some(p) = &self.person {
            match world.scene().people.iter().find(|q| q.name == p.name) {
                Some(q) => {
                    let d = pose.distance_to(q.position[0], q.position[1]);
                    let facing = pose
                        .bearing_to(q.position[0], q.position[1])
                        .abs()
                        .to_degrees();
                    if d >= p.max_distance {
                        failures.push(format!(
                            "{d:.2} m from {}, needs < {:.1} m",
                            p.name, p.max_distance
                        ));
                    }
                    if facing > p.max_facing_deg {
                        failures.push(format!("facing {facing:.0} degrees away from {}", p.name));
                    }
                }
                None => failures.push(format!("person {} not in the scene", p.name)),
            }
        }
        if let Some(e) = &self.event {
            let hit = world.events().iter().any(|ev| {
                ev.ok
                    && e.kinds.contains(&ev.kind)
                    && (e.target.is_none() || ev.target == e.target)
                    && (e.keywords.is_empty()
                        || ev.utterance.as_ref().is_some_and(|u| {
                            let u = u.to_ascii_lowercase();
                            e.keywords
                                .iter()
                                .any(|k| u.contains(&k.to_ascii_lowercase()))
                        }))
            });
            if !hit {
                failures.push(format!(
                    "no successful {:?} event on {:?}",
                    e.kinds,
                    e.target.as_deref().unwrap_or("any")
                ));
            }
        }
        if let Some(r) = &self.region
            && !r.contains(pose.x, pose.y)
        {
            failures.push(format!("not inside {}", r.name));
        }
        if let Some(m) = self.max_collisions
            && world.collision_count() > m
        {
            failures.push(format!(
                "{} collisions, at most {m} allowed",
                world.collision_count()
            ));
        }
        Verdict {
            success: failures.is_empty(),
            failures,
        }
    }
}

/// One task: a scene, where the body starts, what it is told, and where an
/// expert would stop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Episode {
    /// `<suite>-<seed>-<index>`.
    pub id: String,
    /// The suite.
    pub suite: Suite,
    /// The generator seed.
    pub seed: u64,
    /// Index within the seed's sequence.
    pub index: usize,
    /// The scene.
    pub scene: Scene,
    /// Start pose.
    pub start: Pose,
    /// The instruction, in the paper's style.
    pub instruction: String,
    /// Where an expert stops (position, yaw, head pitch, height).
    pub goal: Pose,
    /// The final NLA an expert emits (empty when the task has none).
    pub reference_nla: String,
    /// The object the body holds at the start (place tasks).
    pub held: Option<String>,
    /// How success is decided.
    pub rule: SuccessRule,
    /// Task category and conditions: `task` (`approach`, `say_hi`,
    /// `ask_location`, `request_item`, `pick`, `place`, `enter`, `leave`,
    /// `wave`), `attribute`, `position`, `seen`, `start_side`, `crouch`.
    pub meta: BTreeMap<String, String>,
}

impl Episode {
    /// The world settings of one run of this episode: the noise model seeded
    /// by episode and run, so each run is an independent, reproducible draw
    /// (the benchmark's run 1 and the data builders see the same world).
    pub fn world_options(
        &self,
        run: usize,
        noise: crate::body::NoiseMode,
    ) -> crate::world::WorldOptions {
        crate::world::WorldOptions {
            noise,
            seed: self
                .seed
                .wrapping_mul(1_000_003)
                .wrapping_add((self.index as u64).wrapping_mul(7919))
                .wrapping_add(run as u64),
            ..crate::world::WorldOptions::default()
        }
    }

    /// A fresh world for this episode (held object applied).
    pub fn world(&self, options: crate::world::WorldOptions) -> crate::error::Result<World> {
        self.world_from(self.start, options)
    }

    /// A world for this episode with another start pose.
    pub fn world_from(
        &self,
        start: Pose,
        options: crate::world::WorldOptions,
    ) -> crate::error::Result<World> {
        let mut w = World::new(self.scene.clone(), start, options)?;
        if let Some(h) = &self.held {
            w.set_held(h);
        }
        Ok(w)
    }

    /// A one-line summary of the scene for listings.
    pub fn scene_summary(&self) -> serde_json::Value {
        let s = &self.scene;
        serde_json::json!({
            "floor": [s.floor.min, s.floor.max],
            "walls": s.walls.len(),
            "doorways": s.walls.iter().map(|w| w.openings.len()).sum::<usize>(),
            "boxes": s.boxes.len(),
            "objects": s.objects.iter().map(|o| o.name.clone()).collect::<Vec<_>>(),
            "people": s.people.len(),
            "regions": s.regions.iter().map(|r| r.name.clone()).collect::<Vec<_>>(),
        })
    }
}

/// The yaw (radians) that faces a point from another.
pub(crate) fn facing(from: (f64, f64), to: (f64, f64)) -> f64 {
    wrap_angle((to.1 - from.1).atan2(to.0 - from.0))
}
