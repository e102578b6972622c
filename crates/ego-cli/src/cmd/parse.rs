//! `egoactor parse`: model output on stdin to canonical actions.

use std::io::{Read, Write};
use std::path::PathBuf;

use anyhow::Context;
use ego_action::{KeywordTable, ParseOptions, parse_with};

use super::bounds::in_range;
use crate::ExitError;

/// Reads model output on stdin and prints the canonical text, one action per
/// line (or one JSON object per line with `--json`). Exit 2 on a parse error
/// (text that is no action is `unrecognized action`), on stdin that is not
/// UTF-8, and on more than 65536 bytes of input.
#[derive(clap::Args)]
pub struct Args {
    /// Print one JSON object per action instead of canonical text.
    #[arg(long)]
    json: bool,
    /// TOML file extending the NLA keyword table.
    #[arg(long, value_name = "FILE")]
    keywords: Option<PathBuf>,
    /// Largest magnitude of one angular action, degrees.
    #[arg(long, default_value_t = 360.0, value_parser = in_range(0.1, 3600.0))]
    max_degrees: f64,
    /// Largest magnitude of one linear action, metres.
    #[arg(long, default_value_t = 5.0, value_parser = in_range(0.01, 100.0))]
    max_meters: f64,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let limit = ParseOptions::default().max_input_bytes;
        let mut bytes = Vec::new();
        // One byte past the limit is enough to refuse: never read unbounded input.
        std::io::stdin()
            .take(limit as u64 + 1)
            .read_to_end(&mut bytes)
            .context("reading stdin")?;
        let input = String::from_utf8(bytes).map_err(|e| ExitError {
            code: 2,
            message: format!(
                "stdin is not UTF-8: invalid byte at offset {}",
                e.utf8_error().valid_up_to()
            ),
        })?;
        let keywords = match &self.keywords {
            Some(p) => KeywordTable::from_file(p)?,
            None => KeywordTable::default(),
        };
        let options = ParseOptions {
            max_degrees: self.max_degrees,
            max_meters: self.max_meters,
            keywords,
            max_input_bytes: limit,
        };
        let actions = parse_with(&input, &options).map_err(|e| ExitError {
            code: 2,
            message: e.to_string(),
        })?;
        let mut out = std::io::stdout().lock();
        for a in &actions {
            if self.json {
                writeln!(out, "{}", serde_json::to_string(a)?)?;
            } else {
                writeln!(out, "{a}")?;
            }
        }
        Ok(())
    }
}
