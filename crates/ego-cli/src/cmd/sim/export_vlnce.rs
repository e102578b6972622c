//! `egoactor sim export-vlnce`: generated episodes as a VLN-CE episodes file
//! over their scenes exported as glTF, in habitat-lab's layout, so the
//! benchmark's `--episodes-file` path runs without `Matterport3D` data.

use std::path::PathBuf;

use anyhow::Context;
use ego_sim::{Mesh, Suite, episodes, export_glb, vlnce_json, write_vlnce};

/// Writes `OUT/scenes/<id>.glb` and `OUT/episodes.json.gz`.
#[derive(clap::Args)]
pub struct Args {
    /// The suite whose episodes (start, goal, instruction) to export.
    #[arg(long, default_value = "vln")]
    suite: Suite,
    /// Generator seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Episodes to export.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    episodes: u32,
    /// Success radius written into each goal, m.
    #[arg(long, default_value_t = 1.0)]
    radius: f64,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let most = ego_sim::MAX_GOAL_RADIUS_M;
        anyhow::ensure!(
            self.radius.is_finite() && self.radius > 0.0 && self.radius <= most,
            "--radius {} must be in (0, {most}] m",
            self.radius
        );
        let scenes = self.out.join("scenes");
        std::fs::create_dir_all(&scenes)
            .with_context(|| format!("creating {}", scenes.display()))?;
        let mut list = Vec::new();
        for e in episodes(self.suite, self.seed, self.episodes as usize)? {
            let scene_id = format!("{}.glb", e.id);
            let glb = export_glb(&Mesh::build(&e.scene), &e.id)
                .map_err(|m| anyhow::anyhow!("exporting {}: {m}", e.id))?;
            let path = scenes.join(&scene_id);
            std::fs::write(&path, glb).with_context(|| format!("writing {}", path.display()))?;
            list.push(vlnce_json(&e, &scene_id, self.radius));
        }
        let file = self.out.join("episodes.json.gz");
        let n = list.len();
        write_vlnce(&file, &list)?;
        println!(
            "wrote {n} episodes to {} and their scenes to {}",
            file.display(),
            scenes.display()
        );
        Ok(())
    }
}
