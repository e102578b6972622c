//! `egoactor sim geodesic`: the metric's distance between two points of a scene.

use std::io::Write;

use anyhow::Context;
use ego_sim::{BodyConfig, NavGrid};

/// Prints the geodesic distance (metres) between two points on a scene's navigable
/// floor: the any-angle shortest path the benchmark's distance to goal uses, for the
/// default body (0.25 m radius, crouching allowed). `--json` adds the path and the
/// straight-line distance. Exit 1 when the points are not connected.
#[derive(clap::Args)]
pub struct Args {
    /// Scene JSON file, or `gen:SUITE:SEED[:INDEX]` for a generated episode's scene.
    #[arg(long, value_name = "FILE|gen:SUITE:SEED[:INDEX]")]
    scene: String,
    /// Start point `X,Y`, metres.
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true)]
    from: String,
    /// End point `X,Y`, metres.
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true)]
    to: String,
    /// Print `{"distance", "euclidean", "path": [[x, y], ...]}`.
    #[arg(long)]
    json: bool,
}

fn point(name: &str, text: &str) -> anyhow::Result<(f64, f64)> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--{name} `{text}`: expected X,Y in metres"))?;
    match v.as_slice() {
        [x, y] if x.is_finite() && y.is_finite() => Ok((*x, *y)),
        _ => anyhow::bail!("--{name} `{text}`: expected two finite numbers X,Y"),
    }
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let (scene, _) = super::load_scene(&self.scene)?;
        let (from, to) = (point("from", &self.from)?, point("to", &self.to)?);
        let grid = NavGrid::new(&scene, &BodyConfig::default());
        let (path, distance) = grid.geodesic_path(from, to).with_context(|| {
            format!(
                "no navigable path from {},{} to {},{} in {}",
                from.0, from.1, to.0, to.1, self.scene
            )
        })?;
        let mut out = std::io::stdout().lock();
        if self.json {
            let path: Vec<[f64; 2]> = path.iter().map(|p| [p.0, p.1]).collect();
            let v = serde_json::json!({
                "distance": distance,
                "euclidean": (to.0 - from.0).hypot(to.1 - from.1),
                "path": path,
            });
            writeln!(out, "{v}")?;
        } else {
            writeln!(out, "{distance:.3}")?;
        }
        Ok(())
    }
}
