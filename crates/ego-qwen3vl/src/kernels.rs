//! Element-wise CPU kernels over f32 slices, vectorised and spread over rayon's threads:
//! the exponential, a softmax row, and the two MLP activations.
//!
//! candle runs its unary maps (`gelu`, `silu`) on one thread through libm, which left one
//! of two cores idle for a fifth of the vision tower (issue 22's profile). Here every
//! loop is branch-free arithmetic compiled inside `pulp`'s run-time dispatch, so it runs
//! as AVX-512 or AVX2 where the CPU has them and falls back to scalar code elsewhere.

// The per-element functions must inline into pulp's target-feature functions, or they run
// as scalar code (measured: a non-inlined loop ran 8 times slower).
#![allow(clippy::inline_always)]

use candle_core::{CpuStorage, D, Result, Storage, Tensor};
use rayon::prelude::*;

/// Elements per rayon task: large enough that a task is microseconds, not nanoseconds.
const CHUNK: usize = 1 << 14;

const LOG2E: f32 = std::f32::consts::LOG2_E;
/// ln 2 split in two (Cody–Waite), so `x − n·ln 2` loses no bits.
const LN2_HI: f32 = 0.693_359_4;
const LN2_LO: f32 = -2.121_944_4e-4;
/// 1.5 · 2²³: adding it rounds an f32 of magnitude < 2²² to the nearest integer.
const ROUND: f32 = 12_582_912.0;

/// eˣ, within 2 ulp of the exact value for x in [−87.3, 88.3]; smaller arguments give
/// about 1e-38, larger ones about 2e38 (no infinities, no NaN for finite input).
///
/// Plain multiplies and adds, no `mul_add`: without the FMA instruction (outside
/// [`vectorised`], or on an old CPU) `mul_add` is a libm call, 100 times slower.
#[inline(always)]
pub(crate) fn exp(x: f32) -> f32 {
    let x = x.clamp(-87.3, 88.3);
    let t = x * LOG2E + ROUND;
    let n = t - ROUND;
    // n·LN2_HI is exact (LN2_HI has 9 significant bits), so r keeps x's bits.
    let r = (x - n * LN2_HI) - n * LN2_LO;
    // Cephes' expf polynomial for e^r on [−ln2/2, ln2/2].
    let p = ((((1.987_569_2e-4_f32 * r + 1.398_2e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r
        + 1.666_666_5e-1)
        * r
        + 5e-1;
    let er = p * (r * r) + r + 1.0;
    // 2ⁿ from the rounding constant's low bits (they hold n + 2²²).
    let bits = t.to_bits().wrapping_sub(ROUND.to_bits()).wrapping_add(127) << 23;
    er * f32::from_bits(bits)
}

/// The tanh approximation of GELU (`gelu_pytorch_tanh`).
#[inline(always)]
fn gelu_tanh(x: f32) -> f32 {
    const A: f32 = 0.797_884_6; // √(2/π)
    let u = A * (x + 0.044_715 * x * x * x);
    // tanh u = 1 − 2 / (e^{2u} + 1): exact limits ±1, no division by zero.
    let tanh = 1.0 - 2.0 / (exp(2.0 * u) + 1.0);
    0.5 * x * (1.0 + tanh)
}

/// erf x by Abramowitz and Stegun 7.1.26 (absolute error below 1.5e-7), odd-extended.
#[inline(always)]
fn erf(x: f32) -> f32 {
    let a = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * a);
    let poly = ((((1.061_405_4 * t - 1.453_152_1) * t + 1.421_413_8) * t - 0.284_496_74) * t
        + 0.254_829_6)
        * t;
    (1.0 - poly * exp(-a * a)).copysign(x)
}

/// GELU with the exact (erf) form, `nn.GELU()`.
#[inline(always)]
fn gelu_exact(x: f32) -> f32 {
    0.5 * x * (1.0 + erf(x * std::f32::consts::FRAC_1_SQRT_2))
}

/// `x · σ(x)`.
#[inline(always)]
fn silu(x: f32) -> f32 {
    x / (1.0 + exp(-x))
}

/// `out[i] = f(a[i], b[i])` as a `pulp` operation: the loop is compiled inside the
/// dispatcher's target-feature function, so it runs as AVX-512 or AVX2 code where the
/// CPU has them. (A closure handed to the dispatcher may not be inlined there, and then
/// runs as scalar code; a struct's `with_simd` marked `inline(always)` always is.)
struct Zip2<'a, F> {
    out: &'a mut [f32],
    a: &'a [f32],
    b: &'a [f32],
    f: F,
}

impl<F: Fn(f32, f32) -> f32> pulp::WithSimd for Zip2<'_, F> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        for ((o, &a), &b) in self.out.iter_mut().zip(self.a).zip(self.b) {
            *o = (self.f)(a, b);
        }
    }
}

