//! Pixels and prompt: the Qwen2-VL/Qwen3-VL image processor (smart resize, PIL bicubic,
//! rescale and normalize, patchify) and the chat template with image-token expansion.

use std::path::Path;

use image::RgbImage;
use minijinja::{Environment, Value};

use crate::config::{PreprocessorConfig, VisionConfig, read_json};
use crate::error::{Error, Result};

/// An image ready for the vision tower.
#[derive(Debug, Clone)]
pub struct ProcessedImage {
    /// Patch rows, `grid_t·grid_h·grid_w` of them, each `C·T·P·P` values, in the
    /// merge-block order of transformers' processor.
    pub pixel_values: Vec<f32>,
    /// `[t, h, w]` in patches.
    pub grid_thw: [usize; 3],
    /// Width and height after the smart resize.
    pub resized: (u32, u32),
}

impl ProcessedImage {
    /// Values per patch row.
    pub fn row_len(&self) -> usize {
        self.pixel_values.len() / self.patches().max(1)
    }

    /// Patch rows.
    pub fn patches(&self) -> usize {
        self.grid_thw.iter().product()
    }
}

/// The Qwen2-VL image processor as transformers implements it (the PIL backend).
#[derive(Debug, Clone)]
pub struct ImageProcessor {
    patch: usize,
    temporal: usize,
    merge: usize,
    mean: [f32; 3],
    std: [f32; 3],
    min_pixels: u64,
    max_pixels: u64,
    rescale: f64,
    do_resize: bool,
    do_rescale: bool,
    do_normalize: bool,
}

impl ImageProcessor {
    /// From `preprocessor_config.json`, with the vision config's patch sizes as fallback.
    pub fn new(pp: &PreprocessorConfig, vision: &VisionConfig) -> Result<Self> {
        let triple = |v: &Option<Vec<f64>>, default: [f32; 3], name: &str| -> Result<[f32; 3]> {
            match v {
                None => Ok(default),
                Some(v) if v.len() == 3 => Ok([v[0] as f32, v[1] as f32, v[2] as f32]),
                Some(v) => Err(Error::Unsupported(format!(
                    "preprocessor {name} has {} entries, expected 3",
                    v.len()
                ))),
            }
        };
        if let Some(r) = pp.resample
            && r != 3
        {
            return Err(Error::Unsupported(format!(
                "preprocessor resample {r} (only 3, bicubic)"
            )));
        }
        let size = pp.size.clone().unwrap_or_default();
        let p = Self {
            patch: pp.patch_size.unwrap_or(vision.patch_size),
            temporal: pp.temporal_patch_size.unwrap_or(vision.temporal_patch_size),
            merge: pp.merge_size.unwrap_or(vision.spatial_merge_size),
            // OPENAI_CLIP_MEAN / STD, the processor class defaults.
            mean: triple(
                &pp.image_mean,
                [0.481_454_66, 0.457_827_5, 0.408_210_73],
                "image_mean",
            )?,
            std: triple(
                &pp.image_std,
                [0.268_629_54, 0.261_302_6, 0.275_777_1],
                "image_std",
            )?,
            // As transformers' processor: top-level `min_pixels`/`max_pixels` override
            // `size`'s `shortest_edge`/`longest_edge` (its backward compatibility).
            min_pixels: pp.min_pixels.or(size.shortest_edge).unwrap_or(56 * 56),
            max_pixels: pp
                .max_pixels
                .or(size.longest_edge)
                .unwrap_or(28 * 28 * 1280),
            rescale: pp.rescale_factor.unwrap_or(1.0 / 255.0),
            do_resize: pp.do_resize.unwrap_or(true),
            do_rescale: pp.do_rescale.unwrap_or(true),
            do_normalize: pp.do_normalize.unwrap_or(true),
        };
        if p.patch != vision.patch_size
            || p.temporal != vision.temporal_patch_size
            || p.merge != vision.spatial_merge_size
        {
            return Err(Error::Unsupported(format!(
                "preprocessor patch {}x{} merge {} differs from the vision config's {}x{} merge {}",
                p.patch,
                p.temporal,
                p.merge,
                vision.patch_size,
                vision.temporal_patch_size,
                vision.spatial_merge_size
            )));
        }
        Ok(p)
    }

