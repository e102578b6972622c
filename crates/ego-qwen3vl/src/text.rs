//! The Qwen3-VL language model: decoder layers with q/k RMSNorm, grouped-query causal
//! attention over a reusable KV cache, interleaved M-RoPE, deepstack injection into the
//! first layers, and the output head.

use candle_core::{DType, Device, Module, Tensor};
use candle_nn::kv_cache::KvCache;
use candle_nn::{Activation, Embedding, RmsNorm};

use crate::attention::{Mask, attend};
use crate::checkpoint::Weights;
use crate::config::{Config, TextConfig};
use crate::error::Result;
use crate::linear::{Dense, linear, stacked_linear};

fn rms_norm(w: &Weights, name: &str, dim: usize, eps: f64) -> Result<RmsNorm> {
    Ok(RmsNorm::new(w.get(&format!("{name}.weight"), &[dim])?, eps))
}

struct Attention {
    /// `q_proj`, `k_proj` and `v_proj` as one product: their outputs side by side.
    qkv: Dense,
    o: Dense,
    q_norm: RmsNorm,
    k_norm: RmsNorm,
    heads: usize,
    kv_heads: usize,
    head_dim: usize,
}

struct Layer {
    input_norm: RmsNorm,
    post_norm: RmsNorm,
    attn: Attention,
    /// `gate_proj` and `up_proj` as one product: the gate's outputs, then the up's.
    gate_up: Dense,
    down: Dense,
    act: Activation,
}

impl Layer {
    fn load(w: &Weights, p: &str, c: &TextConfig) -> Result<Self> {
        let (h, hd) = (c.hidden_size, c.head_dim());
        let (nh, nkv) = (c.num_attention_heads, c.num_key_value_heads);
        let b = c.attention_bias;
        Ok(Self {
            input_norm: rms_norm(w, &format!("{p}.input_layernorm"), h, c.rms_norm_eps)?,
            post_norm: rms_norm(
                w,
                &format!("{p}.post_attention_layernorm"),
                h,
                c.rms_norm_eps,
            )?,
            attn: Attention {
                qkv: stacked_linear(
                    w,
                    &[
                        (&format!("{p}.self_attn.q_proj"), nh * hd),
                        (&format!("{p}.self_attn.k_proj"), nkv * hd),
                        (&format!("{p}.self_attn.v_proj"), nkv * hd),
                    ],
                    h,
                    b,
                )?,
                o: linear(w, &format!("{p}.self_attn.o_proj"), h, nh * hd, b)?,
                q_norm: rms_norm(w, &format!("{p}.self_attn.q_norm"), hd, c.rms_norm_eps)?,
                k_norm: rms_norm(w, &format!("{p}.self_attn.k_norm"), hd, c.rms_norm_eps)?,
                heads: nh,
                kv_heads: nkv,
                head_dim: hd,
            },
            gate_up: stacked_linear(
                w,
                &[
                    (&format!("{p}.mlp.gate_proj"), c.intermediate_size),
                    (&format!("{p}.mlp.up_proj"), c.intermediate_size),
                ],
                h,
                false,
            )?,
            down: linear(
                w,
                &format!("{p}.mlp.down_proj"),
                h,
                c.intermediate_size,
                false,
            )?,
            act: c.hidden_act,
        })
    }

    fn forward(&self, x: &Tensor, rope: &Rope, cache: &mut KvCache) -> Result<Tensor> {
        let a = &self.attn;
        let (b, l, _) = x.dims3()?;
        let hx = self.input_norm.forward(x)?;
        let qkv = a.qkv.forward(&hx)?;
        let (nq, nkv) = (a.heads * a.head_dim, a.kv_heads * a.head_dim);
        // For one token the three parts are contiguous views; for more, `reshape` copies.
        let q = qkv.narrow(2, 0, nq)?.reshape((b, l, a.heads, a.head_dim))?;
        let k = qkv
            .narrow(2, nq, nkv)?
            .reshape((b, l, a.kv_heads, a.head_dim))?;
        let v = qkv
            .narrow(2, nq + nkv, nkv)?
            .reshape((b, l, a.kv_heads, a.head_dim))?;
        let q = a.q_norm.forward(&q)?.transpose(1, 2)?.contiguous()?;
        let k = a.k_norm.forward(&k)?.transpose(1, 2)?.contiguous()?;
        let v = v.transpose(1, 2)?.contiguous()?;
        let q = candle_nn::rotary_emb::rope(&q, &rope.cos, &rope.sin)?;
        let k = candle_nn::rotary_emb::rope(&k, &rope.cos, &rope.sin)?;
        let offset = cache.current_seq_len();
        let (k, v) = cache.append(&k, &v)?;
        let rep = a.heads / a.kv_heads;
        let scale = 1.0 / (a.head_dim as f64).sqrt();
        let softmax = |att: Tensor| -> candle_core::Result<Tensor> {
            let dtype = att.dtype();
            candle_nn::ops::softmax_last_dim(&att.to_dtype(DType::F32)?)?.to_dtype(dtype)
        };
        let o = if l == 1 {
            // One new token (decoding): each KV head's `rep` query heads are the rows of
            // one product over the cache as it lies, with no expanded or transposed copy
            // of the whole cache per layer and token.
            let qg = q.reshape((b, a.kv_heads, rep, a.head_dim))?;
            let att = softmax((qg.matmul(&k.t()?)? * scale)?)?;
            att.matmul(&v)?.reshape((b, a.heads, 1, a.head_dim))?
        } else {
            attend(&q, &k, &v, scale, Mask::Causal { offset })?
        };
        let o = o.transpose(1, 2)?.reshape((b, l, a.heads * a.head_dim))?;
        let x = crate::kernels::add(x, &a.o.forward(&o)?)?;
        let hx = self.post_norm.forward(&x)?;
        let gate_up = self.gate_up.forward(&hx)?;
        let m = self.down.forward(&match self.act {
            Activation::Silu => crate::kernels::silu_mul_halves(&gate_up)?,
            act => {
                let (gate, up) = crate::kernels::halves(&gate_up)?;
                (act.forward(&gate)? * up)?
            }
        })?;
        Ok(crate::kernels::add(&x, &m)?)
    }
}

