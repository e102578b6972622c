//! The model's linear layers, `x · Wᵀ + b`, laid out for the CPU.
//!
//! Two things differ from candle's `Linear`, both measured with
//! `scripts/bench_qwen3vl.py` (numbers in the repository README):
//! - The weight is stored transposed, `Wᵀ` contiguous (in, out). `gemm` multiplies a
//!   contiguous right-hand side faster than the strided view `W.t()`; the vision
//!   tower's time fell by about a fifth.
//! - A single row (one decoded token) is split by output columns across the CPU's
//!   threads: candle hands a one-row product to `gemm`'s matrix–vector path, which runs
//!   on one thread, and decoding is that product on every weight, bound by memory
//!   bandwidth.
//!
//! The tied `lm_head` keeps the embedding's row layout ([`Dense::rows`]): it only ever
//! multiplies one row, and a transposed copy would double the largest matrix.
//!
//! With the `openblas` feature, f32 weights on the CPU stay as stored, (out, in), and
//! every product runs through OpenBLAS (`crate::blas`), which splits rows and outputs
//! over the threads itself.

use candle_core::{D, DType, Device, Module, Tensor, WithDType};
use rayon::prelude::*;

use crate::checkpoint::Weights;
use crate::error::Result;

/// Weights smaller than this (elements) are not worth splitting.
const SPLIT_AT: usize = 1 << 20;

#[derive(Debug, Clone)]
enum Layout {
    /// `Wᵀ`, (in, out) contiguous.
    Transposed(Tensor),
    /// `W`, (out, in), as stored.
    Rows(Tensor),
    /// `W`, (out, in), as stored in bf16 on the CPU, multiplied in f32
    /// (`crate::bf16_matrix`).
    Bf16Rows(Tensor),
}

/// A linear layer (see the module doc).
#[derive(Debug, Clone)]
pub(crate) struct Dense {
    weight: Layout,
    bias: Option<Tensor>,
    /// Per thread, for one row: (its slice of the weight's outputs, of the bias);
    /// empty when not split.
    blocks: Vec<(Layout, Option<Tensor>)>,
}

/// `t` (rows, cols) transposed into a new contiguous tensor; on the CPU a
/// cache-blocked copy over rayon (candle's strided copy is element by element).
fn transposed(t: &Tensor) -> Result<Tensor> {
    fn blocked<T: WithDType>(t: &Tensor) -> Result<Tensor> {
        const B: usize = 32;
        let (rows, cols) = t.dims2()?;
        let src = t.flatten_all()?.to_vec1::<T>()?;
        let mut dst = vec![T::zero(); rows * cols];
        // Each task fills B output rows (= B source columns).
        dst.par_chunks_mut(B * rows)
            .enumerate()
            .for_each(|(bj, out)| {
                let c0 = bj * B;
                let width = out.len() / rows;
                for r0 in (0..rows).step_by(B) {
                    for r in r0..(r0 + B).min(rows) {
                        let line = &src[r * cols + c0..r * cols + c0 + width];
                        for (j, v) in line.iter().enumerate() {
                            out[j * rows + r] = *v;
                        }
                    }
                }
            });
        Ok(Tensor::from_vec(dst, (cols, rows), &Device::Cpu)?)
    }
    if !matches!(t.device(), Device::Cpu) {
        return Ok(t.t()?.contiguous()?);
    }
    let t = t.contiguous()?;
    match t.dtype() {
        DType::F32 => blocked::<f32>(&t),
        DType::BF16 => blocked::<half::bf16>(&t),
        DType::F16 => blocked::<half::f16>(&t),
        _ => Ok(t.t()?.contiguous()?),
    }
}

/// The per-thread output blocks of a one-row product, on the CPU only: on a GPU one
/// product is one kernel already, and a block of `Wᵀ` is a strided view, (in, len) with
/// row stride `out`, that cuBLAS refuses (`MatMulNonContiguous` from candle's
/// `gemm_config`): every decoded token of a 4B-shaped model failed there.
fn split(device: &Device, out: usize, inp: usize) -> Vec<(usize, usize)> {
    let threads = rayon::current_num_threads();
    if !device.is_cpu() || threads < 2 || out * inp < SPLIT_AT || out < threads * 64 {
        return Vec::new();
    }
    let step = out.div_ceil(threads);
    (0..out)
        .step_by(step)
        .map(|start| (start, step.min(out - start)))
        .collect()
}