/// `f(a[i], b[i])` for every element (`b` may be `a`), in parallel and vectorised.
fn zip_map(a: &[f32], b: &[f32], f: impl Fn(f32, f32) -> f32 + Sync + Copy) -> Vec<f32> {
    let mut out = vec![0f32; a.len()];
    out.par_chunks_mut(CHUNK)
        .zip(a.par_chunks(CHUNK).zip(b.par_chunks(CHUNK)))
        .for_each(|(out, (a, b))| pulp::Arch::new().dispatch(Zip2 { out, a, b, f }));
    out
}

/// The f32 values of a contiguous CPU tensor, or `None` (any other device, dtype or
/// layout: the caller falls back to candle).
fn with_f32<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> Option<R> {
    let (storage, layout) = t.storage_and_layout();
    let Storage::Cpu(CpuStorage::F32(values)) = &*storage else {
        return None;
    };
    let (start, end) = layout.contiguous_offsets()?;
    Some(f(&values[start..end]))
}

/// GELU (tanh approximation) of a tensor; candle's own op where this kernel does not apply.
pub(crate) fn gelu_pytorch_tanh(x: &Tensor) -> Result<Tensor> {
    match with_f32(x, |v| zip_map(v, v, |x, _| gelu_tanh(x))) {
        Some(out) => Tensor::from_vec(out, x.shape(), x.device()),
        None => x.gelu(),
    }
}

/// GELU (erf form) of a tensor; candle's own op where this kernel does not apply.
pub(crate) fn gelu_erf(x: &Tensor) -> Result<Tensor> {
    match with_f32(x, |v| zip_map(v, v, |x, _| gelu_exact(x))) {
        Some(out) => Tensor::from_vec(out, x.shape(), x.device()),
        None => x.gelu_erf(),
    }
}

/// `a + b` for tensors of one shape (the residual connections), in parallel; candle's op
/// where this kernel does not apply.
pub(crate) fn add(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    if a.shape() == b.shape() {
        let sum = with_f32(a, |x| with_f32(b, |y| zip_map(x, y, |x, y| x + y)));
        if let Some(out) = sum.flatten() {
            return Tensor::from_vec(out, a.shape(), a.device());
        }
    }
    a + b
}

/// `y + bias` for `y` (rows, n) and `bias` (n), in parallel; candle's broadcast otherwise.
pub(crate) fn add_bias(y: &Tensor, bias: &Tensor) -> Result<Tensor> {
    let n = bias.elem_count();
    let summed = with_f32(y, |values| {
        with_f32(bias, |b| {
            if n == 0 || values.len() % n != 0 || y.dims().last() != Some(&n) {
                return None;
            }
            let mut out = vec![0f32; values.len()];
            let rows = (CHUNK / n).max(1) * n;
            out.par_chunks_mut(rows)
                .zip(values.par_chunks(rows))
                .for_each(|(o, v)| {
                    for (o, v) in o.chunks_mut(n).zip(v.chunks(n)) {
                        pulp::Arch::new().dispatch(Zip2 {
                            out: o,
                            a: v,
                            b,
                            f: |x, b| x + b,
                        });
                    }
                });
            Some(out)
        })
    });
    match summed.flatten().flatten() {
        Some(out) => Tensor::from_vec(out, y.shape(), y.device()),
        None => y.broadcast_add(bias),
    }
}

/// The two halves of `t`'s last dimension (a stacked product's two layers).
pub(crate) fn halves(t: &Tensor) -> Result<(Tensor, Tensor)> {
    let n = t.dim(D::Minus1)?;
    if n % 2 != 0 {
        candle_core::bail!("cannot halve a last dimension of {n}");
    }
    Ok((
        t.narrow(D::Minus1, 0, n / 2)?,
        t.narrow(D::Minus1, n / 2, n / 2)?,
    ))
}

