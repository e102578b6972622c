//! The Qwen3-VL vision tower: patch embedding (the Conv3d with stride = kernel, as a
//! matrix product), bilinearly interpolated learned positions, 2-D rotary attention over
//! one image at a time, the patch merger and the deepstack mergers.

use candle_core::{DType, Device, Module, Tensor};
use candle_nn::{Activation, LayerNorm};

use crate::attention::{Mask, attend};
use crate::checkpoint::Weights;
use crate::config::VisionConfig;
use crate::error::Result;
use crate::linear::{Dense, linear};

fn layer_norm(w: &Weights, name: &str, dim: usize) -> Result<LayerNorm> {
    Ok(LayerNorm::new(
        w.get(&format!("{name}.weight"), &[dim])?,
        w.get(&format!("{name}.bias"), &[dim])?,
        1e-6,
    ))
}

struct Block {
    norm1: LayerNorm,
    norm2: LayerNorm,
    qkv: Dense,
    proj: Dense,
    fc1: Dense,
    fc2: Dense,
    act: Activation,
    heads: usize,
}

impl Block {
    fn load(w: &Weights, name: &str, c: &VisionConfig) -> Result<Self> {
        let h = c.hidden_size;
        Ok(Self {
            norm1: layer_norm(w, &format!("{name}.norm1"), h)?,
            norm2: layer_norm(w, &format!("{name}.norm2"), h)?,
            qkv: linear(w, &format!("{name}.attn.qkv"), 3 * h, h, true)?,
            proj: linear(w, &format!("{name}.attn.proj"), h, h, true)?,
            fc1: linear(
                w,
                &format!("{name}.mlp.linear_fc1"),
                c.intermediate_size,
                h,
                true,
            )?,
            fc2: linear(
                w,
                &format!("{name}.mlp.linear_fc2"),
                h,
                c.intermediate_size,
                true,
            )?,
            act: c.hidden_act,
            heads: c.num_heads,
        })
    }

    /// One block over the patches of several frames at once: the norms and products run
    /// on all rows together, attention within each frame. The frames of one [`FrameRun`]
    /// share their positions, so their attention runs as one batch: a call per frame made
    /// about 15 kernel launches per frame and block on a GPU (13 frames × 24 blocks).
    fn forward(&self, x: &Tensor, cos: &Tensor, sin: &Tensor, runs: &[FrameRun]) -> Result<Tensor> {
        let (n, h) = x.dims2()?;
        let hd = h / self.heads;
        let qkv = self
            .qkv
            .forward(&self.norm1.forward(x)?)?
            .reshape((n, 3, self.heads, hd))?;
        let scale = 1.0 / (hd as f64).sqrt();
        let frames = runs
            .iter()
            .map(|r| {
                let part = qkv
                    .narrow(0, r.first, r.rows * r.frames)?
                    .reshape((r.frames, r.rows, 3, self.heads, hd))?
                    .permute((2, 0, 3, 1, 4))?; // (3, frames, heads, rows, hd)
                // every frame of the run has the first one's positions
                let (cos, sin) = (
                    cos.narrow(0, r.first, r.rows)?,
                    sin.narrow(0, r.first, r.rows)?,
                );
                let head = |i: usize| part.get(i)?.contiguous();
                let (q, k, v) = (head(0)?, head(1)?, head(2)?);
                let dtype = q.dtype();
                let q = candle_nn::rotary_emb::rope(&q.to_dtype(DType::F32)?, &cos, &sin)?
                    .to_dtype(dtype)?;
                let k = candle_nn::rotary_emb::rope(&k.to_dtype(DType::F32)?, &cos, &sin)?
                    .to_dtype(dtype)?;
                Ok(attend(&q, &k, &v, scale, Mask::Full)?
                    .transpose(1, 2)?
                    .reshape((r.frames * r.rows, h))?)
            })
            .collect::<Result<Vec<_>>>()?;
        let mut frames = frames;
        let o = if frames.len() == 1 {
            frames.remove(0)
        } else {
            Tensor::cat(&frames, 0)?
        };
        let x = crate::kernels::add(x, &self.proj.forward(&o)?)?;
        let m = self.fc2.forward(&activate(
            self.act,
            &self.fc1.forward(&self.norm2.forward(&x)?)?,
        )?)?;
        Ok(crate::kernels::add(&x, &m)?)
    }
}

