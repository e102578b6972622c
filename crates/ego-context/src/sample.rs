//! The EgoActing sample: one type for inference requests and dataset records.

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rayon::prelude::*;
use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize, Serializer};

use crate::error::{Error, Result};
use crate::pixels::{EncodedImage, ImageOptions, decode_data_url, prepare_bytes};
use crate::select::{HISTORY_LEN, RECENT_LEN};

/// Where an image of a sample comes from.
///
/// In JSON every variant is a string: a `data:` URL for [`ImageRef::DataUrl`]
/// and [`ImageRef::Jpeg`], else a path relative to the sample file.
#[derive(Debug, Clone, PartialEq)]
pub enum ImageRef {
    /// A file, relative to the sample file's folder (or absolute).
    Path(PathBuf),
    /// A `data:<mime>;base64,…` URL, decoded when the sample is rendered.
    DataUrl(Arc<str>),
    /// An encoded JPEG in memory, already at its slot's resolution when it
    /// comes from [`EpisodeMemory`](crate::EpisodeMemory). Cloning shares it.
    Jpeg(Arc<EncodedImage>),
}

impl ImageRef {
    /// The image as a JPEG at `target_height` (see [`target_size`](crate::target_size)).
    /// In-memory JPEGs already at that height are shared, not re-encoded.
    /// Relative paths are resolved against `base_dir`.
    pub fn prepare(
        &self,
        target_height: u32,
        base_dir: Option<&Path>,
        options: &ImageOptions,
        slot: &str,
    ) -> Result<Arc<EncodedImage>> {
        match self {
            Self::Jpeg(enc) if enc.height() == target_height && enc.width() % 2 == 0 => {
                Ok(Arc::clone(enc))
            }
            Self::Jpeg(enc) => Ok(Arc::new(prepare_bytes(
                enc.jpeg().to_vec(),
                target_height,
                options,
                slot,
            )?)),
            Self::DataUrl(url) => {
                let origin = format!("{slot} (data: URL)");
                let bytes = decode_data_url(url, &origin)?;
                Ok(Arc::new(prepare_bytes(
                    bytes,
                    target_height,
                    options,
                    &origin,
                )?))
            }
            Self::Path(p) => {
                let path = match base_dir {
                    Some(dir) if p.is_relative() => dir.join(p),
                    _ => p.clone(),
                };
                let bytes = crate::files::read_at_most(&path, crate::files::MAX_IMAGE_FILE_BYTES)
                    .map_err(|source| Error::Io {
                    what: "image",
                    path: path.clone(),
                    source,
                })?;
                let origin = format!("{slot} {}", path.display());
                Ok(Arc::new(prepare_bytes(
                    bytes,
                    target_height,
                    options,
                    &origin,
                )?))
            }
        }
    }
}

impl Serialize for ImageRef {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            Self::Path(p) => match p.to_str() {
                Some(p) => s.serialize_str(p),
                None => Err(serde::ser::Error::custom(format!(
                    "image path is not UTF-8: {}",
                    p.display()
                ))),
            },
            Self::DataUrl(url) => s.serialize_str(url),
            Self::Jpeg(enc) => s.serialize_str(enc.data_url()),
        }
    }
}

impl<'de> Deserialize<'de> for ImageRef {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = ImageRef;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an image path or a data: URL")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> std::result::Result<ImageRef, E> {
                if v.is_empty() {
                    Err(E::custom("empty image reference"))
                } else if v.starts_with("data:") {
                    Ok(ImageRef::DataUrl(v.into()))
                } else {
                    Ok(ImageRef::Path(v.into()))
                }
            }
        }
        d.deserialize_str(V)
    }
}

/// A sampled historical frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HistoryEntry {
    /// The frame.
    pub image: ImageRef,
    /// Its time, seconds from the episode start.
    pub t: f64,
}

/// A recent frame and the actions taken after it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecentEntry {
    /// The frame.
    pub image: ImageRef,
    /// Its time, seconds from the episode start.
    pub t: f64,
    /// Canonical action text that followed the frame; `None` on the last entry.
    pub actions: Option<String>,
}