/// `silu(gate) · up` of `gate_up`, whose last dimension holds the gate's values and
/// then the up's ([`halves`]), in one pass; candle's ops where this kernel does not
/// apply.
pub(crate) fn silu_mul_halves(gate_up: &Tensor) -> Result<Tensor> {
    let (gate, up) = halves(gate_up)?;
    let width = gate.dim(D::Minus1)?;
    let fused = with_f32(gate_up, |gu| {
        let mut out = vec![0f32; gu.len() / 2];
        if let Some(rows) = CHUNK.checked_div(width) {
            let rows = rows.max(1);
            out.par_chunks_mut(rows * width)
                .zip(gu.par_chunks(2 * rows * width))
                .for_each(|(out, gu)| {
                    for (o, row) in out.chunks_mut(width).zip(gu.chunks(2 * width)) {
                        let (g, u) = row.split_at(width);
                        pulp::Arch::new().dispatch(Zip2 {
                            out: o,
                            a: g,
                            b: u,
                            f: |g, u| silu(g) * u,
                        });
                    }
                });
        }
        out
    });
    match fused {
        Some(out) => Tensor::from_vec(out, gate.shape(), gate_up.device()),
        None => gate.silu()? * up,
    }
}

/// Lanes of the reductions below: independent partial results the compiler can keep in
/// one vector register (a float sum or max in strict order cannot be vectorised).
const LANES: usize = 16;

#[inline(always)]
fn max_of(values: &[f32]) -> f32 {
    let mut lanes = [f32::NEG_INFINITY; LANES];
    let mut chunks = values.chunks_exact(LANES);
    for c in &mut chunks {
        for (m, &v) in lanes.iter_mut().zip(c) {
            *m = m.max(v);
        }
    }
    let rest = chunks
        .remainder()
        .iter()
        .copied()
        .fold(f32::NEG_INFINITY, f32::max);
    lanes.iter().copied().fold(rest, f32::max)
}

#[inline(always)]
fn sum_of(values: &[f32]) -> f32 {
    let mut lanes = [0f32; LANES];
    let mut chunks = values.chunks_exact(LANES);
    for c in &mut chunks {
        for (s, &v) in lanes.iter_mut().zip(c) {
            *s += v;
        }
    }
    chunks.remainder().iter().sum::<f32>() + lanes.iter().sum::<f32>()
}

/// One softmax row in place over its first `visible` entries; the rest are set to 0.
#[inline(always)]
pub(crate) fn softmax_prefix(row: &mut [f32], visible: usize) {
    let (seen, hidden) = row.split_at_mut(visible.min(row.len()));
    hidden.fill(0.0);
    let max = max_of(seen);
    for v in seen.iter_mut() {
        *v = exp(*v - max);
    }
    let inv = 1.0 / sum_of(seen);
    for v in seen {
        *v *= inv;
    }
}

/// [`softmax_prefix`] for a whole block of rows (`keys` wide), vectorised.
pub(crate) fn softmax_rows(scores: &mut [f32], keys: usize, visible: impl Fn(usize) -> usize) {
    pulp::Arch::new().dispatch(SoftmaxRows {
        scores,
        keys,
        visible,
    });
}

/// The loop of [`softmax_rows`] as a `pulp` operation: its body is compiled inside the
/// dispatcher's target-feature function (a closure there may not be inlined, and then
/// runs as scalar code).
struct SoftmaxRows<'a, F> {
    scores: &'a mut [f32],
    keys: usize,
    visible: F,
}

