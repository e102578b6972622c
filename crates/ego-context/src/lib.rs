//! EgoActing context: episode memory, frame sampling and resizing, the EgoActing sample and the prompt.
//!
//! At every decision step the model sees the instruction, up to 10 historical
//! frames sampled from the episode so far (240p) and the 3 most recent
//! frame–action pairs (480p), the newest without its action. This crate keeps
//! the [`EpisodeMemory`], applies the selection rule ([`select_frames`]),
//! resizes with `fast_image_resize` and encodes JPEG with `jpeg-encoder`
//! (each frame once per resolution per episode; with the `turbojpeg` feature
//! the system's libjpeg-turbo encodes instead, about 4× faster), and renders the
//! [`Sample`] through the [`Prompt`] template as plain text, as an OpenAI
//! chat-completions body ([`ChatRequest`]) or as neutral [`Part`]s.
//!
//! # The EgoActing sample JSON
//!
//! One type serves as inference request and as dataset record:
//!
//! ```json
//! {"instruction": "Approach and grab the red apple on the desk",
//!  "history": [{"image": "frames/000003.jpg", "t": 4.5}],
//!  "recent":  [{"image": "frames/000012.jpg", "t": 18.0, "actions": "Turn left 20.0 degrees; Move forward 0.60 meters"},
//!              {"image": "data:image/jpeg;base64,/9j/4AAQ…", "t": 19.5, "actions": null}],
//!  "target": "Move forward 0.30 meters; Grab the red apple",
//!  "meta": {}}
//! ```
//!
//! - `instruction` (string, required).
//! - `history` (default `[]`): at most 10 `{"image", "t"}` entries, oldest first.
//! - `recent` (required): 1 to 3 `{"image", "t", "actions"}` entries, oldest
//!   first; `actions` is canonical action text or `null`, and must be `null`
//!   on the last (newest) entry.
//! - `image`: a path relative to the sample file's folder (or absolute), or a
//!   `data:<mime>;base64,…` URL. In-memory frames serialize as JPEG `data:` URLs.
//! - `t`: seconds since the episode start (finite).
//! - `target` (default `null`): the action text to predict; datasets only.
//! - `meta` (default `{}`): free-form, kept as it is.
//! - Unknown fields anywhere are an error. Serialization always writes all
//!   five top-level keys.
//!
//! Images are brought to their slot's resolution when rendered: height 480
//! (recent) or 240 (history), aspect kept, width rounded to the nearest even
//! number ([`target_size`]). A JPEG already at that size is passed through;
//! images whose header announces more than [`ImageOptions::max_pixels`] are
//! rejected before decoding.
//!
//! ```
//! use ego_context::{ChatOptions, EpisodeMemory, ImageOptions, Prompt};
//! let mut memory = EpisodeMemory::new("Walk to the door");
//! memory.push_frame(0.0, image::RgbImage::new(640, 480))?;
//! let sample = memory.sample()?;
//! let prompt = Prompt::default();
//! assert!(prompt.render_text(&sample)?.ends_with("Recent Observations:\n<image>\nNext action:"));
//! let body = prompt.render_openai(&sample, &ImageOptions::default(), &ChatOptions::new("egoactor-8b"))?;
//! assert_eq!(body.image_count(), 1);
//! # Ok::<(), ego_context::Error>(())
//! ```

mod error;
mod files;
mod memory;
mod openai;
mod pixels;
mod prompt;
mod sample;
mod select;

pub use self::error::{Error, Result};
pub use self::files::{TEMP_SUFFIX, temp_file_beside, write_atomic};
pub use self::memory::{EpisodeMemory, history_image};
pub use self::openai::{ChatMessage, ChatOptions, ChatRequest, ContentPart, ImageUrl};
pub use self::pixels::{
    EncodedImage, ImageOptions, MAX_ASPECT_RATIO, decode_image, decode_image_url, scale_and_encode,
    target_size,
};
pub use self::prompt::{DEFAULT_TEMPLATE, IMAGE_PLACEHOLDER, Part, Prompt, Slot};
pub use self::sample::{HistoryEntry, ImageRef, PreparedImages, RecentEntry, Sample};
pub use self::select::{HISTORY_LEN, RECENT_LEN, Selection, select_frames};