/// The EgoActing sample: instruction, sampled history and recent frame–action
/// pairs, and in datasets the target action text. See the crate docs for its JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SampleFields")]
pub struct Sample {
    /// The natural-language instruction.
    pub instruction: String,
    /// At most 10 sampled historical frames, oldest first.
    pub history: Vec<HistoryEntry>,
    /// One to three recent frames, oldest first; the last has no actions.
    pub recent: Vec<RecentEntry>,
    /// The action text to predict (datasets only).
    pub target: Option<String>,
    /// Free-form metadata (source dataset, episode id…), kept as it is.
    pub meta: serde_json::Map<String, serde_json::Value>,
    /// Folder that relative image paths are resolved against.
    #[serde(skip)]
    base_dir: Option<PathBuf>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SampleFields {
    instruction: String,
    #[serde(default)]
    history: Vec<HistoryEntry>,
    recent: Vec<RecentEntry>,
    #[serde(default)]
    target: Option<String>,
    #[serde(default)]
    meta: serde_json::Map<String, serde_json::Value>,
}

impl TryFrom<SampleFields> for Sample {
    type Error = Error;
    fn try_from(f: SampleFields) -> Result<Self> {
        Sample::new(f.instruction, f.history, f.recent).map(|s| Sample {
            target: f.target,
            meta: f.meta,
            ..s
        })
    }
}

impl Sample {
    /// A checked sample without target or metadata.
    pub fn new(
        instruction: impl Into<String>,
        history: Vec<HistoryEntry>,
        recent: Vec<RecentEntry>,
    ) -> Result<Self> {
        let s = Self {
            instruction: instruction.into(),
            history,
            recent,
            target: None,
            meta: serde_json::Map::new(),
            base_dir: None,
        };
        s.validate()?;
        Ok(s)
    }

    /// Checks the EgoActing rules: at most 10 history entries, 1 to 3 recent
    /// ones, no actions on the last recent entry, finite times.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::InvalidSample(m));
        if self.history.len() > HISTORY_LEN {
            return bad(format!(
                "history holds {} entries, at most {HISTORY_LEN} allowed",
                self.history.len()
            ));
        }
        if self.recent.is_empty() || self.recent.len() > RECENT_LEN {
            return bad(format!(
                "recent holds {} entries, 1 to {RECENT_LEN} allowed",
                self.recent.len()
            ));
        }
        if let Some(last) = self.recent.last()
            && last.actions.is_some()
        {
            return bad(format!(
                "recent[{}] is the newest frame and must have \"actions\": null",
                self.recent.len() - 1
            ));
        }
        let times = self
            .history
            .iter()
            .map(|h| ("history", h.t))
            .chain(self.recent.iter().map(|r| ("recent", r.t)));
        for (i, (slot, t)) in times.enumerate() {
            if !t.is_finite() {
                return bad(format!("{slot} entry {i} has a non-finite time"));
            }
        }
        Ok(())
    }

    /// Parses sample JSON; relative image paths stay unresolved (see [`Sample::with_base_dir`]).
    pub fn from_json(json: &str) -> Result<Self> {
        serde_json::from_str(json).map_err(|source| Error::SampleJson { path: None, source })
    }

    /// Reads a sample file; relative image paths resolve against its folder.
    pub fn read(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = crate::files::read_text_at_most(path, crate::files::MAX_TEXT_FILE_BYTES)
            .map_err(|source| Error::Io {
                what: "sample",
                path: path.into(),
                source,
            })?;
        let sample: Self = serde_json::from_str(&text).map_err(|source| Error::SampleJson {
            path: Some(path.into()),
            source,
        })?;
        Ok(sample.with_base_dir(path.parent().map(Path::to_path_buf).unwrap_or_default()))
    }

    /// The sample as JSON (in-memory JPEGs become `data:` URLs).
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string(self).map_err(Error::Serialize)
    }

    /// Sets the folder that relative image paths resolve against.
    #[must_use]
    pub fn with_base_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.base_dir = Some(dir.into());
        self
    }

    /// The folder that relative image paths resolve against, if set.
    pub fn base_dir(&self) -> Option<&Path> {
        self.base_dir.as_deref()
    }

    /// Every image at its slot's resolution: history at
    /// [`ImageOptions::history_height`], recent at [`ImageOptions::recent_height`].
    pub fn prepare_images(&self, options: &ImageOptions) -> Result<PreparedImages> {
        let base = self.base_dir();
        // Files are read, decoded, resized and encoded in parallel, one image a task.
        let history = (self.history.par_iter().enumerate())
            .map(|(i, h)| {
                h.image.prepare(
                    options.history_height,
                    base,
                    options,
                    &format!("history[{i}]"),
                )
            })
            .collect::<Result<_>>()?;
        let recent = (self.recent.par_iter().enumerate())
            .map(|(i, r)| {
                r.image.prepare(
                    options.recent_height,
                    base,
                    options,
                    &format!("recent[{i}]"),
                )
            })
            .collect::<Result<_>>()?;
        Ok(PreparedImages { history, recent })
    }
}