/// cos/sin half-tables for the tokens of one forward pass.
pub(crate) struct Rope {
    cos: Tensor,
    sin: Tensor,
}

/// Deepstack features for one prefill: sequence positions of the image tokens and, per
/// layer, the rows to add there.
pub(crate) struct Deepstack {
    pub(crate) positions: Tensor,
    pub(crate) features: Vec<Tensor>,
}

pub(crate) struct TextModel {
    embed: Embedding,
    layers: Vec<Layer>,
    norm: RmsNorm,
    lm_head: Dense,
    caches: Vec<KvCache>,
    /// inv_freq[j] with the axis (0 = t, 1 = h, 2 = w) each frequency takes.
    freqs: Vec<(f32, usize)>,
    device: Device,
    dtype: DType,
    vocab: usize,
}

impl TextModel {
    pub(crate) fn load(w: &Weights, c: &Config, device: &Device, dtype: DType) -> Result<Self> {
        let t = &c.text_config;
        let p = "model.language_model";
        let embed_w = w.matrix(
            &format!("{p}.embed_tokens.weight"),
            &[t.vocab_size, t.hidden_size],
        )?;
        let layers = (0..t.num_hidden_layers)
            .map(|i| Layer::load(w, &format!("{p}.layers.{i}"), t))
            .collect::<Result<Vec<_>>>()?;
        let norm = rms_norm(w, &format!("{p}.norm"), t.hidden_size, t.rms_norm_eps)?;
        // Tied checkpoints may still carry an lm_head copy; transformers uses the embedding.
        let lm_head = if c.tied_embeddings() {
            Dense::rows(embed_w.clone())?
        } else {
            Dense::rows(w.matrix("lm_head.weight", &[t.vocab_size, t.hidden_size])?)?
        };
        let hd = t.head_dim();
        let half = hd / 2;
        let theta = t.rope_theta() as f32;
        let s = t.mrope_section();
        let freqs = (0..half)
            .map(|j| {
                let f = 1.0 / theta.powf((2 * j) as f32 / hd as f32);
                let axis = if j % 3 == 1 && j < 3 * s[1] {
                    1
                } else if j % 3 == 2 && j < 3 * s[2] {
                    2
                } else {
                    0
                };
                (f, axis)
            })
            .collect();
        let caches = (0..t.num_hidden_layers)
            .map(|_| KvCache::new(2, 1))
            .collect();
        Ok(Self {
            embed: Embedding::new(embed_w, t.hidden_size),
            layers,
            norm,
            lm_head,
            caches,
            freqs,
            device: device.clone(),
            dtype,
            vocab: t.vocab_size,
        })
    }

    pub(crate) fn vocab(&self) -> usize {
        self.vocab
    }

    pub(crate) fn embed(&self, ids: &[u32]) -> Result<Tensor> {
        let t = Tensor::from_slice(ids, ids.len(), &self.device)?;
        // The table may be stored narrower than the compute dtype (bf16 on the CPU).
        Ok(self.embed.forward(&t)?.to_dtype(self.dtype)?)
    }

    /// Empties the caches for a request of at most `capacity` tokens. Each allocates its
    /// buffer once, at that size, on its first append, and never grows it after
    /// (candle's `KvCache::reset` would drop the buffer too, so none is kept).
    pub(crate) fn reset(&mut self, capacity: usize) {
        for c in &mut self.caches {
            *c = KvCache::new(2, capacity.max(1));
        }
    }

    fn rope(&self, positions: &[[u32; 3]]) -> Result<Rope> {
        let n = positions.len();
        let half = self.freqs.len();
        let mut cos = Vec::with_capacity(n * half);
        let mut sin = Vec::with_capacity(n * half);
        for p in positions {
            for &(f, axis) in &self.freqs {
                let a = p[axis] as f32 * f;
                cos.push(a.cos());
                sin.push(a.sin());
            }
        }
        Ok(Rope {
            cos: Tensor::from_vec(cos, (n, half), &self.device)?.to_dtype(self.dtype)?,
            sin: Tensor::from_vec(sin, (n, half), &self.device)?.to_dtype(self.dtype)?,
        })
    }

    /// Runs `embeds` (`(tokens, hidden)`) at 3-D `positions` after what the cache holds and
    /// returns the last token's logits (f32, `vocab`).
    pub(crate) fn forward(
        &mut self,
        embeds: &Tensor,
        positions: &[[u32; 3]],
        deepstack: Option<&Deepstack>,
    ) -> Result<Tensor> {
        let l = embeds.dim(0)?;
        let rope = self.rope(positions)?;
        let mut x = embeds.unsqueeze(0)?;
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(&x, &rope, &mut self.caches[i])?;
            if let Some(ds) = deepstack
                && let Some(f) = ds.features.get(i)
            {
                x = x.squeeze(0)?.index_add(&ds.positions, f, 0)?.unsqueeze(0)?;
            }
        }
        let last = x.narrow(1, l - 1, 1)?;
        let h = self.norm.forward(&last)?;
        let logits = self.lm_head.forward(&h)?;
        Ok(logits.flatten_all()?.to_dtype(DType::F32)?)
    }
}