/// Consecutive frames of one grid (`h × w` patches each) in the batch's patch rows:
/// attention runs within each frame, and frames of one grid have the same positions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct FrameRun {
    /// The first frame's first row.
    first: usize,
    /// Rows per frame (`h · w`).
    rows: usize,
    /// The grid's (h, w).
    grid_hw: [usize; 2],
    /// Frames in the run.
    frames: usize,
}

impl FrameRun {
    /// Appends the `t` frames of an image of `grid_thw` starting at row `first`, joining
    /// the last run where its frames have the same grid and end at `first`.
    fn extend(runs: &mut Vec<FrameRun>, first: usize, [t, h, w]: [usize; 3]) {
        if t == 0 || h * w == 0 {
            return;
        }
        if let Some(last) = runs.last_mut()
            && last.grid_hw == [h, w]
            && last.first + last.rows * last.frames == first
        {
            last.frames += t;
            return;
        }
        runs.push(FrameRun {
            first,
            rows: h * w,
            grid_hw: [h, w],
            frames: t,
        });
    }
}

/// The MLP activation, through the parallel kernel where there is one.
fn activate(act: Activation, x: &Tensor) -> candle_core::Result<Tensor> {
    match act {
        Activation::GeluPytorchTanh => crate::kernels::gelu_pytorch_tanh(x),
        act => act.forward(x),
    }
}

struct Merger {
    norm: LayerNorm,
    fc1: Dense,
    fc2: Dense,
    postshuffle: bool,
    unit: usize,
}

impl Merger {
    fn load(w: &Weights, name: &str, c: &VisionConfig, postshuffle: bool) -> Result<Self> {
        let unit = c.hidden_size * c.spatial_merge_size * c.spatial_merge_size;
        Ok(Self {
            norm: layer_norm(
                w,
                &format!("{name}.norm"),
                if postshuffle { unit } else { c.hidden_size },
            )?,
            fc1: linear(w, &format!("{name}.linear_fc1"), unit, unit, true)?,
            fc2: linear(
                w,
                &format!("{name}.linear_fc2"),
                c.out_hidden_size,
                unit,
                true,
            )?,
            postshuffle,
            unit,
        })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let (n, _) = x.dims2()?;
        let rows = n * x.dim(1)? / self.unit;
        let x = if self.postshuffle {
            self.norm.forward(&x.reshape((rows, self.unit))?)?
        } else {
            self.norm.forward(x)?.reshape((rows, self.unit))?
        };
        // The mergers use nn.GELU() (erf) whatever the config's hidden_act says.
        Ok(self
            .fc2
            .forward(&crate::kernels::gelu_erf(&self.fc1.forward(&x)?)?)?)
    }
}

/// What the tower makes of one image: merged tokens for the LLM, and one tensor per
/// deepstack layer, each `(tokens, out_hidden)`.
#[derive(Debug, Clone)]
pub struct VisionFeatures {
    /// The merger's output.
    pub embeds: Tensor,
    /// The deepstack mergers' outputs, in layer order.
    pub deepstack: Vec<Tensor>,
}

pub(crate) struct VisionModel {
    patch_w: Tensor,
    patch_b: Tensor,
    pos_embed: Tensor,
    blocks: Vec<Block>,
    merger: Merger,
    deepstack: Vec<(usize, Merger)>,
    cfg: VisionConfig,
    inv_freq: Vec<f32>,
    device: Device,
    dtype: DType,
}

