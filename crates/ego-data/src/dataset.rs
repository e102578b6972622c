//! The dataset folder: units of work cut into JSONL shards, images beside
//! them, the manifest; atomic, resumable, byte-identical.
//!
//! Layout of `DIR`:
//!
//! ```text
//! DIR/manifest.json
//! DIR/shard-00000.jsonl          one EgoActing sample (with target) per line
//! DIR/images/<unit>/<frame>-480.jpg, <frame>-240.jpg
//! ```
//!
//! Image paths in samples are relative to `DIR`, where the shards are, so
//! each line reads as a sample file of that folder. A unit (a simulated
//! episode, a video, a VLN-CE episode) is built on its own from its inputs;
//! units of a shard run in parallel and are written in unit order. A shard
//! file appears whole (temp file + rename) and is then listed in the
//! manifest with its size and SHA-256; a rerun with the same arguments skips
//! the listed shards whose bytes still match, removes temp files a killed run
//! left, and rebuilds the rest (a shard missing, cut short or changed
//! included, reported through [`Progress::note`]) to the same bytes.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use ego_context::{EncodedImage, ImageOptions, ImageRef, Sample};
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::files::{remove_stale_temps, write_atomic};
use crate::manifest::{
    DATASET_FORMAT, ImagesInfo, Manifest, Part, ShardInfo, action_type, is_plain_name, target_flags,
};

/// What is being built: the manifest's identity of the build.
#[derive(Debug, Clone)]
pub struct BuildSpec {
    /// sim, dagger, poses, egotaskqa, vlnce.
    pub source: String,
    /// The builder's arguments, as recorded in the manifest.
    pub params: serde_json::Value,
    /// The seed, where the source uses one.
    pub seed: Option<u64>,
    /// Units per shard (at least 1).
    pub shard_size: usize,
    /// The part of the build to write, when it is split over machines: the shard files
    /// whose number is `part.index` modulo `part.count` ([`merge_parts`] joins them).
    pub part: ego_shard::Shard,
    /// Image sizes and quality.
    pub images: ImageOptions,
    /// The input files whose contents make the samples (a trajectory, annotations, an
    /// episodes file): their SHA-256 go into the manifest's `input_sha256`, so a rerun
    /// after one of them changed is a different build, not a resume that keeps shards
    /// made from the old contents. Folders of frames are not hashed.
    pub inputs: Vec<std::path::PathBuf>,
}

/// Progress of a build, reported after each unit (the CLI draws a bar).
pub trait Progress: Sync {
    /// The build starts with `units` to do (already written shards excluded).
    fn start(&self, _units: usize) {}
    /// A unit finished with `samples` samples.
    fn unit_done(&self, _samples: usize) {}
    /// Something the user should know that is not an error (a listed shard
    /// that no longer matches its checksum is rebuilt).
    fn note(&self, _message: &str) {}
}

/// A [`Progress`] that reports nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl Progress for NoProgress {}

/// What one unit writes: samples in order, images once each, skip counts.
pub struct UnitContext<'a> {
    dir: &'a Path,
    unit: &'a str,
    options: &'a ImageOptions,
    written: HashMap<(String, u32), PathBuf>,
    /// The source file behind each key given to [`UnitContext::file_image`].
    file_keys: HashMap<String, PathBuf>,
    samples: Vec<Sample>,
    skipped: BTreeMap<String, u64>,
}

