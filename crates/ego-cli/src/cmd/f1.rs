//! `egoactor f1`: unigram F1 of two texts.

use std::io::Write;

/// Prints the unigram F1 of PREDICTED against REFERENCE with 4 decimals.
#[derive(clap::Args)]
pub struct Args {
    /// The predicted text (may start with `-`: `"-1 meters"`).
    #[arg(allow_hyphen_values = true)]
    predicted: String,
    /// The reference text.
    #[arg(allow_hyphen_values = true)]
    reference: String,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let f1 = ego_action::unigram_f1(&self.predicted, &self.reference);
        writeln!(std::io::stdout().lock(), "{f1:.4}")?;
        Ok(())
    }
}
