//! Scaled dot-product attention in bounded memory, for the vision tower and the text
//! model's prefill.
//!
//! The score matrix of `l` queries over `s` keys is `heads · l · s` values: 34 GB for the
//! 65,536 patches of one 4096×4096 image on two heads. Here the queries are taken in
//! row chunks, so one chunk's scores hold at most [`SCORE_BUDGET`] values whatever the
//! sequence length. Every row's softmax is its own, so chunking changes no result; the
//! causal mask is built per chunk instead of once as an `l · s` matrix.

use candle_core::{DType, Device, Result, Tensor};

/// Most score values one chunk of queries holds (`batch · heads · rows · keys`): 16 Mi
/// values, 64 megabytes in f32, plus as much again for the softmax's copy.
pub(crate) const SCORE_BUDGET: usize = 1 << 24;

/// Which keys a query may see.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Mask {
    /// All of them (the vision tower, one image at a time).
    Full,
    /// Keys up to its own position; `offset` keys (a cache) come before the first query.
    Causal {
        /// Keys before the first query.
        offset: usize,
    },
}

/// Query rows per chunk so that `batch_heads · rows · keys` stays within `budget`
/// (at least one row).
fn rows_per_chunk(batch_heads: usize, keys: usize, queries: usize, budget: usize) -> usize {
    (budget / (batch_heads * keys).max(1)).clamp(1, queries.max(1))
}

/// The additive mask (0 or -inf) of query rows `first..first + rows` over `keys` keys,
/// made on `device` itself: key `j` is hidden from query row `i` where
/// `j > offset + first + i`. On a GPU a mask filled on the host went up once per chunk
/// of every layer (about 600 MB per 2k-token prefill of a 36-layer model); here it is a
/// comparison of two small ranges and a select.
fn causal_mask(
    first: usize,
    rows: usize,
    keys: usize,
    offset: usize,
    device: &Device,
) -> Result<Tensor> {
    let index = |v: usize| {
        u32::try_from(v).map_err(|_| candle_core::Error::Msg(format!("position {v} past u32")))
    };
    let seen = index(offset + first)?;
    let queries =
        Tensor::arange(seen, index(offset + first + rows)?, device)?.reshape((rows, 1))?;
    let key_pos = Tensor::arange(0, index(keys)?, device)?.reshape((1, keys))?;
    let hidden = key_pos.broadcast_gt(&queries)?;
    let ninf = Tensor::full(f32::NEG_INFINITY, (rows, keys), device)?;
    hidden.where_cond(&ninf, &ninf.zeros_like()?)
}

/// `softmax(q·kᵀ·scale + mask)·v` for `q` `(b, h, l, d)` and `k`, `v` `(b, h / g, s, d)`
/// (grouped-query attention: `g` query heads share a key head); the softmax is taken in
/// f32. Returns `(b, h, l, d)`. f32 on the CPU runs the fused kernel
/// ([`crate::fused_attention`]); anything else candle's ops in chunks.
pub(crate) fn attend(q: &Tensor, k: &Tensor, v: &Tensor, scale: f64, mask: Mask) -> Result<Tensor> {
    if let Some(out) = crate::fused_attention::attend(q, k, v, scale, mask) {
        return out;
    }
    let (k, v) = expand_groups(q, k, v)?;
    attend_within(q, &k, &v, scale, mask, SCORE_BUDGET)
}

/// `k` and `v` with each key head repeated for the query heads of its group.
fn expand_groups(q: &Tensor, k: &Tensor, v: &Tensor) -> Result<(Tensor, Tensor)> {
    let heads = q.dim(1)?;
    let (b, kvh, s, d) = k.dims4()?;
    if kvh == heads {
        return Ok((k.clone(), v.clone()));
    }
    let rep = heads / kvh.max(1);
    let expand = |t: &Tensor| -> Result<Tensor> {
        t.unsqueeze(2)?
            .expand((b, kvh, rep, s, d))?
            .reshape((b, kvh * rep, s, d))
    };
    Ok((expand(k)?, expand(v)?))
}