impl UnitContext<'_> {
    /// The unit's id.
    pub fn unit(&self) -> &str {
        self.unit
    }

    /// The image options.
    pub fn options(&self) -> &ImageOptions {
        self.options
    }

    /// The dataset path of frame `key` at `height`, written on first use from
    /// `encode` (an encoder of that frame at that height).
    pub fn image(
        &mut self,
        key: &str,
        height: u32,
        encode: impl FnOnce() -> Result<Arc<EncodedImage>>,
    ) -> Result<ImageRef> {
        if let Some(p) = self.written.get(&(key.to_string(), height)) {
            return Ok(ImageRef::Path(p.clone()));
        }
        let rel = PathBuf::from(format!("images/{}/{key}-{height}.jpg", self.unit));
        let enc = encode()?;
        write_atomic(&self.dir.join(&rel), enc.jpeg())?;
        self.written.insert((key.to_string(), height), rel.clone());
        Ok(ImageRef::Path(rel))
    }

    /// The dataset path of an image file brought to `height` (read, resized
    /// and re-encoded once per height).
    ///
    /// A key already given to another file (two frames `0001.jpg` and `0001.png`, or
    /// `left/0001.png` and `right/0001.png`, both keyed by their stem) gets the
    /// first free `key~N`, N from 2: each file keeps its own image.
    pub fn file_image(&mut self, key: &str, file: &Path, height: u32) -> Result<ImageRef> {
        let key = self.key_of_file(key, file);
        let options = self.options.clone();
        self.image(&key, height, || {
            Ok(ImageRef::Path(file.to_path_buf()).prepare(height, None, &options, "frame")?)
        })
    }

    /// `key`, or its first free `key~N` if another file holds it.
    fn key_of_file(&mut self, key: &str, file: &Path) -> String {
        let mut candidate = key.to_string();
        for n in 2_u64.. {
            match self.file_keys.get(&candidate) {
                Some(held) if held == file => return candidate,
                Some(_) => candidate = format!("{key}~{n}"),
                None => break,
            }
        }
        self.file_keys.insert(candidate.clone(), file.to_path_buf());
        candidate
    }

    /// Adds a sample (its target must be set and non-empty).
    pub fn push(&mut self, sample: Sample) -> Result<()> {
        sample.validate()?;
        if sample.target.as_deref().is_none_or(|t| t.trim().is_empty()) {
            return Err(Error::Option(format!(
                "unit {}: a dataset sample needs a target",
                self.unit
            )));
        }
        self.samples.push(sample);
        Ok(())
    }

    /// Counts a candidate sample left out, by reason.
    pub fn skip(&mut self, reason: &str) {
        *self.skipped.entry(reason.to_string()).or_insert(0) += 1;
    }
}

struct UnitOutput {
    lines: String,
    samples: u64,
    counts: BTreeMap<String, u64>,
    samples_with: BTreeMap<String, u64>,
    skipped: BTreeMap<String, u64>,
}

fn finish_unit(cx: UnitContext<'_>) -> Result<UnitOutput> {
    let mut out = UnitOutput {
        lines: String::new(),
        samples: cx.samples.len() as u64,
        counts: BTreeMap::new(),
        samples_with: BTreeMap::new(),
        skipped: cx.skipped,
    };
    for s in &cx.samples {
        out.lines.push_str(&s.to_json()?);
        out.lines.push('\n');
        let target = s.target.as_deref().unwrap_or_default();
        if let Ok(actions) = ego_action::parse(target) {
            for a in &actions {
                *out.counts.entry(action_type(a).to_string()).or_insert(0) += 1;
            }
            let (turn, nla) = target_flags(&actions);
            for (flag, name) in [(turn, "turn"), (nla, "nla")] {
                if flag {
                    *out.samples_with.entry(name.to_string()).or_insert(0) += 1;
                }
            }
        } else {
            *out.counts.entry("unparsed".to_string()).or_insert(0) += 1;
        }
    }
    Ok(out)
}

