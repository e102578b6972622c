//! `egoactor sim episodes`: the generated episodes of a suite.

use std::io::Write;

use ego_sim::{Suite, episodes};

/// Prints episodes: instruction, start, goal, reference NLA, success rule
/// and a scene summary (`--full` for the whole scene).
#[derive(clap::Args)]
pub struct Args {
    /// hri-single, hri-multi, manip, traverse or vln.
    #[arg(long)]
    suite: String,
    /// Generator seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// How many episodes (indices 0..count).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(0..=100_000))]
    count: u64,
    /// Include each episode's full scene.
    #[arg(long)]
    full: bool,
    /// Print a JSON array (the default is one line per episode).
    #[arg(long)]
    json: bool,
}

fn pose_json(p: &ego_sim::Pose) -> serde_json::Value {
    serde_json::json!({"x": p.x, "y": p.y, "yaw_deg": p.yaw.to_degrees(), "pitch_deg": p.pitch.to_degrees(), "height": p.height})
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let suite: Suite = self.suite.parse()?;
        let list = episodes(suite, self.seed, usize::try_from(self.count)?)?;
        let mut out = std::io::stdout().lock();
        if self.json {
            let v: Vec<serde_json::Value> = list
                .iter()
                .map(|e| {
                    let mut j = serde_json::json!({
                        "id": e.id,
                        "suite": e.suite,
                        "index": e.index,
                        "instruction": e.instruction,
                        "start": pose_json(&e.start),
                        "goal": pose_json(&e.goal),
                        "reference_nla": e.reference_nla,
                        "held": e.held,
                        "rule": e.rule,
                        "meta": e.meta,
                        "scene_summary": e.scene_summary(),
                    });
                    if self.full {
                        j["scene"] = serde_json::to_value(&e.scene).unwrap_or_default();
                    }
                    j
                })
                .collect();
            writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
        } else {
            for e in &list {
                let nla = if e.reference_nla.is_empty() {
                    "-"
                } else {
                    &e.reference_nla
                };
                writeln!(out, "{}\t{}\t{}", e.id, e.instruction, nla)?;
            }
        }
        Ok(())
    }
}
