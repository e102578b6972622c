//! The `egoactor` command-line tool: one module per subcommand.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// EgoActor: ground natural-language instructions into humanoid actions.
#[derive(Parser)]
#[command(
    name = "egoactor",
    version,
    about = "EgoActor: ground natural-language instructions into humanoid robot actions, from egocentric RGB",
    propagate_version = true
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parse model output from stdin into canonical actions, one per line.
    Parse(cmd::parse::Args),
    /// Print the unigram F1 of a predicted text against a reference.
    F1(cmd::f1::Args),
    /// Print a sample's EgoActing prompt as text or as the OpenAI request body.
    Prompt(cmd::prompt::Args),
    /// Print the frame indices shown as history and recent for N frames.
    SampleIndices(cmd::sample_indices::Args),
    /// Ask an OpenAI-compatible server for the next actions of a sample.
    Act(cmd::act::Args),
    /// Run one episode (simulator, or a Unitree G1 with --robot g1) with a live line per step.
    Run(Box<cmd::run::Args>),
    /// Benchmark a policy on the simulator's suites (the paper's metrics).
    Bench(cmd::bench::Args),
    /// The CPU simulator: render frames, replay actions, list generated episodes.
    #[command(subcommand)]
    Sim(cmd::sim::Args),
    /// Print the velocity segments the planner makes of action text.
    Plan(cmd::plan::Args),
    /// Build EgoActing training datasets and export them for trainers.
    #[command(subcommand)]
    Data(cmd::data::Args),
    /// Answer one chat request or sample with the native Qwen3-VL engine.
    Generate(cmd::generate::Args),
    /// Serve the native Qwen3-VL engine over an OpenAI-compatible HTTP API.
    Serve(cmd::serve::Args),
}

/// An error that the CLI reports with a specific exit code.
#[derive(Debug)]
pub struct ExitError {
    /// The exit code.
    pub code: u8,
    /// The message, printed as `error: <message>`.
    pub message: String,
}

impl std::fmt::Display for ExitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ExitError {}

fn main() -> ExitCode {
    ego_qwen3vl::tune_mimalloc();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("EGOACTOR_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Parse(a) => a.run(),
        Command::F1(a) => a.run(),
        Command::Prompt(a) => a.run(),
        Command::SampleIndices(a) => a.run(),
        Command::Act(a) => a.run(),
        Command::Run(a) => a.run(),
        Command::Bench(a) => a.run(),
        Command::Sim(a) => a.run(),
        Command::Plan(a) => a.run(),
        Command::Data(a) => a.run(),
        Command::Generate(a) => a.run(),
        Command::Serve(a) => a.run(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let code = e.downcast_ref::<ExitError>().map_or(1, |x| x.code);
            eprintln!("error: {e:#}");
            ExitCode::from(code)
        }
    }
}
