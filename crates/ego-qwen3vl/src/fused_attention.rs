//! Attention on the CPU in f32 as one parallel kernel: every (batch, head, block of query
//! rows) is a rayon task that multiplies its queries by the keys it may see, takes the
//! softmax in place and multiplies by the values, in a score buffer of its own.
//!
//! Against candle's ops (the chunked path in [`crate::attention`]) this removes, per
//! layer: the copies of `Kᵀ` and `V` (read through their strides here), the one-thread
//! passes for the scale, the mask and the dtype casts over the whole score matrix, the
//! masked half of a causal score matrix (never computed), and the expanded copy of the
//! keys and values of grouped-query attention (a query head reads its group's key head).
//! Issue 22's profile had attention at a quarter of the vision tower's time.

use candle_core::{CpuStorage, DType, Layout, Result, Storage, Tensor};
use rayon::prelude::*;

use crate::attention::Mask;
use crate::gemm_call::{MatRef, multiply};
use crate::kernels::softmax_rows;

/// Score values one task holds at most (4 megabytes of f32).
const TASK_SCORES: usize = 1 << 20;
/// Query rows per task at most.
const TASK_ROWS: usize = 64;

/// A 4-D f32 tensor `(batch, heads, rows, dim)` read through its layout.
struct Heads<'a> {
    data: &'a [f32],
    start: usize,
    stride: [usize; 4],
}

impl<'a> Heads<'a> {
    fn new(data: &'a [f32], layout: &Layout) -> Option<Self> {
        let stride: [usize; 4] = layout.stride().try_into().ok()?;
        Some(Self {
            data,
            start: layout.start_offset(),
            stride,
        })
    }

    /// `rows × cols` of head (`b`, `h`) from row `first`.
    fn matrix(&self, b: usize, h: usize, first: usize, rows: usize, cols: usize) -> MatRef<'a> {
        MatRef {
            data: self.data,
            offset: self.start + b * self.stride[0] + h * self.stride[1] + first * self.stride[2],
            rows,
            cols,
            row_stride: self.stride[2],
            col_stride: self.stride[3],
        }
    }

    /// The transpose of head (`b`, `h`)'s first `cols` rows: `rows` is the head's width.
    fn transposed(&self, b: usize, h: usize, rows: usize, cols: usize) -> MatRef<'a> {
        MatRef {
            data: self.data,
            offset: self.start + b * self.stride[0] + h * self.stride[1],
            rows,
            cols,
            row_stride: self.stride[3],
            col_stride: self.stride[2],
        }
    }
}

/// The attention of `q` `(b, h, l, d)` over `k`, `v` `(b, h / g, s, d)` (`g` query heads
/// per key head), or `None` where the kernel does not apply (not f32 on the CPU, or
/// shapes it does not take): the caller then uses candle's ops.
pub(crate) fn attend(
    q: &Tensor,
    k: &Tensor,
    v: &Tensor,
    scale: f64,
    mask: Mask,
) -> Option<Result<Tensor>> {
    if [q, k, v].iter().any(|t| t.dtype() != DType::F32) || !q.device().is_cpu() {
        return None;
    }
    let (b, h, l, d) = q.dims4().ok()?;
    let (kb, kvh, s, kd) = k.dims4().ok()?;
    if v.dims4().ok()? != (kb, kvh, s, kd) || kb != b || kd != d || kvh == 0 || h % kvh != 0 {
        return None;
    }
    let (qs, ql) = q.storage_and_layout();
    let (ks, kl) = k.storage_and_layout();
    let (vs, vl) = v.storage_and_layout();
    let (
        Storage::Cpu(CpuStorage::F32(qd)),
        Storage::Cpu(CpuStorage::F32(kd)),
        Storage::Cpu(CpuStorage::F32(vd)),
    ) = (&*qs, &*ks, &*vs)
    else {
        return None;
    };
    let (qh, kh, vh) = (
        Heads::new(qd, ql)?,
        Heads::new(kd, kl)?,
        Heads::new(vd, vl)?,
    );
    let shape = Shape {
        b,
        h,
        l,
        d,
        s,
        group: h / kvh,
    };
    let out = run(&qh, &kh, &vh, shape, scale as f32, mask);
    Some(out.and_then(|out| Tensor::from_vec(out, (b, h, l, d), q.device())))
}

#[derive(Debug, Clone, Copy)]
struct Shape {
    b: usize,
    h: usize,
    l: usize,
    d: usize,
    s: usize,
    group: usize,
}

fn run(q: &Heads, k: &Heads, v: &Heads, sh: Shape, scale: f32, mask: Mask) -> Result<Vec<f32>> {
    let rows = (TASK_SCORES / sh.s.max(1)).clamp(1, TASK_ROWS);
    let mut out = vec![0f32; sh.b * sh.h * sh.l * sh.d];
    if out.is_empty() {
        return Ok(out);
    }
    // One task per (batch, head); each reuses its score buffer over its blocks of rows.
    out.par_chunks_mut(sh.l * sh.d)
        .enumerate()
        .try_for_each_init(Vec::new, |scores, (bh, head_out)| {
            let (b, h) = (bh / sh.h, bh % sh.h);
            let g = h / sh.group;
            for (block, o) in head_out.chunks_mut(rows * sh.d).enumerate() {
                let first = block * rows;
                let n = o.len() / sh.d;
                let (keys, offset) = match mask {
                    Mask::Full => (sh.s, None),
                    Mask::Causal { offset } => ((offset + first + n).min(sh.s), Some(offset)),
                };
                if keys == 0 {
                    o.fill(0.0);
                    continue;
                }
                scores.resize(n * keys, 0.0);
                let qm = q.matrix(b, h, first, n, sh.d);
                multiply(scores, qm, k.transposed(b, g, sh.d, keys), scale, false)?;
                softmax_rows(scores, keys, |i| match offset {
                    None => keys,
                    Some(offset) => offset + first + i + 1,
                });
                let p = MatRef {
                    data: scores,
                    offset: 0,
                    rows: n,
                    cols: keys,
                    row_stride: keys,
                    col_stride: 1,
                };
                multiply(o, p, v.matrix(b, g, 0, keys, sh.d), 1.0, false)?;
            }
            Ok::<(), candle_core::Error>(())
        })?;
    Ok(out)
}