    /// Reads `preprocessor_config.json` from a checkpoint folder.
    pub fn from_dir(dir: &Path, vision: &VisionConfig) -> Result<Self> {
        let pp: PreprocessorConfig =
            read_json(&dir.join("preprocessor_config.json"), "preprocessor config")?;
        Self::new(&pp, vision)
    }

    /// The side every resized dimension is a multiple of (patch · merge, 32 for Qwen3-VL).
    pub fn factor(&self) -> usize {
        self.patch * self.merge
    }

    /// transformers' `smart_resize`: the (height, width) an image of this size becomes.
    pub fn smart_resize(&self, height: u32, width: u32) -> std::result::Result<(u32, u32), String> {
        if height == 0 || width == 0 {
            return Err(format!("empty image {width}x{height}"));
        }
        let (h, w) = (f64::from(height), f64::from(width));
        if h.max(w) / h.min(w) > 200.0 {
            return Err(format!("aspect ratio of {width}x{height} is over 200"));
        }
        let f = self.factor() as f64;
        let mut hb = (h / f).round_ties_even() * f;
        let mut wb = (w / f).round_ties_even() * f;
        if hb * wb > self.max_pixels as f64 {
            let beta = ((h * w) / self.max_pixels as f64).sqrt();
            hb = f.max((h / beta / f).floor() * f);
            wb = f.max((w / beta / f).floor() * f);
        } else if hb * wb < self.min_pixels as f64 {
            let beta = (self.min_pixels as f64 / (h * w)).sqrt();
            hb = (h * beta / f).ceil() * f;
            wb = (w * beta / f).ceil() * f;
        }
        if hb < 1.0 || wb < 1.0 || hb > f64::from(u16::MAX) || wb > f64::from(u16::MAX) {
            return Err(format!("resized size {wb}x{hb} is out of range"));
        }
        Ok((hb as u32, wb as u32))
    }

    /// `<|image_pad|>` tokens an image of this grid takes.
    pub fn tokens_for_grid(&self, grid_thw: [usize; 3]) -> usize {
        grid_thw.iter().product::<usize>() / (self.merge * self.merge)
    }

    /// The (height, width) the vision tower sees of a `width`×`height` image:
    /// [`ImageProcessor::smart_resize`]'s, or the image's own with `do_resize` off, which
    /// must then be a multiple of the patch factor.
    pub fn processed_size(
        &self,
        height: u32,
        width: u32,
    ) -> std::result::Result<(u32, u32), String> {
        let (rh, rw) = if self.do_resize {
            self.smart_resize(height, width)?
        } else {
            (height, width)
        };
        let f = self.factor() as u32;
        if rh % f != 0 || rw % f != 0 {
            return Err(format!("{rw}x{rh} is not a multiple of {f}"));
        }
        Ok((rh, rw))
    }

    /// Resizes, rescales, normalizes and patchifies one image.
    pub fn process(&self, image: &RgbImage, index: usize) -> Result<ProcessedImage> {
        let (width, height) = image.dimensions();
        let (rh, rw) = self
            .processed_size(height, width)
            .map_err(|message| Error::Image { index, message })?;
        let resized;
        let img = if (rw, rh) == (width, height) {
            image
        } else {
            resized = resize_bicubic(image, rw, rh);
            &resized
        };
        let (p, t, m) = (self.patch, self.temporal, self.merge);
        let (gh, gw) = (rh as usize / p, rw as usize / p);
        let row = 3 * t * p * p;
        let mut out = vec![0f32; gh * gw * row];
        let raw = img.as_raw();
        let value = |y: usize, x: usize, c: usize| -> f32 {
            let v = raw[(y * rw as usize + x) * 3 + c];
            let mut v = if self.do_rescale {
                (f64::from(v) * self.rescale) as f32
            } else {
                f32::from(v)
            };
            if self.do_normalize {
                v = (v - self.mean[c]) / self.std[c];
            }
            v
        };
        // Rows in (block_h, block_w, in_h, in_w) order; each row (C, T, P, P) with the
        // single frame repeated T times, as transformers' patchify.
        let mut r = 0;
        for bh in 0..gh / m {
            for bw in 0..gw / m {
                for ih in 0..m {
                    for iw in 0..m {
                        let (py, px) = ((bh * m + ih) * p, (bw * m + iw) * p);
                        let base = r * row;
                        for c in 0..3 {
                            for y in 0..p {
                                for x in 0..p {
                                    let v = value(py + y, px + x, c);
                                    for tt in 0..t {
                                        out[base + ((c * t + tt) * p + y) * p + x] = v;
                                    }
                                }
                            }
                        }
                        r += 1;
                    }
                }
            }
        }
        Ok(ProcessedImage {
            pixel_values: out,
            grid_thw: [1, gh, gw],
            resized: (rw, rh),
        })
    }
}

