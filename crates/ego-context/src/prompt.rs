//! The EgoActing prompt template and its three renderings.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use minijinja::Environment;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::openai::{ChatMessage, ChatOptions, ChatRequest, ContentPart, ImageUrl};
use crate::pixels::{EncodedImage, ImageOptions};
use crate::sample::Sample;

/// The bundled EgoActing template (the paper's appendix "Data Format").
pub const DEFAULT_TEMPLATE: &str = include_str!("../templates/egoacting.jinja");

/// What the text rendering writes where an image goes.
pub const IMAGE_PLACEHOLDER: &str = "<image>";

// Images are marked in the rendered template by `\u{1}<index>\u{2}`; the two
// control characters are removed from user text before rendering.
const MARK_OPEN: char = '\u{1}';
const MARK_CLOSE: char = '\u{2}';
const NAME: &str = "egoacting";

/// Which part of the sample an image belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Slot {
    /// A sampled historical frame (240p).
    History,
    /// A recent frame (480p).
    Recent,
}

/// One piece of the rendered prompt, for an engine that takes text and images
/// in order (the native Qwen3-VL engine).
#[derive(Debug, Clone)]
pub enum Part {
    /// Prompt text.
    Text(String),
    /// An image, JPEG at its slot's resolution.
    Image {
        /// History or recent.
        slot: Slot,
        /// Index within the slot.
        index: usize,
        /// The encoded image.
        image: Arc<EncodedImage>,
    },
}

/// The prompt template, compiled once. [`Prompt::default`] is the bundled
/// EgoActing prompt; [`Prompt::from_file`] loads a replacement.
#[derive(Debug, Clone)]
pub struct Prompt {
    env: Arc<Environment<'static>>,
}

impl Default for Prompt {
    #[allow(clippy::expect_used)] // the bundled template is compiled by the test `default_template_compiles`
    fn default() -> Self {
        Self::from_template(DEFAULT_TEMPLATE).expect("the bundled template compiles")
    }
}

#[derive(Serialize)]
struct HistoryCtx {
    image: String,
    t: f64,
    number: usize,
}

#[derive(Serialize)]
struct RecentCtx {
    image: String,
    t: f64,
    number: usize,
    actions: String,
}

#[derive(Serialize)]
struct Ctx {
    instruction: String,
    history: Vec<HistoryCtx>,
    recent: Vec<RecentCtx>,
}

enum Segment<'a> {
    Text(&'a str),
    Image(usize),
}

fn clean(s: &str) -> String {
    s.chars()
        .filter(|&c| c != MARK_OPEN && c != MARK_CLOSE)
        .collect()
}

fn mark(i: usize) -> String {
    format!("{MARK_OPEN}{i}{MARK_CLOSE}")
}

impl Prompt {
    /// Compiles a template from source (minijinja; see the bundled one for the variables).
    pub fn from_template(source: impl Into<String>) -> Result<Self> {
        Self::compile(source.into(), None)
    }