/// Builds (or resumes) the dataset folder `dir` from `units` (id, input):
/// `work` turns one unit into samples through its [`UnitContext`].
pub fn build<U: Sync>(
    dir: &Path,
    spec: &BuildSpec,
    units: &[(String, U)],
    work: &(dyn Fn(&U, &mut UnitContext<'_>) -> Result<()> + Sync),
    progress: &dyn Progress,
) -> Result<Manifest> {
    if spec.shard_size == 0 {
        return Err(Error::Option("--shard-size must be at least 1".into()));
    }
    if let Some((bad, _)) = units.iter().find(|(id, _)| !is_plain_name(id)) {
        return Err(Error::Option(format!(
            "unit id {bad:?} is not one plain path component (its images would go to images/{bad}/)"
        )));
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io("create folder", dir, e))?;
    remove_stale_temps(dir)?;
    let mut manifest = new_manifest(spec, units.len());
    fingerprint_inputs(&mut manifest, &spec.inputs)?;
    let manifest_path = dir.join("manifest.json");
    if manifest_path.exists() {
        let old = Manifest::read(dir)?;
        if !old.same_build(&manifest) {
            if let Some(input) = changed_input(&old, &manifest) {
                return Err(Error::InputChanged {
                    path: manifest_path,
                    input,
                });
            }
            return Err(Error::Mismatch {
                path: manifest_path,
            });
        }
        manifest.shards = trusted_shards(dir, old, progress);
    }
    let ids = distinct_unit_ids(units);
    let chunks: Vec<&[(String, U)]> = units.chunks(spec.shard_size).collect();
    let id_chunks: Vec<&[String]> = ids.chunks(spec.shard_size).collect();
    let done: std::collections::HashSet<String> =
        manifest.shards.iter().map(|s| s.file.clone()).collect();
    let mine = |i: usize| spec.part.takes(i);
    let todo: usize = (chunks.iter().enumerate())
        .filter(|(i, _)| mine(*i) && !done.contains(&shard_name(*i)))
        .map(|(_, c)| c.len())
        .sum();
    progress.start(todo);
    for (i, chunk) in chunks.iter().enumerate() {
        let file = shard_name(i);
        if !mine(i) || done.contains(&file) {
            continue;
        }
        let outputs: Vec<UnitOutput> = (chunk.par_iter())
            .zip(id_chunks[i].par_iter())
            .map(|((_, input), id)| {
                let mut cx = UnitContext {
                    dir,
                    unit: id,
                    options: &spec.images,
                    written: HashMap::new(),
                    file_keys: HashMap::new(),
                    samples: Vec::new(),
                    skipped: BTreeMap::new(),
                };
                work(input, &mut cx)?;
                let out = finish_unit(cx)?;
                progress.unit_done(out.samples as usize);
                Ok(out)
            })
            .collect::<Result<_>>()?;
        let mut info = ShardInfo {
            file: file.clone(),
            bytes: None,
            sha256: None,
            units: id_chunks[i].to_vec(),
            samples: 0,
            counts: BTreeMap::new(),
            samples_with: BTreeMap::new(),
            skipped: BTreeMap::new(),
        };
        let mut text = String::new();
        for o in outputs {
            text.push_str(&o.lines);
            info.samples += o.samples;
            for (dst, src) in [
                (&mut info.counts, o.counts),
                (&mut info.samples_with, o.samples_with),
                (&mut info.skipped, o.skipped),
            ] {
                for (k, v) in src {
                    *dst.entry(k).or_insert(0) += v;
                }
            }
        }
        info.bytes = Some(text.len() as u64);
        info.sha256 = Some(crate::files::sha256_hex(text.as_bytes()));
        write_atomic(&dir.join(&file), text.as_bytes())?;
        manifest.shards.push(info);
        manifest.shards.sort_by(|a, b| a.file.cmp(&b.file));
        manifest.total();
        write_atomic(&manifest_path, manifest.to_json().as_bytes())?;
    }
    manifest.complete = true;
    manifest.total();
    write_atomic(&manifest_path, manifest.to_json().as_bytes())?;
    Ok(manifest)
}

/// The units' ids, each distinct: a later unit whose id an earlier one holds (two
/// EgoTaskQA videos `1.2` and `1_2` both become `1_2-P1`) gets the first `ID-N`, N
/// from 2, that no unit has. Without it both wrote `images/ID/`, and the samples of
/// one showed the frames of the other.
fn distinct_unit_ids<U>(units: &[(String, U)]) -> Vec<String> {
    let given: std::collections::HashSet<&str> = units.iter().map(|(id, _)| id.as_str()).collect();
    let mut used = std::collections::HashSet::new();
    (units.iter())
        .map(|(id, _)| {
            let mut name = id.clone();
            // each try passes a name some unit holds: it ends within units.len() tries
            let mut n = 2_u64;
            while used.contains(&name) || (name != *id && given.contains(name.as_str())) {
                name = format!("{id}-{n}");
                n += 1;
            }
            if name != *id {
                tracing::warn!("two units are named {id:?}: the later one is {name:?}");
            }
            used.insert(name.clone());
            name
        })
        .collect()
}

/// The shards of an earlier run's manifest that can be kept: those whose file
/// still has the listed size and SHA-256. The rest are left to rebuild, each
/// with a note (a `/1` manifest lists no checksums: all of its are rebuilt).
fn trusted_shards(dir: &Path, old: Manifest, progress: &dyn Progress) -> Vec<ShardInfo> {
    if !old.has_checksums() {
        if !old.shards.is_empty() {
            progress.note(&format!(
                "{}: a {} manifest lists no shard checksums; rebuilding its {} shards to verify them",
                dir.join("manifest.json").display(),
                old.format,
                old.shards.len()
            ));
        }
        return Vec::new();
    }
    (old.shards.into_iter())
        .filter(|s| {
            let path = dir.join(&s.file);
            let why = match std::fs::read(&path) {
                Ok(bytes) => match s.verify(&bytes) {
                    Ok(()) => return true,
                    Err(why) => why,
                },
                Err(e) => format!("cannot read it ({e})"),
            };
            progress.note(&format!("rebuilding {}: {why}", path.display()));
            false
        })
        .collect()
}

/// The manifest of a build not yet started.
/// Adds `input_sha256` (path → SHA-256 of its contents) to the manifest's parameters.
fn fingerprint_inputs(manifest: &mut Manifest, inputs: &[std::path::PathBuf]) -> Result<()> {
    if inputs.is_empty() {
        return Ok(());
    }
    let mut sums = serde_json::Map::new();
    for path in inputs {
        let bytes = std::fs::read(path).map_err(|e| Error::io("read", path, e))?;
        sums.insert(
            path.display().to_string(),
            serde_json::Value::String(crate::files::sha256_hex(&bytes)),
        );
    }
    if let serde_json::Value::Object(params) = &mut manifest.params {
        params.insert("input_sha256".into(), serde_json::Value::Object(sums));
    }
    Ok(())
}

/// The input whose contents differ between two builds that are otherwise the same.
fn changed_input(old: &Manifest, new: &Manifest) -> Option<String> {
    let sums = |m: &Manifest| m.params.get("input_sha256").cloned();
    let without = |m: &Manifest| {
        let mut m = m.clone();
        if let serde_json::Value::Object(p) = &mut m.params {
            p.remove("input_sha256");
        }
        m
    };
    if !without(old).same_build(&without(new)) {
        return None;
    }
    let (old_sums, new_sums) = (sums(old)?, sums(new)?);
    let new_sums = new_sums.as_object()?;
    new_sums
        .iter()
        .find(|(path, sum)| old_sums.get(path.as_str()) != Some(sum))
        .map(|(path, _)| path.clone())
}

fn new_manifest(spec: &BuildSpec, units: usize) -> Manifest {
    Manifest {
        format: DATASET_FORMAT.into(),
        tool: concat!("ego-data ", env!("CARGO_PKG_VERSION")).into(),
        source: spec.source.clone(),
        params: spec.params.clone(),
        seed: spec.seed,
        images: ImagesInfo {
            recent_height: spec.images.recent_height,
            history_height: spec.images.history_height,
            jpeg_quality: spec.images.jpeg_quality,
        },
        shard_size: spec.shard_size,
        complete: false,
        units,
        samples: 0,
        counts: BTreeMap::new(),
        samples_with: BTreeMap::new(),
        skipped: BTreeMap::new(),
        shards: Vec::new(),
        part: (spec.part != ego_shard::Shard::WHOLE).then_some(Part {
            index: spec.part.index,
            of: spec.part.count,
        }),
    }
}

/// Joins the part folders of a build split over machines (`--shard I/N`, each a
/// complete build of its shard files) into `out`: every shard file and its units'
/// images copied, and the manifest of the whole build, byte for byte what one job
/// writes. Refuses parts of different builds, a missing or repeated part, a part not
/// finished, and an output folder that already holds a dataset, naming them.
pub fn merge_parts(dirs: &[PathBuf], out: &Path) -> Result<Manifest> {
    let refuse = |message: String| Error::Option(format!("data merge: {message}"));
    let first = dirs
        .first()
        .ok_or_else(|| refuse("name the part folders".into()))?;
    if out.join("manifest.json").exists() {
        return Err(refuse(format!(
            "{} already holds a dataset: merge into a new folder",
            out.display()
        )));
    }
    let parts = dirs
        .iter()
        .map(|d| Manifest::read(d))
        .collect::<Result<Vec<_>>>()?;
    let reference = &parts[0];
    let of = reference.part.map_or(1, |p| p.of);
    let mut seen: BTreeMap<usize, &PathBuf> = BTreeMap::new();
    for (dir, m) in dirs.iter().zip(&parts) {
        let part = m.part.unwrap_or(Part { index: 0, of: 1 });
        if !m.same_build_but_part(reference) || part.of != of {
            return Err(refuse(format!(
                "{} is not a part of the build in {} (another source, arguments, seed, shard size or part count)",
                dir.display(),
                first.display()
            )));
        }
        if !m.complete {
            return Err(refuse(format!(
                "{} is not finished (rerun its build to complete it)",
                dir.display()
            )));
        }
        if let Some(other) = seen.insert(part.index, dir) {
            return Err(refuse(format!(
                "part {} of {of} is both {} and {}",
                part.index,
                other.display(),
                dir.display()
            )));
        }
    }
    let missing: Vec<String> = (0..of)
        .filter(|i| !seen.contains_key(i))
        .map(|i| i.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(refuse(format!(
            "part(s) {} of {of} missing (given {})",
            missing.join(", "),
            dirs.len()
        )));
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io("create folder", out, e))?;
    let mut merged = Manifest {
        part: None,
        shards: Vec::new(),
        ..reference.clone()
    };
    for (dir, m) in dirs.iter().zip(&parts) {
        for s in &m.shards {
            let bytes = std::fs::read(dir.join(&s.file))
                .map_err(|e| Error::io("read", dir.join(&s.file), e))?;
            if let Err(why) = s.verify(&bytes) {
                return Err(refuse(format!("{}: {why}", dir.join(&s.file).display())));
            }
            write_atomic(&out.join(&s.file), &bytes)?;
            for unit in &s.units {
                copy_tree(
                    &dir.join("images").join(unit),
                    &out.join("images").join(unit),
                )?;
            }
            merged.shards.push(s.clone());
        }
    }
    merged.shards.sort_by(|a, b| a.file.cmp(&b.file));
    merged.complete = true;
    merged.total();
    write_atomic(&out.join("manifest.json"), merged.to_json().as_bytes())?;
    Ok(merged)
}

/// Copies the files under `from` (a unit's images) to `to`; nothing when it does not
/// exist (a unit without images).
fn copy_tree(from: &Path, to: &Path) -> Result<()> {
    if !from.exists() {
        return Ok(());
    }
    if from.is_dir() {
        std::fs::create_dir_all(to).map_err(|e| Error::io("create folder", to, e))?;
        for e in std::fs::read_dir(from).map_err(|e| Error::io("read folder", from, e))? {
            let e = e.map_err(|e| Error::io("read folder", from, e))?;
            copy_tree(&e.path(), &to.join(e.file_name()))?;
        }
        return Ok(());
    }
    let bytes = std::fs::read(from).map_err(|e| Error::io("read", from, e))?;
    write_atomic(to, &bytes)
}

fn shard_name(i: usize) -> String {
    format!("shard-{i:05}.jsonl")
}

/// Reads every sample of a dataset folder, in shard order, with image paths
/// resolving against the folder. Errors name the shard and line; a shard
/// whose size or SHA-256 differs from the manifest's is refused, naming it.
pub fn read_samples(dir: &Path) -> Result<Vec<(PathBuf, usize, Sample)>> {
    let mut out = Vec::new();
    for_each_sample(dir, |path, line, sample| {
        out.push((path.to_path_buf(), line, sample));
        Ok(())
    })?;
    Ok(out)
}

/// The manifest of a dataset folder whose build finished.
pub(crate) fn complete_manifest(dir: &Path) -> Result<Manifest> {
    let manifest = Manifest::read(dir)?;
    if !manifest.complete {
        return Err(Error::input(
            dir.join("manifest.json"),
            "the dataset build did not finish; rerun the builder with the same arguments to complete it",
        ));
    }
    Ok(manifest)
}

/// Calls `f` with each sample of a finished dataset folder (shard, line from
/// 1, sample), one shard in memory at a time, each checked against its size
/// and SHA-256 before its first line is used. Returns how many shards had no
/// checksum to check (a [`DATASET_FORMAT_V1`](crate::DATASET_FORMAT_V1) manifest).
pub(crate) fn for_each_sample(
    dir: &Path,
    mut f: impl FnMut(&Path, usize, Sample) -> Result<()>,
) -> Result<usize> {
    let manifest = complete_manifest(dir)?;
    let mut unverified = 0;
    for shard in &manifest.shards {
        let path = dir.join(&shard.file);
        let bytes = std::fs::read(&path).map_err(|e| Error::io("read", &path, e))?;
        if manifest.has_checksums() {
            shard.verify(&bytes).map_err(|why| {
                Error::input(
                    &path,
                    format!(
                        "{why} (changed since it was built; rerun the builder with the same arguments to rebuild it)"
                    ),
                )
            })?;
        } else {
            unverified += 1;
        }
        let text = String::from_utf8(bytes).map_err(|e| {
            let valid = &e.as_bytes()[..e.utf8_error().valid_up_to()];
            let line = 1 + std::str::from_utf8(valid).map_or(0, |t| t.matches('\n').count());
            Error::line(&path, line, "not UTF-8 text")
        })?;
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let sample = Sample::from_json(line)
                .map_err(|e| Error::line(&path, i + 1, e.to_string()))?
                .with_base_dir(dir);
            f(&path, i + 1, sample)?;
        }
    }
    Ok(unverified)
}