// ---- PIL's bicubic resampling (libImaging/Resample.c), 8 bits per channel ----

const PRECISION_BITS: u32 = 32 - 8 - 2;

fn bicubic(x: f64) -> f64 {
    const A: f64 = -0.5;
    let x = x.abs();
    if x < 1.0 {
        ((A + 2.0) * x - (A + 3.0)) * x * x + 1.0
    } else if x < 2.0 {
        (((x - 5.0) * x + 8.0) * x - 4.0) * A
    } else {
        0.0
    }
}

/// Per output pixel: first input index, tap count, fixed-point weights (`ksize` apart).
struct Coeffs {
    ksize: usize,
    bounds: Vec<(usize, usize)>,
    k: Vec<i32>,
}

fn precompute(in_size: usize, out_size: usize) -> Coeffs {
    let scale = in_size as f64 / out_size as f64;
    let filterscale = scale.max(1.0);
    let support = 2.0 * filterscale;
    let ksize = support.ceil() as usize * 2 + 1;
    let mut bounds = Vec::with_capacity(out_size);
    let mut k = vec![0i32; out_size * ksize];
    let mut w = vec![0f64; ksize];
    for xx in 0..out_size {
        let center = (xx as f64 + 0.5) * scale;
        let ss = 1.0 / filterscale;
        // C's (int) cast truncates toward zero.
        let xmin = ((center - support + 0.5) as i64).max(0) as usize;
        let xmax = ((center + support + 0.5) as i64).min(in_size as i64) as usize;
        let n = xmax.saturating_sub(xmin).min(ksize);
        let mut ww = 0.0;
        for (x, wx) in w.iter_mut().enumerate().take(n) {
            *wx = bicubic((x as f64 + xmin as f64 - center + 0.5) * ss);
            ww += *wx;
        }
        for x in 0..n {
            let v = if ww == 0.0 { w[x] } else { w[x] / ww };
            let f = v * f64::from(1u32 << PRECISION_BITS);
            k[xx * ksize + x] = if v < 0.0 {
                (-0.5 + f) as i32
            } else {
                (0.5 + f) as i32
            };
        }
        bounds.push((xmin, n));
    }
    Coeffs { ksize, bounds, k }
}

fn clip8(v: i64) -> u8 {
    (v >> PRECISION_BITS).clamp(0, 255) as u8
}

/// One horizontal pass: rows `rows` of `src` (`w0` pixels wide) to `c.bounds.len()` wide.
fn pass_horizontal(src: &[u8], w0: usize, rows: std::ops::Range<usize>, c: &Coeffs) -> Vec<u8> {
    let w1 = c.bounds.len();
    let mut out = vec![0u8; rows.len() * w1 * 3];
    for (yy, y) in rows.enumerate() {
        let line = &src[y * w0 * 3..(y + 1) * w0 * 3];
        for xx in 0..w1 {
            let (xmin, n) = c.bounds[xx];
            let k = &c.k[xx * c.ksize..xx * c.ksize + n];
            for ch in 0..3 {
                let mut ss: i64 = 1 << (PRECISION_BITS - 1);
                for (x, &kx) in k.iter().enumerate() {
                    ss += i64::from(line[(x + xmin) * 3 + ch]) * i64::from(kx);
                }
                out[(yy * w1 + xx) * 3 + ch] = clip8(ss);
            }
        }
    }
    out
}