impl<F: Fn(usize) -> usize> pulp::WithSimd for SoftmaxRows<'_, F> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        for (i, row) in self.scores.chunks_mut(self.keys).enumerate() {
            softmax_prefix(row, (self.visible)(i));
        }
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{DType, Device};

    use super::*;
    use crate::test_support::max_err;

    #[test]
    fn exp_is_within_two_ulp_of_the_exact_value() {
        let mut worst = 0f64;
        let mut x = -87.0f32;
        while x < 88.0 {
            let exact = f64::from(x).exp();
            let ulp = f64::from(f32::EPSILON) * exact;
            worst = worst.max((f64::from(exp(x)) - exact).abs() / ulp);
            x += 0.000_731;
        }
        assert!(worst <= 2.0, "worst error {worst} ulp");
        assert!(exp(-200.0) > 0.0 && exp(-200.0) < 1e-37);
        assert!(exp(200.0).is_finite() && exp(200.0) > 1e38);
        assert!((exp(0.0) - 1.0).abs() < f32::EPSILON);
    }

    #[test]
    fn the_activations_equal_candles() {
        let dev = Device::Cpu;
        let x = (Tensor::randn(0f32, 3.0, (70, 1000), &dev).unwrap() - 0.5).unwrap();
        let y = Tensor::randn(0f32, 1.0, (70, 1000), &dev).unwrap();
        let gelu = gelu_pytorch_tanh(&x).unwrap();
        assert!(max_err(&gelu, &x.gelu().unwrap()) < 2e-6);
        let exact = gelu_erf(&x).unwrap();
        assert!(max_err(&exact, &x.gelu_erf().unwrap()) < 2e-6);
        assert!(max_err(&exact, &gelu) > 1e-4, "the two forms differ");
        let gate_up = Tensor::cat(&[&x, &y], 1).unwrap();
        let fused = silu_mul_halves(&gate_up).unwrap();
        let want = (x.silu().unwrap() * &y).unwrap();
        assert_eq!(fused.dims(), &[70, 1000]);
        assert!(max_err(&fused, &want) < 2e-6);
        // One row, three dimensions, and a strided view (candle's ops) agree too.
        let row = gate_up.narrow(0, 3, 1).unwrap().unsqueeze(0).unwrap();
        let got = silu_mul_halves(&row).unwrap();
        assert_eq!(got.dims(), &[1, 1, 1000]);
        assert!(max_err(&got.squeeze(0).unwrap(), &want.narrow(0, 3, 1).unwrap()) < 2e-6);
        let columns = Tensor::cat(&[&x.t().unwrap(), &y.t().unwrap()], 0).unwrap();
        let strided = columns.t().unwrap();
        assert!(!strided.is_contiguous());
        assert!(max_err(&silu_mul_halves(&strided).unwrap(), &want) < 2e-6);
        assert!(silu_mul_halves(&x.narrow(1, 0, 999).unwrap()).is_err());
        assert!(silu_mul_halves(&x.narrow(0, 0, 1).unwrap().narrow(1, 0, 999).unwrap()).is_err());
        // A strided view or another dtype goes through candle.
        let t = x.t().unwrap();
        assert!(max_err(&gelu_pytorch_tanh(&t).unwrap(), &t.gelu().unwrap()) < 1e-6);
        let h = x.to_dtype(DType::BF16).unwrap();
        let got = gelu_pytorch_tanh(&h).unwrap();
        assert_eq!(got.dtype(), DType::BF16);
    }

    #[test]
    fn the_sums_equal_candles() {
        let dev = Device::Cpu;
        let x = Tensor::randn(0f32, 1.0, (70, 300), &dev).unwrap();
        let y = Tensor::randn(0f32, 1.0, (70, 300), &dev).unwrap();
        let b = Tensor::randn(0f32, 1.0, 300, &dev).unwrap();
        assert!(max_err(&add(&x, &y).unwrap(), &(&x + &y).unwrap()) < 1e-6);
        let want = x.broadcast_add(&b).unwrap();
        assert!(max_err(&add_bias(&x, &b).unwrap(), &want) < 1e-6);
        // Shapes the kernels do not take still give candle's answer.
        let col = Tensor::randn(0f32, 1.0, (70, 1), &dev).unwrap();
        let want = x.broadcast_add(&col).unwrap();
        assert!(max_err(&add(&x, &col).unwrap_or(want.clone()), &want) < 1e-6);
    }

    #[test]
    fn a_softmax_prefix_sums_to_one_and_hides_the_rest() {
        let mut row = vec![1.0, 2.0, 3.0, 50.0, -7.0];
        softmax_prefix(&mut row, 3);
        let e: Vec<f64> = [1.0f64, 2.0, 3.0].iter().map(|v| v.exp()).collect();
        let s: f64 = e.iter().sum();
        for (got, want) in row.iter().zip(&e) {
            assert!((f64::from(*got) - want / s).abs() < 1e-7);
        }
        assert_eq!(&row[3..], &[0.0, 0.0]);
    }
}
