//! The seeded procedural generator: one builder per task family, each in its own file.

use std::collections::BTreeMap;

use crate::build::{Builder, free_standing, grid, reachable};
use crate::error::{Error, Result};
use crate::geom::Pose;
use crate::scene::Person;
use crate::task::{Episode, PersonRule, SuccessRule, Suite};
use ego_rng::Rng;

mod hri;
mod manip;
mod traverse;
mod vln;

use self::hri::{hri_multi, hri_single};
use self::manip::manip;
use self::traverse::traverse;
use self::vln::vln;

const PLACES: &[&str] = &[
    "kitchen",
    "restroom",
    "classroom",
    "meeting room",
    "elevator",
    "library",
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
