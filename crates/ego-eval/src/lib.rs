//! Evaluation: the paper's metrics, the benchmark runner, and reports (JSON,
//! Markdown, plots).
//!
//! [`run_all`] runs a [`PolicySpec`] on the simulator's suites through the
//! same agent loop and executor the robot uses ([`sim_io`](SimBody)); every
//! episode becomes an [`EpisodeOutcome`], summarized per run with
//! [`summarize`] and over runs with [`mean_of_runs`] into a [`Report`]
//! (`report.json`, `report.md`, `success_vs_threshold.png`; schema in
//! [`Report`]'s module docs).

mod error;
mod files;
mod map;
mod metrics;
mod plot;
mod policies;
mod raster;
mod report;
mod runner;
mod sim_io;
mod ssim;

pub use self::error::{Error, Result};
pub use self::files::write_atomic;
pub use self::map::draw_map;
pub use self::metrics::{
    EpisodeOutcome, RunMetrics, SUCCESS_THRESHOLDS, mean_of_runs, percentile, summarize,
    threshold_key,
};
pub use self::plot::success_plot;
pub use self::policies::{PolicySpec, SharedPolicy};
pub use self::report::{REPORT_VERSION, Report, SuiteReport};
pub use self::runner::{
    BenchConfig, EpisodeResult, generate, parse_suites, run_all, run_episode, run_episode_with,
    world_options, write_steps,
};
pub use self::sim_io::{SharedWorld, SimBody, SimCamera, SimSkills, lock};
pub use self::ssim::{luminance, ssim, ssim_rgb};