impl Dense {
    /// `weight` (out, in) and an optional `bias` (out), stored transposed.
    pub(crate) fn new(weight: &Tensor, bias: Option<Tensor>) -> Result<Dense> {
        if let Some(dense) = Dense::bf16_rows(weight, bias.clone())? {
            return Ok(dense);
        }
        if blas_takes(weight) {
            return Ok(Dense {
                weight: Layout::Rows(weight.contiguous()?),
                bias,
                blocks: Vec::new(),
            });
        }
        let (out, inp) = weight.dims2()?;
        let wt = transposed(weight)?;
        let blocks = split(weight.device(), out, inp)
            .into_iter()
            .map(|(start, len)| {
                let b = bias.as_ref().map(|b| b.narrow(0, start, len)).transpose()?;
                Ok((Layout::Transposed(wt.narrow(1, start, len)?), b))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Dense {
            weight: Layout::Transposed(wt),
            bias,
            blocks,
        })
    }

    /// `weight` (out, in) kept as it is: for a matrix only ever multiplied by one row.
    pub(crate) fn rows(weight: Tensor) -> Result<Dense> {
        if let Some(dense) = Dense::bf16_rows(&weight, None)? {
            return Ok(dense);
        }
        if blas_takes(&weight) {
            return Ok(Dense {
                weight: Layout::Rows(weight.contiguous()?),
                bias: None,
                blocks: Vec::new(),
            });
        }
        let (out, inp) = weight.dims2()?;
        let blocks = split(weight.device(), out, inp)
            .into_iter()
            .map(|(start, len)| Ok((Layout::Rows(weight.narrow(0, start, len)?), None)))
            .collect::<Result<Vec<_>>>()?;
        Ok(Dense {
            weight: Layout::Rows(weight),
            bias: None,
            blocks,
        })
    }
}

impl Dense {
    /// A bf16 weight on the CPU, kept as stored; `None` for any other.
    fn bf16_rows(weight: &Tensor, bias: Option<Tensor>) -> Result<Option<Dense>> {
        if weight.dtype() != DType::BF16 || !weight.device().is_cpu() {
            return Ok(None);
        }
        Ok(Some(Dense {
            weight: Layout::Bf16Rows(weight.contiguous()?),
            bias,
            blocks: Vec::new(),
        }))
    }
}

/// `x2` (rows, in, f32) times a bf16 `w` (out, in) on the CPU, plus `bias` (f32).
fn bf16_product(x2: &Tensor, w: &Tensor, bias: Option<&Tensor>) -> candle_core::Result<Tensor> {
    use candle_core::{CpuStorage, Storage};
    let (rows, inp) = x2.dims2()?;
    let (out, _) = w.dims2()?;
    let x2 = x2.to_dtype(DType::F32)?.contiguous()?;
    let bias = bias
        .map(|b| b.to_dtype(DType::F32)?.contiguous())
        .transpose()?;
    let (xs, xl) = x2.storage_and_layout();
    let (ws, wl) = w.storage_and_layout();
    let bias_storage = bias.as_ref().map(Tensor::storage_and_layout);
    let (Storage::Cpu(CpuStorage::F32(xd)), Storage::Cpu(CpuStorage::BF16(wd))) = (&*xs, &*ws)
    else {
        candle_core::bail!("bf16 product: an f32 input and a bf16 weight on the CPU expected");
    };
    let (Some((x0, x1)), Some((w0, w1))) = (xl.contiguous_offsets(), wl.contiguous_offsets())
    else {
        candle_core::bail!("bf16 product: non-contiguous operands");
    };
    let bias_values = match &bias_storage {
        Some((s, l)) => match (&**s, l.contiguous_offsets()) {
            (Storage::Cpu(CpuStorage::F32(d)), Some((b0, b1))) => Some(&d[b0..b1]),
            _ => candle_core::bail!("bf16 product: the bias is not a contiguous f32 vector"),
        },
        None => None,
    };
    let y = crate::bf16_matrix::x_wt(&xd[x0..x1], rows, &wd[w0..w1], out, inp, bias_values)?;
    Tensor::from_vec(y, (rows, out), &Device::Cpu)
}

/// Whether the products with `weight` run through OpenBLAS: f32 on the CPU, when the
/// `openblas` feature is on.
fn blas_takes(weight: &Tensor) -> bool {
    cfg!(feature = "openblas") && weight.dtype() == DType::F32 && weight.device().is_cpu()
}

/// `x2` (rows, in) times `w` (out, in), plus `bias`, through OpenBLAS, or `None` where it
/// does not apply.
#[cfg(feature = "openblas")]
fn blas_product(
    x2: &Tensor,
    w: &Tensor,
    bias: Option<&Tensor>,
) -> Option<candle_core::Result<Tensor>> {
    use candle_core::{CpuStorage, Storage};
    if !blas_takes(w) || x2.dtype() != DType::F32 || !x2.device().is_cpu() {
        return None;
    }
    let bias = match bias {
        Some(b) if b.dtype() != DType::F32 || !b.is_contiguous() => return None,
        Some(b) => Some(b.storage_and_layout()),
        None => None,
    };
    let bias_values = match &bias {
        Some((s, l)) => match (&**s, l.contiguous_offsets()) {
            (Storage::Cpu(CpuStorage::F32(d)), Some((b0, b1))) => Some(&d[b0..b1]),
            _ => return None,
        },
        None => None,
    };
    let (rows, inp) = x2.dims2().ok()?;
    let (out, _) = w.dims2().ok()?;
    let (xs, xl) = x2.storage_and_layout();
    let (ws, wl) = w.storage_and_layout();
    let (Storage::Cpu(CpuStorage::F32(xd)), Storage::Cpu(CpuStorage::F32(wd))) = (&*xs, &*ws)
    else {
        return None;
    };
    let (Some((x0, x1)), Some((w0, w1))) = (xl.contiguous_offsets(), wl.contiguous_offsets())
    else {
        return None;
    };
    let y = crate::blas::x_wt(&xd[x0..x1], rows, &wd[w0..w1], out, inp, bias_values);
    Some(y.and_then(|y| Tensor::from_vec(y, (rows, out), &Device::Cpu)))
}

#[cfg(not(feature = "openblas"))]
fn blas_product(_: &Tensor, _: &Tensor, _: Option<&Tensor>) -> Option<candle_core::Result<Tensor>> {
    None
}

/// `x2` (rows, in) times the layer's weight, plus its bias.
fn product(x2: &Tensor, w: &Layout, bias: Option<&Tensor>) -> candle_core::Result<Tensor> {
    let y = match w {
        // The bias is in already.
        Layout::Bf16Rows(w) => return bf16_product(x2, w, bias),
        Layout::Transposed(wt) => x2.matmul(wt)?,
        Layout::Rows(w) => match blas_product(x2, w, bias) {
            // The bias is in already.
            Some(y) => return y,
            None => x2.matmul(&w.t()?)?,
        },
    };
    match bias {
        Some(b) => crate::kernels::add_bias(&y, b),
        None => Ok(y),
    }
}

impl Module for Dense {
    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let mut dims = x.dims().to_vec();
        let inp = dims.pop().unwrap_or(1);
        let rows = x.elem_count() / inp.max(1);
        let x2 = x.contiguous()?.reshape((rows, inp))?;
        let y = if rows == 1 && !self.blocks.is_empty() {
            let parts = self
                .blocks
                .par_iter()
                .map(|(w, b)| product(&x2, w, b.as_ref()))
                .collect::<candle_core::Result<Vec<_>>>()?;
            Tensor::cat(&parts, D::Minus1)?
        } else {
            product(&x2, &self.weight, self.bias.as_ref())?
        };
        dims.push(y.dim(1)?);
        y.reshape(dims)
    }
}