    /// Reads and compiles a template file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let src = crate::files::read_text_at_most(path, crate::files::MAX_TEXT_FILE_BYTES)
            .map_err(|source| Error::Io {
                what: "template",
                path: path.into(),
                source,
            })?;
        Self::compile(src, Some(path.into()))
    }

    fn compile(source: String, path: Option<PathBuf>) -> Result<Self> {
        let mut env = Environment::new();
        let syntax = minijinja::syntax::SyntaxConfig::builder()
            .trim_blocks(true)
            .lstrip_blocks(true)
            .build();
        env.set_syntax(syntax.map_err(|e| Error::Template {
            message: format!("{e:#}"),
            path: path.clone(),
        })?);
        env.set_undefined_behavior(minijinja::UndefinedBehavior::Strict);
        env.add_template_owned(NAME, source)
            .map_err(|e| Error::Template {
                message: format!("{e:#}"),
                path,
            })?;
        Ok(Self { env: Arc::new(env) })
    }

    fn render_marked(&self, sample: &Sample) -> Result<String> {
        sample.validate()?;
        let n_hist = sample.history.len();
        let last = sample.recent.len() - 1;
        let ctx = Ctx {
            instruction: clean(&sample.instruction),
            history: (sample.history.iter().enumerate())
                .map(|(i, h)| HistoryCtx {
                    image: mark(i),
                    t: h.t,
                    number: i + 1,
                })
                .collect(),
            recent: (sample.recent.iter().enumerate())
                .map(|(i, r)| RecentCtx {
                    image: mark(n_hist + i),
                    t: r.t,
                    number: i + 1,
                    actions: if i == last {
                        String::new()
                    } else {
                        clean(r.actions.as_deref().unwrap_or_default())
                    },
                })
                .collect(),
        };
        let tmpl = self.env.get_template(NAME).map_err(|e| Error::Template {
            message: format!("{e:#}"),
            path: None,
        })?;
        let mut out = tmpl
            .render(minijinja::value::Serde(ctx))
            .map_err(|e| Error::Template {
                message: format!("{e:#}"),
                path: None,
            })?;
        out.truncate(out.trim_end().len());
        Ok(out)
    }

    fn segments(marked: &str) -> impl Iterator<Item = Segment<'_>> {
        let mut rest = marked;
        std::iter::from_fn(move || {
            if rest.is_empty() {
                return None;
            }
            if let Some(after) = rest.strip_prefix(MARK_OPEN)
                && let Some(end) = after.find(MARK_CLOSE)
                && let Ok(i) = after[..end].parse()
            {
                rest = &after[end + MARK_CLOSE.len_utf8()..];
                return Some(Segment::Image(i));
            }
            // text up to the next marker (a marker can only come from us: user text is cleaned)
            // (past the first character, whatever its width: `rest[1..]` split a
            // multi-byte one)
            let first = rest.chars().next().map_or(1, char::len_utf8);
            let cut = rest[first..]
                .find(MARK_OPEN)
                .map_or(rest.len(), |p| p + first);
            let (text, tail) = rest.split_at(cut);
            rest = tail;
            Some(Segment::Text(text))
        })
    }

    /// The prompt as plain text with [`IMAGE_PLACEHOLDER`] where each image goes.
    /// Needs no image: files are not read.
    pub fn render_text(&self, sample: &Sample) -> Result<String> {
        let marked = self.render_marked(sample)?;
        let mut out = String::with_capacity(marked.len());
        for seg in Self::segments(&marked) {
            match seg {
                Segment::Text(t) => out.push_str(t),
                Segment::Image(_) => out.push_str(IMAGE_PLACEHOLDER),
            }
        }
        Ok(out)
    }

    /// The prompt as text and image parts in order, images prepared at their
    /// slots' resolutions (for the native engine). Empty text parts are dropped.
    pub fn render_parts(&self, sample: &Sample, options: &ImageOptions) -> Result<Vec<Part>> {
        let marked = self.render_marked(sample)?;
        let images = sample.prepare_images(options)?;
        let n_hist = images.history.len();
        let mut parts = Vec::new();
        for seg in Self::segments(&marked) {
            match seg {
                Segment::Text("") => {}
                Segment::Text(t) => parts.push(Part::Text(t.to_owned())),
                Segment::Image(i) if i < n_hist => {
                    parts.push(Part::Image {
                        slot: Slot::History,
                        index: i,
                        image: Arc::clone(&images.history[i]),
                    });
                }
                Segment::Image(i) => {
                    let index = i - n_hist;
                    if let Some(image) = images.recent.get(index) {
                        parts.push(Part::Image {
                            slot: Slot::Recent,
                            index,
                            image: Arc::clone(image),
                        });
                    }
                }
            }
        }
        Ok(parts)
    }

    /// The OpenAI chat-completions body: one user message whose content parts
    /// interleave text and JPEG `data:` URL images.
    pub fn render_openai(
        &self,
        sample: &Sample,
        images: &ImageOptions,
        chat: &ChatOptions,
    ) -> Result<ChatRequest> {
        let content = (self.render_parts(sample, images)?.into_iter())
            .map(|p| match p {
                Part::Text(text) => ContentPart::Text { text },
                Part::Image { image, .. } => ContentPart::ImageUrl {
                    image_url: ImageUrl::Encoded(image),
                },
            })
            .collect();
        Ok(ChatRequest {
            model: chat.model.clone(),
            messages: vec![ChatMessage {
                role: "user".into(),
                content,
            }],
            temperature: Some(chat.temperature),
            max_tokens: Some(chat.max_tokens),
            max_completion_tokens: None,
            top_p: None,
            top_k: None,
            seed: chat.seed,
            n: None,
            stream: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::{HistoryEntry, ImageRef, RecentEntry};

    fn sample(n_hist: usize, n_recent: usize) -> Sample {
        let history = (0..n_hist)
            .map(|i| HistoryEntry {
                image: ImageRef::Path(format!("h{i}.jpg").into()),
                t: i as f64,
            })
            .collect();
        let recent = (0..n_recent)
            .map(|i| RecentEntry {
                image: ImageRef::Path(format!("r{i}.jpg").into()),
                t: 10.0 + i as f64,
                actions: (i + 1 < n_recent)
                    .then(|| format!("Turn left {}.0 degrees", 10 * (i + 1))),
            })
            .collect();
        Sample::new("Walk to the door", history, recent).unwrap()
    }

    #[test]
    fn default_template_compiles() {
        let _ = Prompt::default();
    }

    #[test]
    fn text_has_one_placeholder_per_image() {
        for (h, r) in [(0, 1), (0, 3), (1, 3), (10, 3)] {
            let text = Prompt::default().render_text(&sample(h, r)).unwrap();
            assert_eq!(text.matches(IMAGE_PLACEHOLDER).count(), h + r, "{text}");
            assert!(text.ends_with("<image>\nNext action:"), "{text}");
            assert_eq!(text.matches("Next action:").count(), r);
        }
    }

    #[test]
    fn user_text_cannot_forge_an_image_marker() {
        let mut s = sample(0, 1);
        s.instruction = "go \u{1}0\u{2} there".into();
        let text = Prompt::default().render_text(&s).unwrap();
        assert_eq!(text.matches(IMAGE_PLACEHOLDER).count(), 1);
        assert!(text.contains("go 0 there"));
    }

    #[test]
    fn regression_text_that_starts_with_a_wide_character_renders() {
        // A text segment was cut at byte 1: an instruction or a template starting with
        // `Ö`, or Chinese text right after an image, panicked.
        let mut s = sample(1, 1);
        s.instruction = "Ölfass holen".into();
        let p = Prompt::from_template("{{ instruction }}{% for h in history %}{{ h.image }}找到厨房{% endfor %}{% for r in recent %}{{ r.image }}{% endfor %}").unwrap();
        assert_eq!(
            p.render_text(&s).unwrap(),
            "Ölfass holen<image>找到厨房<image>"
        );
    }

    #[test]
    fn custom_template_and_template_errors() {
        let p = Prompt::from_template("{{ instruction }}|{% for h in history %}{{ h.image }}{% endfor %}|{% for r in recent %}{{ r.image }}{{ r.actions }};{% endfor %}").unwrap();
        assert_eq!(
            p.render_text(&sample(1, 2)).unwrap(),
            "Walk to the door|<image>|<image>Turn left 10.0 degrees;<image>;"
        );
        assert!(matches!(
            Prompt::from_template("{% for %}"),
            Err(Error::Template { .. })
        ));
        let unknown = Prompt::from_template("{{ nope.field }}").unwrap();
        assert!(matches!(
            unknown.render_text(&sample(0, 1)),
            Err(Error::Template { .. })
        ));
        assert!(matches!(
            Prompt::from_file("/nonexistent/t.jinja"),
            Err(Error::Io {
                what: "template",
                ..
            })
        ));
    }
}
