//! `MindCube` spatial reasoning (Yin et al. 2025, "Spatial Mental Modeling from
//! Limited Views"; 44,160 samples in the paper's training mix) as EgoActing
//! samples.
//!
//! # Input layout
//!
//! The released `data.zip` (Hugging Face `MLL-Lab/MindCube`) unpacks to
//! `data/raw/MindCube.jsonl`, `MindCube_train.jsonl` and
//! `MindCube_tinybench.jsonl` and the images under `data/other_all_image/`.
//! Each JSONL line is one question: `id` (string; the setting, `among`,
//! `around`, `rotation` or `translation`, is part of it), `category` (list of
//! strings), `type`, `meta_info`, `question` (the options inline: `... A.
//! Left B. Right C. Behind`), `images` (2 to 4 paths relative to `data/`,
//! in "image 1..N" order) and `gt_answer` (a capital letter). Fields the
//! `MindCube` pipeline adds later (`grounded_cogmap`, `input_prompt`, ...) are
//! ignored. Source of the layout: `github.com/mll-lab-nu/MindCube` at
//! 6d8fd9a — `src/scaffold_curation/processors.py` (`validate_item`: `id`,
//! `question`, `images`), `src/inference/base.py` (images joined to the
//! image root, `./data/`), `src/prompt_generation/templates.py` (options
//! recovered by `([A-Z]\.\s+.*?)(?=[A-Z]\.|$)`), `src/evaluation/core/extractors.py`
//! (`gt_answer` compared as a letter).
//!
//! # Sample form
//!
//! The instruction is the question as written. The views become the recent
//! entries at 480p, in order, with `"actions": null` (EgoActing allows three:
//! with four views the first goes to the history at 240p). The target is the
//! answer as `MindCube`'s fine-tuning writes it without its tags: the letter
//! and the option's text (`B. Door`), or the letter alone when the question
//! does not list that option. `meta` keeps `id`, `setting`, `category` and
//! `type`.
//!
//! `--fraction F` keeps each question with probability F, drawn from the
//! seed and the question's id alone (the same questions whichever file
//! order or shard); the paper keeps half of the training set (0.5, 44,160
//! samples). Every record is checked, kept or not.
//!
//! Paths must stay inside the images folder (absolute paths and `..` are
//! refused, naming the line); the file is read up to [`MAX_MINDCUBE_BYTES`].

use std::path::{Path, PathBuf};

use ego_context::{HistoryEntry, ImageOptions, RecentEntry, Sample};
use serde::Deserialize;

use crate::dataset::{BuildSpec, Progress, UnitContext, build};
use crate::error::{Error, Result};
use crate::manifest::Manifest;

/// Largest JSONL file read, bytes.
pub const MAX_MINDCUBE_BYTES: u64 = 1 << 30;
/// Most views a question may show.
const MAX_VIEWS: usize = 4;

/// The `mindcube` source's inputs.
#[derive(Debug, Clone)]
pub struct MindCubeConfig {
    /// The JSONL file.
    pub input: PathBuf,
    /// The folder the image paths are relative to (`MindCube`'s `data/`).
    pub images: PathBuf,
    /// The fraction of questions kept, each drawn on its own from `seed` and
    /// its id (the paper keeps 50 % of the training set: 0.5). 1 keeps all.
    pub fraction: f64,
    /// Seed of that draw.
    pub seed: u64,
}

/// Whether question `id` is kept: its own seeded draw below `fraction`.
fn kept(id: &str, fraction: f64, seed: u64) -> bool {
    fraction >= 1.0 || ego_rng::Rng::derive(seed, &format!("mindcube/{id}"), 0).unit() < fraction
}

/// One question as the file has it.
#[derive(Debug, Clone, Deserialize)]
struct Record {
    id: String,
    question: String,
    images: Vec<String>,
    gt_answer: String,
    #[serde(default)]
    category: serde_json::Value,
    #[serde(default, rename = "type")]
    kind: serde_json::Value,
}

/// The option text of `letter` in a question (`... A. Left B. Right`).
fn option_text(question: &str, letter: char) -> Option<String> {
    let b = question.as_bytes();
    let is_option = |i: usize| {
        b[i].is_ascii_uppercase()
            && b.get(i + 1) == Some(&b'.')
            && b.get(i + 2).is_some_and(u8::is_ascii_whitespace)
            && (i == 0 || b[i - 1].is_ascii_whitespace())
    };
    let start = (0..b.len()).find(|&i| b[i] == letter as u8 && is_option(i))?;
    let from = start + 3;
    let end = (from..b.len()).find(|&i| is_option(i)).unwrap_or(b.len());
    let text = question.get(from..end)?.trim();
    (!text.is_empty()).then(|| text.to_string())
}

/// The answer as a target: `B. Door`, or `B`.
fn target(r: &Record) -> std::result::Result<String, String> {
    let a = r.gt_answer.trim();
    let mut chars = a.chars();
    let letter = match (chars.next(), chars.next()) {
        (Some(c), None | Some('.')) if c.is_ascii_uppercase() && chars.next().is_none() => c,
        _ => return Err(format!("gt_answer `{a}` is not an option letter")),
    };
    Ok(match option_text(&r.question, letter) {
        Some(t) => format!("{letter}. {t}"),
        None => letter.to_string(),
    })
}

fn setting(id: &str) -> &'static str {
    ["among", "around", "rotation", "translation", "linear"]
        .into_iter()
        .find(|s| id.contains(s))
        .unwrap_or("unknown")
}

