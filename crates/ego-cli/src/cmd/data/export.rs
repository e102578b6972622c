//! `egoactor data export`: a dataset folder for a trainer.

use std::path::PathBuf;

use ego_data::{Balance, ExportFormat, export};

/// Writes LLaMA-Factory sharegpt-format JSON (and its `dataset_info.json` entry),
/// ms-swift JSONL (absolute image paths) or Qwen-VL finetune JSON.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// llamafactory, ms-swift or qwen-vl.
    #[arg(long)]
    format: String,
    /// The dataset folder.
    #[arg(long = "in", value_name = "DIR")]
    input: PathBuf,
    /// The output file.
    #[arg(long, value_name = "PATH")]
    out: PathBuf,
    /// Copies of each sample whose target has a turn (the paper oversamples them).
    #[arg(long, default_value_t = 1.0)]
    turn_factor: f64,
    /// Copies of each sample whose target has a natural language action.
    #[arg(long, default_value_t = 1.0)]
    nla_factor: f64,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let format: ExportFormat = self.format.parse()?;
        let balance = Balance {
            turn_factor: self.turn_factor,
            nla_factor: self.nla_factor,
        };
        let s = export(&self.input, &self.out, format, &balance)?;
        println!(
            "{} records from {} samples in {}",
            s.records,
            s.samples,
            self.out.display()
        );
        if s.unverified_shards > 0 {
            eprintln!(
                "note: {} shards of {} were read without a checksum (an {} manifest); rerun its builder with the same arguments to add them",
                s.unverified_shards,
                self.input.display(),
                ego_data::DATASET_FORMAT_V1
            );
        }
        Ok(())
    }
}