/// One vertical pass: `src` is `w` wide and holds source rows from `row0` on; the
/// output has `c.bounds.len()` rows.
fn pass_vertical(src: &[u8], w: usize, row0: usize, c: &Coeffs) -> Vec<u8> {
    let h1 = c.bounds.len();
    let mut out = vec![0u8; h1 * w * 3];
    for yy in 0..h1 {
        let (ymin, n) = c.bounds[yy];
        let k = &c.k[yy * c.ksize..yy * c.ksize + n];
        for xx in 0..w {
            for ch in 0..3 {
                let mut ss: i64 = 1 << (PRECISION_BITS - 1);
                for (y, &ky) in k.iter().enumerate() {
                    ss += i64::from(src[((y + ymin - row0) * w + xx) * 3 + ch]) * i64::from(ky);
                }
                out[(yy * w + xx) * 3 + ch] = clip8(ss);
            }
        }
    }
    out
}

/// Whether Pillow runs the vertical pass first: when the height shrinks by more than
/// twice what the width shrinks (Pillow 13's rule; the two orders round differently).
fn vertical_first(w0: usize, h0: usize, w1: usize, h1: usize) -> bool {
    let dh = h0 as i64 - h1 as i64;
    dh > 0 && dh > 2 * (w0 as i64 - w1 as i64)
}

/// Resizes as `PIL.Image.resize(size, Image.BICUBIC)` does: two passes, each rounded to 8
/// bits, in Pillow's order (vertical first when the height shrinks by more than twice
/// what the width does, horizontal first otherwise; a pass whose size does not change
/// is skipped).
pub fn resize_bicubic(img: &RgbImage, width: u32, height: u32) -> RgbImage {
    let (w0, h0) = (img.width() as usize, img.height() as usize);
    let (w1, h1) = (width as usize, height as usize);
    let src = img.as_raw();
    let vert = precompute(h0, h1);
    let out = if vertical_first(w0, h0, w1, h1) {
        let tmp = pass_vertical(src, w0, 0, &vert);
        if w1 == w0 {
            tmp
        } else {
            pass_horizontal(&tmp, w0, 0..h1, &precompute(w0, w1))
        }
    } else {
        // The horizontal pass covers only the rows the vertical pass reads.
        let y_first = vert.bounds.first().map_or(0, |b| b.0);
        let y_last = vert.bounds.last().map_or(h0, |b| b.0 + b.1);
        let (tmp, row0) = if w1 == w0 {
            (src.clone(), 0)
        } else {
            (
                pass_horizontal(src, w0, y_first..y_last, &precompute(w0, w1)),
                y_first,
            )
        };
        if h1 == h0 {
            tmp
        } else {
            pass_vertical(&tmp, w1, row0, &vert)
        }
    };
    // The buffer has exactly width·height·3 bytes by construction.
    RgbImage::from_raw(width, height, out).unwrap_or_else(|| RgbImage::new(width, height))
}

// ---- Chat template ----

/// A Hugging Face chat template, compiled with transformers' Jinja settings
/// (`trim_blocks`, `lstrip_blocks`, `raise_exception`, `tojson` as Python's `json.dumps`).
#[derive(Debug)]
pub struct ChatTemplate {
    env: Environment<'static>,
    /// Special tokens passed to the template (`bos_token`, `eos_token`, …).
    special: Vec<(String, String)>,
}

const NAME: &str = "chat";

fn raise_exception(msg: String) -> std::result::Result<String, minijinja::Error> {
    Err(minijinja::Error::new(
        minijinja::ErrorKind::InvalidOperation,
        msg,
    ))
}

