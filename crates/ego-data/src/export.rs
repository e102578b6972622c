//! Exporters for the trainers people use, and the paper's balancing.
//!
//! Every record has one user turn, the EgoActing prompt rendered by
//! `ego-context` ([`Prompt::render_text`], `<image>` where each image goes,
//! history then recent), and one assistant turn, the target action text. The
//! number of `<image>` marks is checked against the sample's images.
//!
//! - [`ExportFormat::LlamaFactory`]: a JSON array of `ShareGPT` records
//!   `{"messages": [{"role": "user", "content"}, {"role": "assistant", "content"}],
//!   "images": [...]}` and an entry named after the output file in
//!   `dataset_info.json` beside it (created or updated).
//! - [`ExportFormat::MsSwift`]: JSONL with the same keys, absolute image paths.
//! - [`ExportFormat::QwenVl`]: the Qwen-VL finetune JSON array
//!   `{"image": [...], "conversations": [{"from": "human", "value"}, {"from": "gpt", "value"}]}`.
//!
//! LLaMA-Factory and Qwen-VL image paths are relative to the output file's
//! folder when the dataset lies below it (their loaders resolve against the
//! dataset folder / `data_path`), else absolute.
//!
//! Image paths in samples must lie inside the dataset folder: relative,
//! without `..`, and not a link out of it (`../../etc/passwd`, `/etc/hostname`
//! and `images/x.jpg -> /etc/passwd` are refused, naming shard, line and path).
//!
//! Records are written as they are made, through a temp file renamed over
//! the output at the end: memory holds one shard and one record whatever the
//! balancing, and a failed export leaves the output as it was. Each shard is
//! checked against the size and SHA-256 the manifest lists before it is read.
//!
//! Balancing: a sample whose target has a turn is written `turn_factor`
//! times, one with an NLA (stop included) `nla_factor` times, the larger when
//! both. Fractional factors are spread evenly and deterministically: the
//! k-th oversampled sample gets `⌊S_k⌋ − ⌊S_{k−1}⌋` copies, `S_k` the running
//! sum of factors.

use std::path::{Component, Path, PathBuf};

use ego_context::{IMAGE_PLACEHOLDER, ImageRef, Prompt, Sample};
use serde_json::{Value, json};

use crate::dataset::{complete_manifest, for_each_sample};
use crate::error::{Error, Result};
use crate::files::{AtomicFile, write_atomic};
use crate::manifest::target_flags;

/// The trainer format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportFormat {
    /// LLaMA-Factory `ShareGPT` JSON + `dataset_info.json` entry.
    LlamaFactory,
    /// ms-swift JSONL.
    MsSwift,
    /// Qwen-VL (Qwen2.5-VL `qwen-vl-finetune`) JSON.
    QwenVl,
}

impl std::str::FromStr for ExportFormat {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "llamafactory" | "llama-factory" => Ok(Self::LlamaFactory),
            "ms-swift" | "swift" => Ok(Self::MsSwift),
            "qwen-vl" | "qwenvl" => Ok(Self::QwenVl),
            other => Err(Error::Option(format!(
                "unknown export format `{other}` (expected llamafactory, ms-swift or qwen-vl)"
            ))),
        }
    }
}

/// Oversampling factors (1 keeps every sample once).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Balance {
    /// Copies of a sample whose target has a turn.
    pub turn_factor: f64,
    /// Copies of a sample whose target has an NLA.
    pub nla_factor: f64,
}

impl Default for Balance {
    fn default() -> Balance {
        Balance {
            turn_factor: 1.0,
            nla_factor: 1.0,
        }
    }
}

impl Balance {
    fn check(&self) -> Result<()> {
        for (name, f) in [("turn", self.turn_factor), ("nla", self.nla_factor)] {
            if !(f.is_finite() && (1.0..=1000.0).contains(&f)) {
                return Err(Error::Option(format!(
                    "the {name} factor must be between 1 and 1000, got {f}"
                )));
            }
        }
        Ok(())
    }
}

/// Copies of each sample, in order, under the balancing rule.
pub fn balance_copies(targets: &[Option<String>], balance: &Balance) -> Vec<usize> {
    let mut b = Balancer::new(*balance);
    targets.iter().map(|t| b.copies(t.as_deref())).collect()
}

/// The balancing rule one sample at a time (the running sum of factors).
struct Balancer {
    balance: Balance,
    sum: f64,
}

impl Balancer {
    fn new(balance: Balance) -> Balancer {
        Balancer { balance, sum: 0.0 }
    }