/// The linear layer `name` (`{name}.weight`, and `{name}.bias` when `bias`).
pub(crate) fn linear(w: &Weights, name: &str, out: usize, inp: usize, bias: bool) -> Result<Dense> {
    stacked_linear(w, &[(name, out)], inp, bias)
}

/// Linear layers that read the same input, as one: their weights (`(name, outputs)`,
/// each `{name}.weight`, and `{name}.bias` when `bias`) stacked by outputs, so one
/// product gives all their outputs side by side, in `parts`' order. A decoded token
/// then costs one product (one GPU kernel, one split over the CPU's threads) instead
/// of one per layer.
pub(crate) fn stacked_linear(
    w: &Weights,
    parts: &[(&str, usize)],
    inp: usize,
    bias: bool,
) -> Result<Dense> {
    let stack = |suffix: &str, get: &dyn Fn(&str, &[usize]) -> Result<Tensor>| -> Result<Tensor> {
        let tensors = parts
            .iter()
            .map(|(name, out)| {
                let shape = if suffix == "weight" {
                    vec![*out, inp]
                } else {
                    vec![*out]
                };
                get(&format!("{name}.{suffix}"), &shape)
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(match tensors.as_slice() {
            [one] => one.clone(),
            _ => Tensor::cat(&tensors, 0)?,
        })
    };
    let weight = stack("weight", &|n, s| w.matrix(n, s))?;
    let bias = if bias {
        Some(stack("bias", &|n, s| w.get(n, s))?)
    } else {
        None
    };
    Dense::new(&weight, bias)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::max_err;

    #[test]
    fn transposed_weights_and_split_rows_equal_candles_linear() {
        let dev = Device::Cpu;
        let w = Tensor::randn(0f32, 1.0, (2100, 600), &dev).unwrap();
        let b = Tensor::randn(0f32, 1.0, 2100, &dev).unwrap();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let dense = pool.install(|| Dense::new(&w, Some(b.clone()))).unwrap();
        let rows = pool.install(|| Dense::rows(w.clone())).unwrap();
        if !cfg!(feature = "openblas") {
            assert_eq!(dense.blocks.len(), 3, "split over the pool's threads");
        }
        let reference = candle_nn::Linear::new(w.clone(), Some(b));
        let no_bias = candle_nn::Linear::new(w, None);
        for shape in [(1, 1, 600), (1, 5, 600), (2, 3, 600)] {
            let x = Tensor::randn(0f32, 1.0, shape, &dev).unwrap();
            let got = pool.install(|| dense.forward(&x)).unwrap();
            let want = reference.forward(&x).unwrap();
            assert_eq!(got.dims(), want.dims());
            assert!(max_err(&got, &want) < 1e-3, "{shape:?}");
            let got = pool.install(|| rows.forward(&x)).unwrap();
            assert!(
                max_err(&got, &no_bias.forward(&x).unwrap()) < 1e-3,
                "rows {shape:?}"
            );
        }
    }

    #[test]
    fn a_stack_gives_each_layers_outputs_side_by_side() {
        let dev = Device::Cpu;
        let dir = std::env::temp_dir().join(format!("ego-stack-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let t = |shape: &[usize], seed: f64| {
            let n: usize = shape.iter().product();
            let v: Vec<f32> = (0..n)
                .map(|i| ((i as f64 * 0.37 + seed).sin()) as f32)
                .collect();
            Tensor::from_vec(v, shape, &dev).unwrap()
        };
        let named: Vec<(String, Tensor)> = vec![
            ("a.weight".into(), t(&[3, 4], 0.1)),
            ("a.bias".into(), t(&[3], 0.2)),
            ("b.weight".into(), t(&[2, 4], 0.3)),
            ("b.bias".into(), t(&[2], 0.4)),
        ];
        candle_core::safetensors::save(
            &named.iter().cloned().collect(),
            dir.join("model.safetensors"),
        )
        .unwrap();
        let w = Weights::open(&dir, None, DType::F32, DType::F32, &dev).unwrap();
        let stack = stacked_linear(&w, &[("a", 3), ("b", 2)], 4, true).unwrap();
        let x = t(&[1, 2, 4], 0.5);
        let got = stack.forward(&x).unwrap();
        assert_eq!(got.dims(), &[1, 2, 5]);
        for (name, first, len) in [("a", 0, 3), ("b", 3, 2)] {
            let one = linear(&w, name, len, 4, true).unwrap().forward(&x).unwrap();
            let part = got.narrow(2, first, len).unwrap();
            assert!(max_err(&part, &one) < 1e-6, "{name}");
        }
        // A part of the wrong shape is refused by name.
        let err = stacked_linear(&w, &[("a", 3), ("b", 3)], 4, false).unwrap_err();
        assert!(err.to_string().contains("b.weight"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_blocked_transpose_is_a_transpose() {
        let dev = Device::Cpu;
        let values = |t: Tensor| t.to_dtype(DType::F32).unwrap().to_vec2::<f32>().unwrap();
        for (r, c) in [(1, 1), (3, 70), (65, 33), (100, 1)] {
            let t = Tensor::arange(0f32, (r * c) as f32, &dev)
                .unwrap()
                .reshape((r, c))
                .unwrap();
            for t in [t.clone(), t.to_dtype(DType::BF16).unwrap()] {
                let want = values(t.t().unwrap().contiguous().unwrap());
                assert!(
                    values(transposed(&t).unwrap()) == want,
                    "{:?} {r}x{c}",
                    t.dtype()
                );
            }
        }
    }
}