impl VisionModel {
    pub(crate) fn load(
        w: &Weights,
        c: &VisionConfig,
        device: &Device,
        dtype: DType,
    ) -> Result<Self> {
        let p = "model.visual";
        let k = c.in_channels * c.temporal_patch_size * c.patch_size * c.patch_size;
        let patch_w = w
            .get(
                &format!("{p}.patch_embed.proj.weight"),
                &[
                    c.hidden_size,
                    c.in_channels,
                    c.temporal_patch_size,
                    c.patch_size,
                    c.patch_size,
                ],
            )?
            .reshape((c.hidden_size, k))?;
        let patch_b = w.get(&format!("{p}.patch_embed.proj.bias"), &[c.hidden_size])?;
        let pos_embed = w.get(
            &format!("{p}.pos_embed.weight"),
            &[c.num_position_embeddings, c.hidden_size],
        )?;
        let blocks = (0..c.depth)
            .map(|i| Block::load(w, &format!("{p}.blocks.{i}"), c))
            .collect::<Result<Vec<_>>>()?;
        let merger = Merger::load(w, &format!("{p}.merger"), c, false)?;
        let deepstack = c
            .deepstack_visual_indexes
            .iter()
            .enumerate()
            .map(|(j, &layer)| {
                Ok((
                    layer,
                    Merger::load(w, &format!("{p}.deepstack_merger_list.{j}"), c, true)?,
                ))
            })
            .collect::<Result<Vec<_>>>()?;
        // Axial rotary: head_dim/2 spatial dims, frequencies at even steps of it.
        let spatial = c.hidden_size / c.num_heads / 2;
        let theta = c.rope_theta() as f32;
        let inv_freq = (0..spatial)
            .step_by(2)
            .map(|i| 1.0 / theta.powf(i as f32 / spatial as f32))
            .collect();
        Ok(Self {
            patch_w,
            patch_b,
            pos_embed,
            blocks,
            merger,
            deepstack,
            cfg: c.clone(),
            inv_freq,
            device: device.clone(),
            dtype,
        })
    }

    /// Encodes one image's patch rows (`grid_t·grid_h·grid_w` × `C·T·P·P`).
    /// The features of several images, encoded together: every product runs on the
    /// patches of all of them (a few large matrix products instead of many small ones,
    /// each of which would stream the whole weight from memory), attention within each
    /// frame. Each image's features are what encoding it alone gives.
    pub(crate) fn encode_batch(
        &self,
        images: &[(&[f32], [usize; 3])],
    ) -> Result<Vec<VisionFeatures>> {
        let mut patches = Vec::with_capacity(images.len());
        let mut positions = Vec::with_capacity(images.len());
        let (mut cos, mut sin) = (Vec::new(), Vec::new());
        let mut segments = Vec::new();
        let mut first = 0;
        for &(pixels, grid_thw) in images {
            let [t, h, w] = grid_thw;
            let n = t * h * w;
            patches.push(Tensor::from_slice(
                pixels,
                (n, pixels.len() / n.max(1)),
                &self.device,
            )?);
            positions.push(self.positions(grid_thw)?);
            let (c, s) = self.rotary(grid_thw)?;
            cos.push(c);
            sin.push(s);
            // Attention runs per frame (cu_seqlens in transformers); an image has one.
            FrameRun::extend(&mut segments, first, [t, h, w]);
            first += n;
        }
        let x = Tensor::cat(&patches, 0)?.to_dtype(self.dtype)?;
        let x = x
            .broadcast_matmul(&self.patch_w.t()?)?
            .broadcast_add(&self.patch_b)?;
        let mut x = (x + Tensor::cat(&positions, 0)?)?;
        let (cos, sin) = (Tensor::cat(&cos, 0)?, Tensor::cat(&sin, 0)?);
        let mut deepstack = Vec::with_capacity(self.deepstack.len());
        for (i, blk) in self.blocks.iter().enumerate() {
            x = blk.forward(&x, &cos, &sin, &segments)?;
            for (layer, m) in &self.deepstack {
                if *layer == i {
                    deepstack.push(m.forward(&x)?);
                }
            }
        }
        let embeds = self.merger.forward(&x)?;
        // Each image's merged rows: its patches over the merge block's area.
        let unit = self.cfg.spatial_merge_size * self.cfg.spatial_merge_size;
        let mut out = Vec::with_capacity(images.len());
        let mut row = 0;
        for &(_, [t, h, w]) in images {
            let rows = t * h * w / unit;
            // Its own compact storage (what the vision cache keeps): `Tensor::copy` would
            // clone the whole batch's storage for every image.
            let part = |f: &Tensor| f.narrow(0, row, rows)?.force_contiguous();
            out.push(VisionFeatures {
                embeds: part(&embeds)?,
                deepstack: deepstack
                    .iter()
                    .map(part)
                    .collect::<candle_core::Result<_>>()?,
            });
            row += rows;
        }
        Ok(out)
    }