    /// Copies of the next sample, whose target is `target`.
    fn copies(&mut self, target: Option<&str>) -> usize {
        let actions = target
            .and_then(|t| ego_action::parse(t).ok())
            .unwrap_or_default();
        let (turn, nla) = target_flags(&actions);
        let f = match (turn, nla) {
            (true, true) => self.balance.turn_factor.max(self.balance.nla_factor),
            (true, false) => self.balance.turn_factor,
            (false, true) => self.balance.nla_factor,
            (false, false) => return 1,
        };
        let before = (self.sum + 1e-9).floor();
        self.sum += f;
        ((self.sum + 1e-9).floor() - before) as usize
    }
}

/// What an export wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExportSummary {
    /// Samples read.
    pub samples: usize,
    /// Records written (after balancing).
    pub records: usize,
    /// Shards read without a size and SHA-256 to check them against (a
    /// [`DATASET_FORMAT_V1`](crate::DATASET_FORMAT_V1) manifest; rerunning the builder adds them).
    pub unverified_shards: usize,
}

fn canonical(p: &Path) -> Result<PathBuf> {
    std::fs::canonicalize(p).map_err(|e| Error::io("resolve", p, e))
}

/// `path` relative to `base` when it lies below it.
fn relative_below(path: &Path, base: &Path) -> Option<PathBuf> {
    let rel = path.strip_prefix(base).ok()?;
    rel.components()
        .all(|c| matches!(c, Component::Normal(_)))
        .then(|| rel.to_path_buf())
}

fn path_string(p: &Path) -> Result<String> {
    p.to_str()
        .map(str::to_string)
        .ok_or_else(|| Error::input(p, "image path is not UTF-8"))
}

/// Exports the dataset folder `input` to `out` in `format`.
pub fn export(
    input: &Path,
    out: &Path,
    format: ExportFormat,
    balance: &Balance,
) -> Result<ExportSummary> {
    balance.check()?;
    let dir = canonical(input)?;
    complete_manifest(&dir)?;
    let out_dir = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    // Refuse before creating anything: an export inside the dataset could
    // overwrite its manifest or shards (`--out DS/manifest.json`).
    let mut existing = out_dir.as_path();
    while !existing.exists() {
        existing = existing.parent().unwrap_or(Path::new("."));
        if existing.as_os_str().is_empty() {
            existing = Path::new(".");
        }
    }
    if canonical(existing)?.starts_with(&dir) {
        return Err(Error::input(
            out,
            format!(
                "is inside the dataset folder {}: write the export elsewhere",
                dir.display()
            ),
        ));
    }
    std::fs::create_dir_all(&out_dir).map_err(|e| Error::io("create folder", &out_dir, e))?;
    let out_dir = canonical(&out_dir)?;
    let prompt = Prompt::default();
    let mut balancer = Balancer::new(*balance);
    let mut file = AtomicFile::create(out)?;
    let mut records = 0;
    let mut samples = 0;
    // The JSON array is written as `serde_json::to_string_pretty` writes a
    // `Vec` of the records (the bytes of the in-memory exporter this replaced):
    // `[`, each record pretty-printed one level in, `,` between, `\n]`.
    let array = format != ExportFormat::MsSwift;
    if array {
        file.write(b"[")?;
    }
    let unverified_shards = for_each_sample(&dir, |shard, line, sample| {
        samples += 1;
        let n = balancer.copies(sample.target.as_deref());
        let rec =
            record(&prompt, &sample, &dir, &out_dir, format).map_err(|message| Error::Export {
                message,
                path: shard.to_path_buf(),
                line,
            })?;
        let text = if array {
            // JSON strings escape their newlines: each one here is layout.
            serde_json::to_string_pretty(&rec)
                .unwrap_or_default()
                .replace('\n', "\n  ")
        } else {
            rec.to_string()
        };
        for _ in 0..n {
            if array {
                file.write(if records == 0 { b"\n  " } else { b",\n  " })?;
                file.write(text.as_bytes())?;
            } else {
                file.write(text.as_bytes())?;
                file.write(b"\n")?;
            }
            records += 1;
        }
        Ok(())
    })?;
    if array {
        file.write(if records == 0 { b"]\n" } else { b"\n]\n" })?;
    }
    // Read before the export lands: a `dataset_info.json` that does not parse must not
    // leave an export behind that LLaMA-Factory cannot find.
    let info = if format == ExportFormat::LlamaFactory {
        Some(dataset_info_with(out, &out_dir)?)
    } else {
        None
    };
    file.commit()?;
    if let Some((info_path, text)) = info {
        write_atomic(&info_path, text.as_bytes())?;
    }
    Ok(ExportSummary {
        samples,
        records,
        unverified_shards,
    })
}

