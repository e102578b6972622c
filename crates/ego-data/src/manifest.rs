//! `manifest.json`: what a dataset folder holds and how it was built.

use std::collections::BTreeMap;
use std::path::Path;

use ego_action::Action;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The `format` field of every manifest this crate writes: `/2` lists each
/// shard's size and SHA-256 ([`ShardInfo::bytes`], [`ShardInfo::sha256`]).
pub const DATASET_FORMAT: &str = "egoacting-dataset/2";

/// The format before shard checksums, still read: a resumed build rebuilds
/// its shards (nothing unverified is trusted) and an export reads them
/// unverified, counting them in [`ExportSummary::unverified_shards`](crate::ExportSummary).
pub const DATASET_FORMAT_V1: &str = "egoacting-dataset/1";

/// Image settings of a dataset (the paper's: recent 480p, history 240p).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImagesInfo {
    /// Height of recent frames, pixels.
    pub recent_height: u32,
    /// Height of history frames, pixels.
    pub history_height: u32,
    /// JPEG quality.
    pub jpeg_quality: u8,
}

/// One JSONL shard: a fixed run of units (episodes, videos).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardInfo {
    /// File name inside the dataset folder (`shard-00000.jsonl`).
    pub file: String,
    /// The file's size in bytes (absent in [`DATASET_FORMAT_V1`] manifests).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bytes: Option<u64>,
    /// The file's SHA-256, lowercase hex as `sha256sum` prints it (absent in
    /// [`DATASET_FORMAT_V1`] manifests).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sha256: Option<String>,
    /// Units it covers, in order.
    pub units: Vec<String>,
    /// Samples (lines) it holds.
    pub samples: u64,
    /// Actions per type over its targets.
    pub counts: BTreeMap<String, u64>,
    /// Samples whose target has a turn (`turn`) or an NLA (`nla`).
    pub samples_with: BTreeMap<String, u64>,
    /// Candidate samples left out, by reason.
    pub skipped: BTreeMap<String, u64>,
}

/// The dataset's `manifest.json`.
///
/// ```json
/// {"format": "egoacting-dataset/2", "tool": "ego-data 0.1.0", "source": "sim",
///  "params": {...}, "seed": 0, "images": {"recent_height": 480, ...},
///  "shard_size": 16, "complete": true, "units": 20, "samples": 311,
///  "counts": {"move": 280, "turn": 120, "stop": 12, ...},
///  "samples_with": {"nla": 20, "turn": 120}, "skipped": {},
///  "shards": [{"file": "shard-00000.jsonl", "bytes": 81234, "sha256": "3f2a…",
///              "units": [...], "samples": 250, ...}]}
/// ```
///
/// It holds no time stamp or host name: a rerun writes the same bytes.
/// `complete` is false while a build is under way; a resumed build trusts
/// a listed shard only when its size and SHA-256 match (else rebuilds it),
/// and an export refuses a shard that does not match.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// [`DATASET_FORMAT`].
    pub format: String,
    /// The crate and version that wrote it.
    pub tool: String,
    /// sim, dagger, poses, egotaskqa or vlnce.
    pub source: String,
    /// The builder's arguments.
    pub params: serde_json::Value,
    /// The seed, where the source uses one.
    pub seed: Option<u64>,
    /// Image settings.
    pub images: ImagesInfo,
    /// Units per shard.
    pub shard_size: usize,
    /// Whether every shard is written.
    pub complete: bool,
    /// Units in the whole build.
    pub units: usize,
    /// Samples over all written shards.
    pub samples: u64,
    /// Actions per type over all targets (turn, look, move, sidewalk, height,
    /// speech, interaction, manipulation, stop).
    pub counts: BTreeMap<String, u64>,
    /// Samples whose target has a turn or an NLA (what balancing oversamples).
    pub samples_with: BTreeMap<String, u64>,
    /// Candidates left out, by reason, over all shards.
    pub skipped: BTreeMap<String, u64>,
    /// The shards written, in order.
    pub shards: Vec<ShardInfo>,
    /// Which part of a build split over machines this folder holds (`--shard I/N`:
    /// the shard files whose number is I modulo N); absent for a whole build, and
    /// after `data merge`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub part: Option<Part>,
}

/// Part `index` of `of` of a build split over machines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Part {
    /// Which part, from 0.
    pub index: usize,
    /// Of how many.
    pub of: usize,
}

