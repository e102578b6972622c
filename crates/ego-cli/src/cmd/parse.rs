//! `egoactor parse`: model output on stdin to canonical actions.

use std::io::{Read, Write};
use std::path::PathBuf;

use anyhow::Context;
use ego_action::{KeywordTable, ParseOptions, parse_with};

use crate::ExitError;

/// Reads model output on stdin and prints the canonical text, one action per
/// line (or one JSON object per line with `--json`). Exit 2 on a parse error.
#[derive(clap::Args)]
pub struct Args {
    /// Print one JSON object per action instead of canonical text.
    #[arg(long)]
    json: bool,
    /// TOML file extending the NLA keyword table.
    #[arg(long, value_name = "FILE")]
    keywords: Option<PathBuf>,
    /// Largest magnitude of one angular action, degrees.
    #[arg(long, default_value_t = 360.0)]
    max_degrees: f64,
    /// Largest magnitude of one linear action, metres.
    #[arg(long, default_value_t = 5.0)]
    max_meters: f64,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let mut input = String::new();
        std::io::stdin()
            .read_to_string(&mut input)
            .context("reading stdin")?;
        let keywords = match &self.keywords {
            Some(p) => KeywordTable::from_file(p)?,
            None => KeywordTable::default(),
        };
        let options = ParseOptions {
            max_degrees: self.max_degrees,
            max_meters: self.max_meters,
            keywords,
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
