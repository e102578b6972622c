//! Evaluation: the paper's metrics, the benchmark runner, and reports (JSON,
//! Markdown, plots).

mod metrics;
mod ssim;

pub use self::metrics::{
    EpisodeOutcome, RunMetrics, SUCCESS_THRESHOLDS, mean_of_runs, percentile, summarize,
    threshold_key,
};
pub use self::ssim::{luminance, ssim, ssim_rgb};