impl Manifest {
    /// Reads `DIR/manifest.json` ([`DATASET_FORMAT`] or [`DATASET_FORMAT_V1`];
    /// a `/2` manifest must give every shard its `bytes` and `sha256`).
    pub fn read(dir: &Path) -> Result<Manifest> {
        let path = dir.join("manifest.json");
        let text = crate::files::read_text(&path)?;
        let m: Manifest = serde_json::from_str(&text).map_err(|cause| Error::Json {
            path: path.clone(),
            cause,
        })?;
        if m.format != DATASET_FORMAT && m.format != DATASET_FORMAT_V1 {
            return Err(Error::input(
                path,
                format!(
                    "format `{}` is not supported (expected {DATASET_FORMAT} or {DATASET_FORMAT_V1})",
                    m.format
                ),
            ));
        }
        // The part's counts bound the loops of a merge: a file's `of` is untrusted.
        if let Some(p) = m.part
            && let Err(e) = ego_shard::Shard::new(p.index, p.of)
        {
            return Err(Error::input(path, format!("part: {e}")));
        }
        // Shard and unit names become paths a merge writes and copies: each must be
        // one plain name inside the dataset (`../x` or `/etc/x` wrote outside it).
        for (i, s) in m.shards.iter().enumerate() {
            if let Some(bad) = std::iter::once(&s.file)
                .chain(&s.units)
                .find(|name| !is_plain_name(name))
            {
                return Err(Error::input(
                    path,
                    format!(
                        "shards[{i}]: `{bad}` is not a plain file or unit name (one path component, not `.` or `..`)"
                    ),
                ));
            }
        }
        if m.format == DATASET_FORMAT
            && let Some((i, s)) =
                (m.shards.iter().enumerate()).find(|(_, s)| s.bytes.is_none() || s.sha256.is_none())
        {
            return Err(Error::input(
                path,
                format!(
                    "shards[{i}] ({}): a {DATASET_FORMAT} manifest gives each shard `bytes` and `sha256`",
                    s.file
                ),
            ));
        }
        Ok(m)
    }

    /// Whether the shards carry sizes and checksums (not [`DATASET_FORMAT_V1`]).
    pub fn has_checksums(&self) -> bool {
        self.format != DATASET_FORMAT_V1
    }

    /// The manifest as pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s
    }

    /// Whether `other` was built with the same arguments (resumable into this
    /// folder). The format is left out: both readable formats hold the same
    /// shards, a `/1` one without their checksums.
    pub(crate) fn same_build(&self, other: &Manifest) -> bool {
        self.same_build_but_part(other) && self.part == other.part
    }

    /// [`Manifest::same_build`] apart from the part: two parts of one build.
    pub(crate) fn same_build_but_part(&self, other: &Manifest) -> bool {
        self.source == other.source
            && self.params == other.params
            && self.seed == other.seed
            && self.images == other.images
            && self.shard_size == other.shard_size
            && self.units == other.units
    }

    /// Recomputes the totals from the shards.
    pub(crate) fn total(&mut self) {
        self.samples = self.shards.iter().map(|s| s.samples).sum();
        let sum = |f: fn(&ShardInfo) -> &BTreeMap<String, u64>| {
            let mut out = BTreeMap::new();
            for s in &self.shards {
                for (k, v) in f(s) {
                    *out.entry(k.clone()).or_insert(0) += v;
                }
            }
            out
        };
        self.counts = sum(|s| &s.counts);
        self.samples_with = sum(|s| &s.samples_with);
        self.skipped = sum(|s| &s.skipped);
    }
}

impl ShardInfo {
    /// Checks the shard's bytes against the size and SHA-256 listed here;
    /// the error says what differs (or that nothing is listed to check).
    pub(crate) fn verify(&self, bytes: &[u8]) -> std::result::Result<(), String> {
        let (Some(size), Some(sha)) = (self.bytes, self.sha256.as_deref()) else {
            return Err(format!(
                "the manifest lists no size or SHA-256 for it ({DATASET_FORMAT_V1})"
            ));
        };
        if bytes.len() as u64 != size {
            return Err(format!(
                "the shard is {} bytes, the manifest lists {size} bytes",
                bytes.len()
            ));
        }
        let actual = crate::files::sha256_hex(bytes);
        if actual != sha {
            return Err(format!(
                "the shard's SHA-256 is {actual}, the manifest lists {sha}"
            ));
        }
        Ok(())
    }
}

/// The JSON type name of an action (DESIGN.md's action JSON `type`).
pub fn action_type(a: &Action) -> &'static str {
    match a {
        Action::Motion(m) => m.kind().json_type(),
        Action::Speech(_) => "speech",
        Action::Interaction(_) => "interaction",
        Action::Manipulation(_) => "manipulation",
        Action::Stop => "stop",
    }
}

/// Whether a target has a turn and whether it has an NLA (stop included).
pub fn target_flags(actions: &[Action]) -> (bool, bool) {
    let turn = actions
        .iter()
        .any(|a| matches!(a, Action::Motion(m) if m.axis() == ego_action::Axis::Yaw));
    let nla = actions.iter().any(|a| !matches!(a, Action::Motion(_)));
    (turn, nla)
}

/// One plain path component: not empty, `.` or `..`, no separator.
pub(crate) fn is_plain_name(name: &str) -> bool {
    let mut parts = std::path::Path::new(name).components();
    matches!(
        (parts.next(), parts.next()),
        (Some(std::path::Component::Normal(_)), None)
    ) && !name.contains(['/', '\\'])
}