fn read_records(path: &Path, fraction: f64, seed: u64) -> Result<Vec<(String, (usize, Record))>> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io("read", path, e))?;
    if meta.len() > MAX_MINDCUBE_BYTES {
        return Err(Error::input(
            path,
            format!("more than {MAX_MINDCUBE_BYTES} bytes"),
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io("read", path, e))?;
    let text = String::from_utf8(bytes).map_err(|_| Error::input(path, "not UTF-8 text"))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let at = |m: String| Error::input(path, format!("line {}: {m}", i + 1));
        let r: Record =
            serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(line))
                .map_err(|e| at(e.to_string()))?;
        if r.images.is_empty() || r.images.len() > MAX_VIEWS {
            return Err(at(format!(
                "{} images; MindCube questions show 1 to {MAX_VIEWS}",
                r.images.len()
            )));
        }
        if let Some(p) = r
            .images
            .iter()
            .find(|p| crate::files::relative_inside(p).is_err())
        {
            return Err(at(format!(
                "image `{p}` must be a relative path inside the images folder"
            )));
        }
        if r.question.trim().is_empty() {
            return Err(at("empty question".into()));
        }
        target(&r).map_err(at)?;
        if !kept(&r.id, fraction, seed) {
            continue;
        }
        let unit = crate::files::unit_id(&format!("q{:07}-{}", out.len(), r.id));
        out.push((unit, (i + 1, r)));
    }
    Ok(out)
}

fn unit_sample(
    config: &MindCubeConfig,
    line: usize,
    r: &Record,
    cx: &mut UnitContext<'_>,
) -> Result<()> {
    let (hh, rh) = (cx.options().history_height, cx.options().recent_height);
    let mut history = Vec::new();
    let mut recent = Vec::new();
    let split = r.images.len().saturating_sub(3);
    for (k, rel) in r.images.iter().enumerate() {
        let file = config.images.join(rel);
        if !file.is_file() {
            return Err(Error::input(
                &config.input,
                format!("line {line}: image {} not found", file.display()),
            ));
        }
        let key = format!("view{k}");
        if k < split {
            history.push(HistoryEntry {
                image: cx.file_image(&key, &file, hh)?,
                t: k as f64,
            });
        } else {
            recent.push(RecentEntry {
                image: cx.file_image(&key, &file, rh)?,
                t: k as f64,
                actions: None,
            });
        }
    }
    let mut sample = Sample::new(r.question.trim(), history, recent)?;
    sample.target =
        Some(target(r).map_err(|m| Error::input(&config.input, format!("line {line}: {m}")))?);
    let meta = &mut sample.meta;
    meta.insert("source".into(), "mindcube".into());
    meta.insert("id".into(), r.id.clone().into());
    meta.insert("setting".into(), setting(&r.id).into());
    meta.insert("category".into(), r.category.clone());
    meta.insert("type".into(), r.kind.clone());
    cx.push(sample)
}

/// Builds (or resumes) a `MindCube` dataset in `dir`.
pub fn build_mindcube(
    dir: &Path,
    config: &MindCubeConfig,
    shard_size: usize,
    part: ego_shard::Shard,
    progress: &dyn Progress,
) -> Result<Manifest> {
    if !(config.fraction > 0.0 && config.fraction <= 1.0) {
        return Err(Error::Option(format!(
            "--fraction {} must be in (0, 1]",
            config.fraction
        )));
    }
    let units = read_records(&config.input, config.fraction, config.seed)?;
    let spec = BuildSpec {
        source: "mindcube".into(),
        params: serde_json::json!({
            "input": config.input.display().to_string(),
            "images": config.images.display().to_string(),
            "fraction": config.fraction,
        }),
        seed: Some(config.seed),
        shard_size,
        part,
        images: ImageOptions::default(),
        inputs: vec![config.input.clone()],
    };
    build(
        dir,
        &spec,
        &units,
        &|(line, r), cx| unit_sample(config, *line, r, cx),
        progress,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fraction_keeps_about_that_share_and_the_same_ids_every_time() {
        let ids: Vec<String> = (0..4000).map(|i| format!("among_group{i:04}_q0")).collect();
        let kept_ids: Vec<&String> = ids.iter().filter(|id| kept(id, 0.5, 3)).collect();
        let share = kept_ids.len() as f64 / ids.len() as f64;
        assert!((share - 0.5).abs() < 0.03, "kept {share}");
        let again: Vec<&String> = ids.iter().filter(|id| kept(id, 0.5, 3)).collect();
        assert_eq!(kept_ids, again);
        assert!(ids.iter().all(|id| kept(id, 1.0, 3)));
    }

    #[test]
    fn the_answer_letter_takes_its_option_text_from_the_question() {
        let q = "If you stand at image 1, what is to your right? A. Chair and white board B. Door C. Two chairs";
        assert_eq!(option_text(q, 'B').as_deref(), Some("Door"));
        assert_eq!(option_text(q, 'C').as_deref(), Some("Two chairs"));
        assert_eq!(
            option_text(q, 'A').as_deref(),
            Some("Chair and white board")
        );
        assert_eq!(option_text(q, 'D'), None);
        // "image 1. A" style text is not an option.
        assert_eq!(
            option_text("Look at image 1. B. Left", 'B').as_deref(),
            Some("Left")
        );
        let r = |a: &str| Record {
            id: "rotation_group000_q1_1".into(),
            question: q.into(),
            images: vec!["a.png".into()],
            gt_answer: a.into(),
            category: serde_json::Value::Null,
            kind: serde_json::Value::Null,
        };
        assert_eq!(target(&r("B")).unwrap(), "B. Door");
        assert_eq!(target(&r("B.")).unwrap(), "B. Door");
        assert_eq!(target(&r("E")).unwrap(), "E");
        assert!(target(&r("door")).is_err());
        assert!(target(&r("")).is_err());
        assert_eq!(setting("among_group002_q0_1_1"), "among");
    }
}
