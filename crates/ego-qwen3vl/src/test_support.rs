//! Helpers for the crate's unit tests.

use candle_core::{DType, Tensor};

/// The largest absolute difference between two tensors of one shape, in f32.
pub(crate) fn max_err(a: &Tensor, b: &Tensor) -> f32 {
    (a - b)
        .and_then(|d| d.abs())
        .and_then(|d| d.flatten_all())
        .and_then(|d| d.max(0))
        .and_then(|d| d.to_dtype(DType::F32))
        .and_then(|d| d.to_scalar::<f32>())
        .unwrap_or(f32::INFINITY)
}