fn json_string(s: &str, out: &mut String) {
    out.push('"');
    for ch in s.chars() {
        match ch {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            '\u{8}' => out.push_str("\\b"),
            '\u{c}' => out.push_str("\\f"),
            c if (c as u32) < 0x20 => {
                use std::fmt::Write as _;
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

fn write_json(
    v: &Value,
    indent: Option<usize>,
    depth: usize,
    out: &mut String,
) -> std::result::Result<(), minijinja::Error> {
    use minijinja::value::ValueKind;
    let newline = |out: &mut String, d: usize| {
        if let Some(n) = indent {
            out.push('\n');
            out.push_str(&" ".repeat(n * d));
        }
    };
    let (item_sep, key_sep) = if indent.is_some() {
        (",", ": ")
    } else {
        (", ", ": ")
    };
    match v.kind() {
        ValueKind::Undefined | ValueKind::None => out.push_str("null"),
        ValueKind::Bool => out.push_str(if v.is_true() { "true" } else { "false" }),
        ValueKind::Number => {
            let s = v.to_string();
            out.push_str(&s);
        }
        ValueKind::String => json_string(v.as_str().unwrap_or_default(), out),
        ValueKind::Seq | ValueKind::Iterable => {
            let items: Vec<Value> = v.try_iter()?.collect();
            out.push('[');
            for (i, item) in items.iter().enumerate() {
                if i > 0 {
                    out.push_str(item_sep);
                }
                newline(out, depth + 1);
                write_json(item, indent, depth + 1, out)?;
            }
            if !items.is_empty() {
                newline(out, depth);
            }
            out.push(']');
        }
        ValueKind::Map => {
            let keys: Vec<Value> = v.try_iter()?.collect();
            out.push('{');
            for (i, k) in keys.iter().enumerate() {
                if i > 0 {
                    out.push_str(item_sep);
                }
                newline(out, depth + 1);
                json_string(&k.to_string(), out);
                out.push_str(key_sep);
                write_json(&v.get_item(k)?, indent, depth + 1, out)?;
            }
            if !keys.is_empty() {
                newline(out, depth);
            }
            out.push('}');
        }
        _ => json_string(&v.to_string(), out),
    }
    Ok(())
}

#[allow(clippy::needless_pass_by_value)] // minijinja filters take Kwargs by value
fn tojson(
    v: &Value,
    kwargs: minijinja::value::Kwargs,
) -> std::result::Result<Value, minijinja::Error> {
    let indent: Option<usize> = kwargs.get("indent")?;
    let _: Option<bool> = kwargs.get("ensure_ascii")?;
    let _: Option<bool> = kwargs.get("sort_keys")?;
    kwargs.assert_all_used()?;
    let mut out = String::new();
    write_json(v, indent, 0, &mut out)?;
    Ok(Value::from_safe_string(out))
}

/// Most instructions one rendering of a chat template may run (minijinja's fuel).
pub const TEMPLATE_FUEL: u64 = 2_000_000;

impl ChatTemplate {
    /// Compiles a template source.
    pub fn new(source: impl Into<String>) -> Result<Self> {
        let mut env = Environment::new();
        let syntax = minijinja::syntax::SyntaxConfig::builder()
            .trim_blocks(true)
            .lstrip_blocks(true)
            .build()
            .map_err(|e| Error::Template(e.to_string()))?;
        env.set_syntax(syntax);
        // A checkpoint's template is untrusted code run on every request: two nested
        // `range(100000)` loops were 10^10 steps. Qwen3-VL's own renders a 13-image
        // EgoActing prompt in a few thousand.
        env.set_fuel(Some(TEMPLATE_FUEL));
        env.set_unknown_method_callback(minijinja_contrib::pycompat::unknown_method_callback);
        env.add_function("raise_exception", raise_exception);
        env.add_filter("tojson", tojson);
        env.add_template_owned(NAME, source.into())
            .map_err(|e| Error::Template(e.to_string()))?;
        Ok(Self {
            env,
            special: Vec::new(),
        })
    }

    /// Finds the template in a checkpoint folder: `chat_template.jinja`, then
    /// `chat_template.json`, then `tokenizer_config.json`'s `chat_template` (a string, or
    /// the list form, taking the entry named `default`).
    pub fn from_dir(dir: &Path) -> Result<Self> {
        let jinja = dir.join("chat_template.jinja");
        if jinja.is_file() {
            let s = std::fs::read_to_string(&jinja).map_err(|e| Error::io(&jinja, e))?;
            return Self::new(s);
        }
        for (file, what) in [
            ("chat_template.json", "chat template"),
            ("tokenizer_config.json", "tokenizer config"),
        ] {
            let path = dir.join(file);
            if !path.is_file() {
                continue;
            }
            let v: serde_json::Value = read_json(&path, what)?;
            match v.get("chat_template") {
                Some(serde_json::Value::String(s)) => return Self::new(s.clone()),
                Some(serde_json::Value::Array(list)) => {
                    let found = list
                        .iter()
                        .find(|e| e.get("name").and_then(|n| n.as_str()) == Some("default"));
                    if let Some(s) = found
                        .and_then(|e| e.get("template"))
                        .and_then(|t| t.as_str())
                    {
                        return Self::new(s.to_string());
                    }
                }
                _ => {}
            }
        }
        Err(Error::Missing {
            what: "chat template (chat_template.jinja, chat_template.json or tokenizer_config.json)",
            path: dir.to_path_buf(),
        })
    }

    /// Sets a special token the template may reference (`bos_token`, `eos_token`, ...).
    pub fn set_special(&mut self, name: &str, value: &str) {
        self.special.push((name.to_string(), value.to_string()));
    }

    /// Renders `messages` (a JSON array in the chat format).
    pub fn render(
        &self,
        messages: &serde_json::Value,
        add_generation_prompt: bool,
    ) -> Result<String> {
        let tmpl = self
            .env
            .get_template(NAME)
            .map_err(|e| Error::Template(e.to_string()))?;
        let mut ctx: std::collections::BTreeMap<String, Value> = self
            .special
            .iter()
            .map(|(k, v)| (k.clone(), Value::from(v.as_str())))
            .collect();
        ctx.insert(
            "messages".into(),
            Value::from(minijinja::value::Serde(messages)),
        );
        ctx.insert(
            "add_generation_prompt".into(),
            Value::from(add_generation_prompt),
        );
        tmpl.render(minijinja::value::Serde(&ctx))
            .map_err(|e| Error::Template(format!("{e:#}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn processor(min: u64, max: u64) -> ImageProcessor {
        let cfg = Config::from_json(include_str!("../tests/data/tiny/config.json")).unwrap();
        let pp: PreprocessorConfig = serde_json::from_value(serde_json::json!({
            "size": {"shortest_edge": min, "longest_edge": max}
        }))
        .unwrap();
        ImageProcessor::new(&pp, &cfg.vision_config).unwrap()
    }

    #[test]
    fn smart_resize_rounds_half_to_even_and_counts_tokens() {
        let p = processor(65536, 16_777_216);
        // 240 / 32 = 7.5 rounds to 8 (even): 320x240 becomes 320x256, 80 tokens.
        assert_eq!(p.smart_resize(240, 320).unwrap(), (256, 320));
        assert_eq!(p.tokens_for_grid([1, 16, 20]), 80);
        assert_eq!(p.smart_resize(480, 640).unwrap(), (480, 640));
        assert_eq!(p.tokens_for_grid([1, 30, 40]), 300);
        // 208 / 32 = 6.5 rounds to 6.
        assert_eq!(p.smart_resize(208, 640).unwrap().0, 192);
    }

    #[test]
    fn regression_without_do_resize_the_processed_size_is_the_images_own() {
        // The pixel limit was checked on smart_resize's size, then the image was patchified
        // as it was: a 6304x6304 image went through the tower as 155k patches.
        let cfg = Config::from_json(include_str!("../tests/data/tiny/config.json")).unwrap();
        let pp: PreprocessorConfig = serde_json::from_value(serde_json::json!({
            "size": {"shortest_edge": 65536, "longest_edge": 1_048_576},
            "do_resize": false
        }))
        .unwrap();
        let p = ImageProcessor::new(&pp, &cfg.vision_config).unwrap();
        assert_eq!(p.processed_size(6304, 6304).unwrap(), (6304, 6304));
        assert!(p.smart_resize(6304, 6304).unwrap().0 < 6304);
        let e = p.processed_size(480, 641).unwrap_err();
        assert!(e.contains("641x480 is not a multiple of 32"), "{e}");
        assert_eq!(
            processor(65536, 1_048_576)
                .processed_size(480, 641)
                .unwrap(),
            (480, 640)
        );
    }

    #[test]
    fn top_level_pixel_limits_win_over_size_as_in_transformers() {
        let cfg = Config::from_json(include_str!("../tests/data/tiny/config.json")).unwrap();
        let with = |extra: serde_json::Value| {
            let mut v =
                serde_json::json!({"size": {"shortest_edge": 65536, "longest_edge": 16_777_216}});
            v.as_object_mut()
                .unwrap()
                .extend(extra.as_object().unwrap().clone());
            let pp: PreprocessorConfig = serde_json::from_value(v).unwrap();
            ImageProcessor::new(&pp, &cfg.vision_config).unwrap()
        };
        // `size` alone: 640x480 stays, grid [1, 30, 40].
        assert_eq!(
            with(serde_json::json!({})).smart_resize(480, 640).unwrap(),
            (480, 640)
        );
        // `max_pixels` beside it wins: 384x512, grid [1, 24, 32].
        let p = with(serde_json::json!({"max_pixels": 196_608}));
        assert_eq!(p.smart_resize(480, 640).unwrap(), (384, 512));
        // And `min_pixels` likewise: 320x240 grows past 300,000 pixels.
        let p = with(serde_json::json!({"min_pixels": 300_000}));
        let (h, w) = p.smart_resize(240, 320).unwrap();
        assert!(h * w >= 300_000, "{h}x{w}");
    }

    #[test]
    fn smart_resize_honours_pixel_limits() {
        let p = processor(100_000, 200_000);
        let (h, w) = p.smart_resize(480, 640).unwrap();
        assert!(h * w <= 200_000 && h % 32 == 0 && w % 32 == 0);
        let (h, w) = p.smart_resize(100, 100).unwrap();
        assert!(h * w >= 100_000);
        assert!(p.smart_resize(1, 300).is_err());
    }

    #[test]
    fn tojson_matches_python_json_dumps() {
        let t = ChatTemplate::new("{{ x | tojson }}").unwrap();
        let out = t.render(&serde_json::json!([]), false);
        assert!(out.is_ok());
        let t = ChatTemplate::new("{{ messages[0] | tojson }}").unwrap();
        let out = t
            .render(&serde_json::json!([{"a": [1, "é\n<"], "b": null}]), false)
            .unwrap();
        assert_eq!(out, r#"{"a": [1, "é\n<"], "b": null}"#);
    }

    #[test]
    fn regression_a_template_runs_on_bounded_fuel() {
        // Two nested range(100000) loops ran 10^10 steps on every request.
        let t = ChatTemplate::new(
            "{% for i in range(100000) %}{% for j in range(100000) %}{% endfor %}{% endfor %}",
        )
        .unwrap();
        let start = std::time::Instant::now();
        let e = t
            .render(&serde_json::json!([]), false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("fuel"), "{e}");
        assert!(start.elapsed().as_secs() < 30, "{:?}", start.elapsed());
        // Qwen3-VL's own template has room to spare: 50 turns of 13 images each.
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny");
        let real = ChatTemplate::from_dir(std::path::Path::new(dir)).unwrap();
        let mut content: Vec<serde_json::Value> = (0..13)
            .map(|_| serde_json::json!({"type": "image"}))
            .collect();
        content.push(serde_json::json!({"type": "text", "text": "Walk to the door"}));
        let turns: Vec<serde_json::Value> = (0..50)
            .flat_map(|_| {
                [
                    serde_json::json!({"role": "user", "content": content.clone()}),
                    serde_json::json!({"role": "assistant", "content": "Turn left 30.0 degrees"}),
                ]
            })
            .collect();
        let out = real.render(&serde_json::Value::Array(turns), true).unwrap();
        assert_eq!(out.matches("<|image_pad|>").count(), 650);
    }

    #[test]
    fn trim_and_lstrip_blocks_are_on() {
        let t = ChatTemplate::new("a\n  {% if true %}\nb\n  {% endif %}\nc").unwrap();
        assert_eq!(t.render(&serde_json::json!([]), false).unwrap(), "a\nb\nc");
    }
}
