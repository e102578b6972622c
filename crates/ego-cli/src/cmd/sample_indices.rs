//! `egoactor sample-indices`: which frames the model sees.

/// Prints `{"history":[...],"recent":[...]}`: the 0-based frame indices shown
/// as history (240p) and as recent frames (480p) in an episode with N frames.
#[derive(clap::Args)]
pub struct Args {
    /// Number of frames so far.
    #[arg(long, value_name = "N")]
    frames: usize,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        println!(
            "{}",
            serde_json::to_string(&ego_context::select_frames(self.frames))?
        );
        Ok(())
    }
}