fn attend_within(
    q: &Tensor,
    k: &Tensor,
    v: &Tensor,
    scale: f64,
    mask: Mask,
    budget: usize,
) -> Result<Tensor> {
    let (b, h, l, _) = q.dims4()?;
    let s = k.dim(2)?;
    let dtype = q.dtype();
    let rows = rows_per_chunk(b * h, s, l, budget);
    let kt = k.t()?.contiguous()?;
    let v = v.contiguous()?;
    let mut outputs = Vec::with_capacity(l.div_ceil(rows));
    let mut first = 0;
    while first < l {
        let n = rows.min(l - first);
        let qc = if n == l {
            q.clone()
        } else {
            q.narrow(2, first, n)?.contiguous()?
        };
        let mut scores = (qc.matmul(&kt)? * scale)?.to_dtype(DType::F32)?;
        if let Mask::Causal { offset } = mask {
            scores = scores.broadcast_add(&causal_mask(first, n, s, offset, q.device())?)?;
        }
        let weights = candle_nn::ops::softmax_last_dim(&scores)?.to_dtype(dtype)?;
        outputs.push(weights.matmul(&v)?);
        first += n;
    }
    if outputs.len() == 1 {
        Ok(outputs.remove(0))
    } else {
        Tensor::cat(&outputs, 2)
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Tensor};

    use super::*;
    use crate::test_support::max_err;

    /// The mask filled on the host, as it was made before [`causal_mask`]: the reference.
    fn causal_rows(first: usize, rows: usize, keys: usize, offset: usize) -> Vec<f32> {
        let mut m = vec![0f32; rows * keys];
        for i in 0..rows {
            let visible = offset + first + i + 1;
            for v in &mut m[i * keys + visible.min(keys)..(i + 1) * keys] {
                *v = f32::NEG_INFINITY;
            }
        }
        m
    }

    fn random(shape: (usize, usize, usize, usize), seed: u64) -> Tensor {
        let mut rng = ego_rng::Rng::new(seed);
        let n = shape.0 * shape.1 * shape.2 * shape.3;
        let v: Vec<f32> = (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
    }

    /// The unchunked reference: one score matrix with the whole mask.
    fn reference(q: &Tensor, k: &Tensor, v: &Tensor, scale: f64, offset: Option<usize>) -> Tensor {
        let (_, _, l, _) = q.dims4().unwrap();
        let s = k.dim(2).unwrap();
        let mut scores = (q.matmul(&k.t().unwrap()).unwrap() * scale).unwrap();
        if let Some(offset) = offset {
            let m = Tensor::from_vec(causal_rows(0, l, s, offset), (l, s), &Device::Cpu).unwrap();
            scores = scores.broadcast_add(&m).unwrap();
        }
        candle_nn::ops::softmax_last_dim(&scores)
            .unwrap()
            .matmul(v)
            .unwrap()
    }

    #[test]
    fn chunked_attention_equals_one_score_matrix() {
        let q = random((1, 3, 37, 8), 1);
        let k = random((1, 3, 41, 8), 2);
        let v = random((1, 3, 41, 8), 3);
        // A budget of 2 rows × 3 heads × 41 keys forces 19 chunks.
        let budget = 2 * 3 * 41;
        let full = attend_within(&q, &k, &v, 0.3, Mask::Full, budget).unwrap();
        assert!(max_err(&full, &reference(&q, &k, &v, 0.3, None)) < 1e-6);
        let causal = attend_within(&q, &k, &v, 0.3, Mask::Causal { offset: 4 }, budget).unwrap();
        assert!(max_err(&causal, &reference(&q, &k, &v, 0.3, Some(4))) < 1e-6);
        assert!(
            max_err(&full, &causal) > 1e-3,
            "the mask changes the answer"
        );
    }

    #[test]
    fn chunks_stay_within_the_budget() {
        // 65,536 patches on 2 heads: 128 rows per chunk, 2 · 128 · 65,536 = 16 Mi values.
        let rows = rows_per_chunk(2, 65_536, 65_536, SCORE_BUDGET);
        assert_eq!(rows, 128);
        assert!(2 * rows * 65_536 <= SCORE_BUDGET);
        assert_eq!(rows_per_chunk(64, SCORE_BUDGET, 10, SCORE_BUDGET), 1);
        assert_eq!(rows_per_chunk(1, 10, 5, SCORE_BUDGET), 5);
    }

    #[test]
    fn the_causal_mask_hides_later_keys() {
        let m = causal_rows(1, 2, 5, 2);
        let ninf = f32::NEG_INFINITY;
        assert_eq!(m, vec![0.0, 0.0, 0.0, 0.0, ninf, 0.0, 0.0, 0.0, 0.0, 0.0]);
        for (first, rows, keys, offset) in [(1, 2, 5, 2), (0, 7, 7, 0), (3, 4, 20, 9), (0, 1, 1, 0)]
        {
            let on_device = causal_mask(first, rows, keys, offset, &Device::Cpu).unwrap();
            let on_device: Vec<f32> = on_device.flatten_all().unwrap().to_vec1().unwrap();
            assert_eq!(
                on_device,
                causal_rows(first, rows, keys, offset),
                "{first} {rows} {keys} {offset}"
            );
        }
    }
}