fn record(
    prompt: &Prompt,
    sample: &Sample,
    dir: &Path,
    out_dir: &Path,
    format: ExportFormat,
) -> std::result::Result<Value, String> {
    let target = (sample.target.as_deref())
        .filter(|t| !t.trim().is_empty())
        .ok_or("the sample has no target")?;
    let user = prompt.render_text(sample).map_err(|e| e.to_string())?;
    let refs = (sample.history.iter().enumerate())
        .map(|(i, h)| (format!("history[{i}]"), &h.image))
        .chain((sample.recent.iter().enumerate()).map(|(i, r)| (format!("recent[{i}]"), &r.image)));
    let mut images = Vec::new();
    for (slot, r) in refs {
        let ImageRef::Path(p) = r else {
            return Err(format!(
                "{slot}: the image is not a file path (datasets hold files, not data: URLs)"
            ));
        };
        let abs = inside_dataset(p, dir).map_err(|why| format!("{slot}: {why}"))?;
        let shown = match format {
            ExportFormat::MsSwift => abs,
            _ => relative_below(&abs, out_dir).unwrap_or(abs),
        };
        images.push(path_string(&shown).map_err(|e| e.to_string())?);
    }
    let marks = user.matches(IMAGE_PLACEHOLDER).count();
    if marks != images.len() {
        return Err(format!(
            "the prompt has {marks} {IMAGE_PLACEHOLDER} marks for {} images",
            images.len()
        ));
    }
    Ok(match format {
        ExportFormat::LlamaFactory | ExportFormat::MsSwift => json!({
            "messages": [
                {"role": "user", "content": user},
                {"role": "assistant", "content": target},
            ],
            "images": images,
        }),
        ExportFormat::QwenVl => json!({
            "image": images,
            "conversations": [
                {"from": "human", "value": user},
                {"from": "gpt", "value": target},
            ],
        }),
    })
}

/// `dir/p` when the image path `p` names a file inside the dataset folder
/// `dir` (canonical): relative, no `..`, and not a link out of it.
fn inside_dataset(p: &Path, dir: &Path) -> std::result::Result<PathBuf, String> {
    let lexical = !p.as_os_str().is_empty()
        && p.components()
            .all(|c| matches!(c, Component::Normal(_) | Component::CurDir));
    if !lexical {
        return Err(format!(
            "image path `{}` leaves the dataset folder (image paths are relative to it, without `..`)",
            p.display()
        ));
    }
    let abs = dir.join(p);
    match std::fs::canonicalize(&abs) {
        Ok(real) if real.starts_with(dir) => Ok(abs),
        Ok(real) => Err(format!(
            "image path `{}` is a link out of the dataset folder (to {})",
            p.display(),
            real.display()
        )),
        Err(e) => Err(format!("image `{}` cannot be read ({e})", p.display())),
    }
}

/// Adds (or replaces) the entry for `out` in `dataset_info.json` beside it.
/// `dataset_info.json` beside the export, with the export's entry added: its path and
/// new text.
fn dataset_info_with(out: &Path, out_dir: &Path) -> Result<(std::path::PathBuf, String)> {
    let info_path = out_dir.join("dataset_info.json");
    let mut info: serde_json::Map<String, Value> = if info_path.exists() {
        crate::files::read_json(&info_path)?
    } else {
        serde_json::Map::new()
    };
    let file_name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = out
        .file_stem()
        .map_or_else(|| "egoacting".into(), |n| n.to_string_lossy().into_owned());
    info.insert(
        name,
        json!({
            "file_name": file_name,
            "formatting": "sharegpt",
            "columns": {"messages": "messages", "images": "images"},
            "tags": {
                "role_tag": "role",
                "content_tag": "content",
                "user_tag": "user",
                "assistant_tag": "assistant",
            },
        }),
    );
    let mut text = serde_json::to_string_pretty(&info).unwrap_or_default();
    text.push('\n');
    Ok((info_path, text))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn balancing_spreads_fractional_factors() {
        let t = |s: &str| Some(s.to_string());
        let targets = [
            t("Move forward 0.50 meters"),
            t("Turn left 20.0 degrees"),
            t("Turn right 20.0 degrees; Move forward 0.30 meters"),
            t("Pick up the cup"),
            t("Stop and no action"),
        ];
        let b = Balance {
            turn_factor: 1.5,
            nla_factor: 3.0,
        };
        // running sums 1.5, 3.0 (turns), 6.0, 9.0 (NLAs): 1, 2, 3, 3 copies
        assert_eq!(balance_copies(&targets, &b), [1, 1, 2, 3, 3]);
        assert_eq!(balance_copies(&targets, &Balance::default()), [1; 5]);
        assert!(
            Balance {
                turn_factor: 0.5,
                nla_factor: 1.0
            }
            .check()
            .is_err()
        );
    }

    #[test]
    fn relative_paths_only_below_the_base() {
        assert_eq!(
            relative_below(Path::new("/a/b/c.jpg"), Path::new("/a")),
            Some(PathBuf::from("b/c.jpg"))
        );
        assert_eq!(relative_below(Path::new("/x/c.jpg"), Path::new("/a")), None);
    }
}