    /// (row, col) of each patch in merge-block order, repeated per frame.
    fn patch_coords(&self, [t, h, w]: [usize; 3]) -> Vec<(usize, usize)> {
        let m = self.cfg.spatial_merge_size;
        let mut v = Vec::with_capacity(t * h * w);
        for _ in 0..t {
            for bh in 0..h / m {
                for bw in 0..w / m {
                    for ih in 0..m {
                        for iw in 0..m {
                            v.push((bh * m + ih, bw * m + iw));
                        }
                    }
                }
            }
        }
        v
    }

    /// The learned position grid resampled bilinearly (align_corners) to the image grid.
    fn positions(&self, grid_thw: [usize; 3]) -> Result<Tensor> {
        let side = self.cfg.grid_side();
        let [_, h, w] = grid_thw;
        let taps = |i: usize, size: usize| -> [(usize, f32); 2] {
            // transformers: index * (side - 1) / clamp(size - 1, min=1), in f32.
            let src = (i as f32 * (side - 1) as f32) / (size.max(2) - 1) as f32;
            let f = src.floor();
            let d = src - f;
            let lo = (f as usize).min(side - 1);
            let hi = (f as usize + 1).min(side - 1);
            [(lo, 1.0 - d), (hi, d)]
        };
        let coords = self.patch_coords(grid_thw);
        let n = coords.len();
        let mut idx = vec![vec![0u32; n]; 4];
        let mut wt = vec![vec![0f32; n]; 4];
        for (j, &(r, c)) in coords.iter().enumerate() {
            let (hr, wc) = (taps(r, h), taps(c, w));
            for (a, &(hi, hw)) in hr.iter().enumerate() {
                for (b, &(wi, ww)) in wc.iter().enumerate() {
                    idx[a * 2 + b][j] = (hi * side + wi) as u32;
                    wt[a * 2 + b][j] = hw * ww;
                }
            }
        }
        let table = self.pos_embed.to_dtype(DType::F32)?;
        let mut sum: Option<Tensor> = None;
        for k in 0..4 {
            let i = Tensor::from_slice(&idx[k], n, &self.device)?;
            let wk = Tensor::from_slice(&wt[k], (n, 1), &self.device)?;
            let term = table.index_select(&i, 0)?.broadcast_mul(&wk)?;
            sum = Some(match sum {
                None => term,
                Some(s) => (s + term)?,
            });
        }
        match sum {
            Some(s) => Ok(s.to_dtype(self.dtype)?),
            None => Ok(Tensor::zeros(
                (n, self.cfg.hidden_size),
                self.dtype,
                &self.device,
            )?),
        }
    }

    /// cos/sin half-tables `(patches, head_dim/2)`: row frequencies, then column ones.
    fn rotary(&self, grid_thw: [usize; 3]) -> Result<(Tensor, Tensor)> {
        let coords = self.patch_coords(grid_thw);
        let q = self.inv_freq.len();
        let mut cos = Vec::with_capacity(coords.len() * 2 * q);
        let mut sin = Vec::with_capacity(coords.len() * 2 * q);
        for &(r, c) in &coords {
            for pos in [r, c] {
                for &f in &self.inv_freq {
                    let a = pos as f32 * f;
                    cos.push(a.cos());
                    sin.push(a.sin());
                }
            }
        }
        let n = coords.len();
        Ok((
            Tensor::from_vec(cos, (n, 2 * q), &self.device)?,
            Tensor::from_vec(sin, (n, 2 * q), &self.device)?,
        ))
    }
}