/// A sample's images, encoded at their slots' resolutions.
#[derive(Debug, Clone)]
pub struct PreparedImages {
    /// One per history entry.
    pub history: Vec<Arc<EncodedImage>>,
    /// One per recent entry.
    pub recent: Vec<Arc<EncodedImage>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = r#"{"instruction": "Approach and grab the red apple on the desk",
 "history": [{"image": "frames/000003.jpg", "t": 4.5}],
 "recent":  [{"image": "frames/000012.jpg", "t": 18.0, "actions": "Turn left 20.0 degrees; Move forward 0.60 meters"},
             {"image": "data:image/jpeg;base64,AAAA", "t": 19.5, "actions": null}],
 "target": "Move forward 0.30 meters; Grab the red apple",
 "meta": {"source": "sim"}}"#;

    #[test]
    fn parses_the_design_example_and_round_trips() {
        let s = Sample::from_json(OK).unwrap();
        assert_eq!(
            s.history[0].image,
            ImageRef::Path("frames/000003.jpg".into())
        );
        assert!(matches!(s.recent[1].image, ImageRef::DataUrl(_)));
        assert_eq!(
            s.target.as_deref(),
            Some("Move forward 0.30 meters; Grab the red apple")
        );
        let back = Sample::from_json(&s.to_json().unwrap()).unwrap();
        assert_eq!(back, s);
        let v: serde_json::Value = serde_json::from_str(&s.to_json().unwrap()).unwrap();
        let keys: Vec<_> = v.as_object().unwrap().keys().cloned().collect();
        assert_eq!(keys, ["history", "instruction", "meta", "recent", "target"]);
    }

    #[test]
    fn minimal_sample_defaults_history_target_meta() {
        let s = Sample::from_json(
            r#"{"instruction":"x","recent":[{"image":"a.png","t":0,"actions":null}]}"#,
        )
        .unwrap();
        assert!(s.history.is_empty() && s.target.is_none() && s.meta.is_empty());
        let out = s.to_json().unwrap();
        assert!(
            out.contains(r#""target":null"#) && out.contains(r#""meta":{}"#),
            "{out}"
        );
    }

    fn err(json: &str) -> String {
        Sample::from_json(json).unwrap_err().to_string()
    }

    #[test]
    fn rejects_broken_samples_with_a_reason() {
        let r = r#"{"image":"a.png","t":0,"actions":"Turn left 10.0 degrees"}"#;
        let last = r#"{"image":"a.png","t":1,"actions":null}"#;
        assert!(
            err(&format!(
                r#"{{"instruction":"x","recent":[{r},{r},{r},{last}]}}"#
            ))
            .contains("recent holds 4 entries")
        );
        assert!(err(r#"{"instruction":"x","recent":[]}"#).contains("recent holds 0"));
        assert!(
            err(&format!(r#"{{"instruction":"x","recent":[{r}]}}"#))
                .contains("must have \"actions\": null")
        );
        assert!(
            err(&format!(
                r#"{{"instruction":"x","recent":[{last}],"extra":1}}"#
            ))
            .contains("unknown field `extra`")
        );
        assert!(err(r#"{"instruction":"x","recent":[{"image":"a.png","t":0,"actions":null,"depth":"d.png"}]}"#).contains("unknown field `depth`"));
        assert!(
            err(r#"{"instruction":"x","recent":[{"image":"","t":0,"actions":null}]}"#)
                .contains("empty image")
        );
        let h = r#"{"image":"h.png","t":0}"#;
        let many = [h; 11].join(",");
        assert!(
            err(&format!(
                r#"{{"instruction":"x","history":[{many}],"recent":[{last}]}}"#
            ))
            .contains("history holds 11")
        );
        assert!(err(r#"{"instruction":"x""#).contains("invalid sample JSON"));
    }

    #[test]
    fn regression_an_image_that_is_a_device_or_too_large_is_refused_unread() {
        // `/dev/zero` was read until memory ran out.
        let s = Sample::from_json(
            r#"{"instruction":"x","recent":[{"image":"/dev/zero","t":0,"actions":null}]}"#,
        )
        .unwrap();
        let e = s.prepare_images(&ImageOptions::default()).unwrap_err();
        let why = std::error::Error::source(&e).unwrap().to_string();
        assert!(
            e.to_string().ends_with("/dev/zero") && why == "not a regular file",
            "{e}: {why}"
        );
        let dir = tempfile::tempdir().unwrap();
        let big = dir.path().join("big.png");
        std::fs::File::create(&big)
            .unwrap()
            .set_len(crate::files::MAX_IMAGE_FILE_BYTES + 1)
            .unwrap();
        let e = crate::files::read_at_most(&big, crate::files::MAX_IMAGE_FILE_BYTES).unwrap_err();
        assert!(e.to_string().contains("larger than"), "{e}");
        // A FIFO without a writer: opening it would wait for ever.
        #[cfg(unix)]
        {
            let fifo = dir.path().join("fifo.png");
            let made = std::process::Command::new("mkfifo").arg(&fifo).status();
            if made.is_ok_and(|s| s.success()) {
                let e = crate::files::read_at_most(&fifo, 1 << 20).unwrap_err();
                assert_eq!(e.to_string(), "not a regular file");
            }
        }
    }

    #[test]
    fn missing_image_file_names_the_path() {
        let s = Sample::from_json(
            r#"{"instruction":"x","recent":[{"image":"nope/missing.jpg","t":0,"actions":null}]}"#,
        )
        .unwrap()
        .with_base_dir("/nonexistent-dir");
        let e = s
            .prepare_images(&ImageOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("cannot read image: ")
                && e.ends_with("/nonexistent-dir/nope/missing.jpg"),
            "{e}"
        );
    }
}
