//! Evaluation: the paper's metrics, the benchmark runner, and reports (JSON,
//! Markdown, plots).

mod ssim;

pub use self::ssim::{luminance, ssim, ssim_rgb};
