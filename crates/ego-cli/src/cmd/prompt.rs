//! `egoactor prompt`: render a sample's EgoActing prompt.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;

use super::bounds::in_range;
use ego_context::{ChatOptions, DEFAULT_TEMPLATE, ImageOptions, Prompt, Sample};

/// How `prompt` prints.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Format {
    /// Plain text with `<image>` where each image goes (reads no image).
    Text,
    /// The OpenAI chat-completions request body as JSON (JPEG data: URLs).
    Openai,
}

/// Prints the EgoActing prompt of a sample file: plain text with `<image>`
/// placeholders, or the OpenAI chat-completions body that `act` would send.
#[derive(clap::Args)]
pub struct Args {
    /// The EgoActing sample JSON; image paths are relative to its folder.
    #[arg(long, value_name = "FILE", required_unless_present = "print_template")]
    sample: Option<PathBuf>,
    /// Print the bundled EgoActing template (a starting point for `--template`) and exit.
    #[arg(long, conflicts_with_all = ["sample", "template"])]
    print_template: bool,
    /// Output form.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    /// Prompt template replacing the bundled EgoActing one (minijinja).
    #[arg(long, value_name = "FILE")]
    template: Option<PathBuf>,
    /// `model` field of the OpenAI body.
    #[arg(long, default_value = "egoactor")]
    model: String,
    /// Sampling temperature of the OpenAI body.
    #[arg(long, default_value_t = 0.2, value_parser = in_range(0.0, 2.0))]
    temperature: f64,
    /// Token budget of the OpenAI body.
    #[arg(long, default_value_t = 128, value_parser = clap::value_parser!(u32).range(1..=1 << 20))]
    max_tokens: u32,
    /// Reject images with more pixels than this, before decoding (1 to 2^28: a decode
    /// may allocate 8 bytes a pixel).
    #[arg(long, default_value_t = ImageOptions::default().max_pixels,
          value_parser = clap::value_parser!(u64).range(1..=(1 << 28)))]
    max_pixels: u64,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let Some(sample_path) = &self.sample else {
            print!("{DEFAULT_TEMPLATE}");
            return Ok(());
        };
        let sample = Sample::read(sample_path)?;
        let prompt = match &self.template {
            Some(p) => Prompt::from_file(p)?,
            None => Prompt::default(),
        };
        let mut out = std::io::stdout().lock();
        match self.format {
            Format::Text => writeln!(out, "{}", prompt.render_text(&sample)?)?,
            Format::Openai => {
                let images = ImageOptions {
                    max_pixels: self.max_pixels,
                    ..ImageOptions::default()
                };
                let chat = ChatOptions {
                    model: self.model,
                    temperature: self.temperature,
                    max_tokens: self.max_tokens,
                    seed: None,
                };
                let body = prompt.render_openai(&sample, &images, &chat)?;
                out.write_all(&body.to_json()?)?;
                writeln!(out)?;
            }
        }
        out.flush().context("writing stdout")
    }
}
