//! Episode memory: every frame so far, the actions after each, and the
//! per-frame cache of resized, encoded images.

use std::sync::{Arc, OnceLock};

use ego_action::Action;
use image::RgbImage;
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::pixels::{EncodedImage, ImageOptions, decode_image, scale_and_encode, target_size};
use crate::sample::{HistoryEntry, ImageRef, RecentEntry, Sample};
use crate::select::{HISTORY_LEN, RECENT_LEN, Selection, select_frames};

#[derive(Debug, Clone)]
struct StoredFrame {
    t: f64,
    /// `None` once [`EpisodeMemory::compact`] found no sample will need them.
    pixels: Option<Arc<RgbImage>>,
    actions: Option<String>,
    // Each frame is resized and encoded at most once per resolution over the episode.
    history: OnceLock<Arc<EncodedImage>>,
    recent: OnceLock<Arc<EncodedImage>>,
}

/// The instruction, every frame so far with its time, and the actions that
/// followed each frame.
///
/// [`EpisodeMemory::sample`] builds the EgoActing sample for the newest frame
/// without touching the disk: frames are resized and JPEG-encoded on first use
/// at each resolution and kept, so a step normally encodes one new 480p frame
/// and at most one 240p one. Cloning the memory shares pixels and encodings.
///
/// ```
/// use ego_context::EpisodeMemory;
/// use image::RgbImage;
/// let mut m = EpisodeMemory::new("Walk to the door");
/// m.push_frame(0.0, RgbImage::new(640, 480)).unwrap();
/// m.record_action_text("Move forward 0.50 meters").unwrap();
/// m.push_frame(1.5, RgbImage::new(640, 480)).unwrap();
/// let s = m.sample().unwrap();
/// assert_eq!(s.recent.len(), 2);
/// assert_eq!(s.recent[0].actions.as_deref(), Some("Move forward 0.50 meters"));
/// assert_eq!(s.recent[1].actions, None);
/// ```
#[derive(Debug, Clone)]
pub struct EpisodeMemory {
    instruction: String,
    frames: Vec<StoredFrame>,
    options: ImageOptions,
}

impl EpisodeMemory {
    /// An empty episode with the paper's image options.
    pub fn new(instruction: impl Into<String>) -> Self {
        Self::with_options(instruction, ImageOptions::default())
    }

    /// An empty episode with the given image options.
    pub fn with_options(instruction: impl Into<String>, options: ImageOptions) -> Self {
        Self {
            instruction: instruction.into(),
            frames: Vec::new(),
            options,
        }
    }

    /// The instruction.
    pub fn instruction(&self) -> &str {
        &self.instruction
    }

    /// The image options.
    pub fn options(&self) -> &ImageOptions {
        &self.options
    }

    /// Number of frames so far.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether no frame was recorded yet.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Records a new camera frame taken at `t` seconds; returns its index.
    pub fn push_frame(&mut self, t: f64, image: impl Into<Arc<RgbImage>>) -> Result<usize> {
        let pixels = image.into();
        let (w, h) = pixels.dimensions();
        if w == 0 || h == 0 {
            return Err(Error::InvalidFrame(format!(
                "frame {} is {w}x{h}",
                self.frames.len()
            )));
        }
        if let Some(why) = crate::pixels::aspect_refusal(w, h) {
            return Err(Error::InvalidFrame(format!(
                "frame {}: {why}",
                self.frames.len()
            )));
        }
        if u64::from(w) * u64::from(h) > self.options.max_pixels {
            let origin = format!("frame {}", self.frames.len());
            return Err(Error::ImageTooLarge {
                width: w,
                height: h,
                limit: self.options.max_pixels,
                origin,
            });
        }
        self.check_time(t)?;
        self.frames.push(StoredFrame {
            t,
            pixels: Some(pixels),
            actions: None,
            history: OnceLock::new(),
            recent: OnceLock::new(),
        });
        Ok(self.frames.len() - 1)
    }

    /// Records a frame taken at `t` seconds by its history image alone: the JPEG
    /// [`EpisodeMemory::compact`] would keep of it ([`history_image`] makes it from the
    /// camera's bytes). A client reopening a lost session sends the frames older than
    /// the recent window this way; such a frame can never be a recent one, so a sample
    /// that would show it at the recent resolution is an error. Returns its index.
    pub fn push_history_frame(&mut self, t: f64, jpeg: EncodedImage) -> Result<usize> {
        let (w, h) = (jpeg.width(), jpeg.height());
        let height = self.options.history_height;
        if h != height || target_size(w, h, height) != (w, h) {
            return Err(Error::InvalidFrame(format!(
                "frame {} is a {w}x{h} history image; one is {height} pixels high and an even \
                 number of pixels wide",
                self.frames.len()
            )));
        }
        self.check_time(t)?;
        self.frames.push(StoredFrame {
            t,
            pixels: None,
            actions: None,
            history: OnceLock::from(Arc::new(jpeg)),
            recent: OnceLock::new(),
        });
        Ok(self.frames.len() - 1)
    }

    /// A new frame's time must be finite and no older than the previous frame's.
    fn check_time(&self, t: f64) -> Result<()> {
        if !t.is_finite() {
            return Err(Error::InvalidFrame(format!(
                "frame {} has time {t}",
                self.frames.len()
            )));
        }
        if let Some(prev) = self.frames.last()
            && t < prev.t
        {
            return Err(Error::InvalidFrame(format!(
                "frame {} at {t} s is older than the previous one at {} s",
                self.frames.len(),
                prev.t
            )));
        }
        Ok(())
    }

    /// Records the actions taken after the newest frame, as canonical text.
    pub fn record_actions(&mut self, actions: &[Action]) -> Result<()> {
        self.record_action_text(ego_action::print(actions))
    }

    /// Records action text taken after the newest frame (replacing any before).
    pub fn record_action_text(&mut self, text: impl Into<String>) -> Result<()> {
        let last = self.frames.last_mut().ok_or(Error::NoFrames)?;
        last.actions = Some(text.into());
        Ok(())
    }

    /// The time of frame `i`, seconds.
    pub fn time(&self, i: usize) -> Option<f64> {
        self.frames.get(i).map(|f| f.t)
    }

    /// The pixels of frame `i` (`None` after [`EpisodeMemory::compact`] dropped them).
    pub fn pixels(&self, i: usize) -> Option<&Arc<RgbImage>> {
        self.frames.get(i).and_then(|f| f.pixels.as_ref())
    }

    /// The actions recorded after frame `i`.
    pub fn actions(&self, i: usize) -> Option<&str> {
        self.frames.get(i).and_then(|f| f.actions.as_deref())
    }

    /// Which frames the next sample shows.
    pub fn selection(&self) -> Selection {
        select_frames(self.frames.len())
    }

    /// The EgoActing sample for the newest frame, with in-memory JPEGs at
    /// their slots' resolutions. Encodes only frames not encoded before.
    pub fn sample(&self) -> Result<Sample> {
        if self.frames.is_empty() {
            return Err(Error::NoFrames);
        }
        let sel = self.selection();
        self.encode_missing(&sel)?;
        let history = (sel.history.iter())
            .map(|&i| {
                let f = &self.frames[i];
                let image = self.encoded(
                    i,
                    &f.history,
                    f.pixels.as_ref(),
                    self.options.history_height,
                )?;
                Ok(HistoryEntry {
                    image: ImageRef::Jpeg(image),
                    t: f.t,
                })
            })
            .collect::<Result<_>>()?;
        let last = sel.recent.last().copied();
        let recent = (sel.recent.iter())
            .map(|&i| {
                let f = &self.frames[i];
                let image =
                    self.encoded(i, &f.recent, f.pixels.as_ref(), self.options.recent_height)?;
                let actions = if Some(i) == last {
                    None
                } else {
                    f.actions.clone()
                };
                Ok(RecentEntry {
                    image: ImageRef::Jpeg(image),
                    t: f.t,
                    actions,
                })
            })
            .collect::<Result<_>>()?;
        Sample::new(self.instruction.clone(), history, recent)
    }

    /// Encodes the selected frames that are not cached yet, in parallel
    /// (a cold start encodes 13 frames; a steady step one or two).
    fn encode_missing(&self, sel: &Selection) -> Result<()> {
        let f = &self.frames;
        let o = &self.options;
        let history = sel
            .history
            .iter()
            .map(|&i| (i, &f[i].history, f[i].pixels.as_ref(), o.history_height));
        let recent = sel
            .recent
            .iter()
            .map(|&i| (i, &f[i].recent, f[i].pixels.as_ref(), o.recent_height));
        let missing: Vec<_> = history
            .chain(recent)
            .filter(|(_, slot, _, _)| slot.get().is_none())
            .collect();
        if missing.len() < 2 {
            return Ok(());
        }
        missing
            .into_par_iter()
            .try_for_each(|(i, slot, pixels, height)| {
                self.encoded(i, slot, pixels, height).map(drop)
            })
    }

    fn encoded(
        &self,
        index: usize,
        slot: &OnceLock<Arc<EncodedImage>>,
        pixels: Option<&Arc<RgbImage>>,
        height: u32,
    ) -> Result<Arc<EncodedImage>> {
        if let Some(e) = slot.get() {
            return Ok(Arc::clone(e));
        }
        let pixels = pixels.ok_or_else(|| {
            Error::InvalidFrame(format!(
                "frame {index} holds no pixels (compacted, or sent as a history image), yet \
                 the selection shows it at {height}p"
            ))
        })?;
        let e = Arc::new(scale_and_encode(pixels, height, self.options.jpeg_quality)?);
        // Another thread may have won the race; either encoding is the same frame.
        Ok(Arc::clone(slot.get_or_init(|| e)))
    }

    /// Frees what no sample of this episode can show again, so memory grows by one
    /// history JPEG per frame instead of one full frame: a frame older than the recent
    /// window keeps only its history-resolution JPEG (encoded now if it was never
    /// shown), and a frame the selection rule can never pick again (after frame 0 and
    /// before the pool's second pick, which only moves forward) keeps only its time and
    /// actions. Samples are the same with or without it. Returns the bytes freed.
    pub fn compact(&mut self) -> Result<usize> {
        let n = self.frames.len();
        // The current sample's recent window starts at n - 3; later ones start later.
        let older = n.saturating_sub(RECENT_LEN);
        let pool = older;
        let unpickable = if pool > HISTORY_LEN {
            1..first_history_pick_after_zero(pool)
        } else {
            0..0
        };
        let (height, quality) = (self.options.history_height, self.options.jpeg_quality);
        let mut freed = 0;
        for (i, f) in self.frames[..older].iter_mut().enumerate() {
            if unpickable.contains(&i) {
                freed += f.pixels.take().map_or(0, |p| p.as_raw().len());
                freed += take_jpeg(&mut f.history) + take_jpeg(&mut f.recent);
                continue;
            }
            if let Some(p) = f.pixels.take() {
                if f.history.get().is_none() {
                    let e = Arc::new(scale_and_encode(&p, height, quality)?);
                    let _ = f.history.set(e);
                }
                freed += p.as_raw().len();
            }
            freed += take_jpeg(&mut f.recent);
        }
        Ok(freed)
    }

    /// Bytes of pixels and JPEGs the memory holds.
    pub fn bytes_held(&self) -> usize {
        self.frames
            .iter()
            .map(|f| {
                f.pixels.as_ref().map_or(0, |p| p.as_raw().len())
                    + f.history.get().map_or(0, |e| e.jpeg().len())
                    + f.recent.get().map_or(0, |e| e.jpeg().len())
            })
            .sum()
    }

    /// Frames that still hold their pixels.
    pub fn frames_with_pixels(&self) -> usize {
        self.frames.iter().filter(|f| f.pixels.is_some()).count()
    }

    /// How many (frame, resolution) encodings the cache holds.
    pub fn cached_encodings(&self) -> usize {
        self.frames
            .iter()
            .map(|f| usize::from(f.history.get().is_some()) + usize::from(f.recent.get().is_some()))
            .sum()
    }
}

/// The history pool's second pick (`k = 1`) for a pool of `m > 10` frames; it never
/// decreases as the pool grows, so frames between 0 and it are never picked again.
fn first_history_pick_after_zero(m: usize) -> usize {
    select_frames(m + RECENT_LEN).history[1]
}

/// The history image a server's [`EpisodeMemory`] keeps of a camera frame sent as
/// `bytes` (JPEG or PNG), byte for byte: decoded, scaled to `options.history_height`
/// and encoded as [`EpisodeMemory::compact`] does. What a session client keeps of a
/// frame older than the recent window, about 10 kB at 240p instead of the frame.
pub fn history_image(bytes: &[u8], options: &ImageOptions) -> Result<EncodedImage> {
    let pixels = decode_image(bytes, options.max_pixels, "a kept frame")?;
    scale_and_encode(&pixels, options.history_height, options.jpeg_quality)
}

fn take_jpeg(slot: &mut OnceLock<Arc<EncodedImage>>) -> usize {
    slot.take().map_or(0, |e| e.jpeg().len())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(i: u32) -> RgbImage {
        RgbImage::from_fn(64, 48, |x, y| {
            image::Rgb([(x * 4) as u8, (y * 5) as u8, (i * 7) as u8])
        })
    }

    #[test]
    fn empty_memory_has_no_sample() {
        let m = EpisodeMemory::new("x");
        assert!(matches!(m.sample(), Err(Error::NoFrames)));
        assert!(matches!(
            EpisodeMemory::new("x").record_action_text("a"),
            Err(Error::NoFrames)
        ));
    }

    #[test]
    fn each_frame_is_encoded_once_per_resolution() {
        let opts = ImageOptions {
            history_height: 24,
            recent_height: 48,
            ..ImageOptions::default()
        };
        let mut m = EpisodeMemory::with_options("walk", opts);
        let mut expected_unique = std::collections::HashSet::new();
        for i in 0..60 {
            m.push_frame(f64::from(i) * 0.5, frame(i)).unwrap();
            let s = m.sample().unwrap();
            m.record_action_text(format!("Turn left {i}.0 degrees"))
                .unwrap();
            let sel = m.selection();
            for &h in &sel.history {
                expected_unique.insert((h, 24));
            }
            for &r in &sel.recent {
                expected_unique.insert((r, 48));
            }
            assert_eq!(s.history.len(), sel.history.len());
            // sizes follow the slot
            for h in &s.history {
                let ImageRef::Jpeg(e) = &h.image else {
                    panic!()
                };
                assert_eq!((e.width(), e.height()), (32, 24));
            }
            for r in &s.recent {
                let ImageRef::Jpeg(e) = &r.image else {
                    panic!()
                };
                assert_eq!((e.width(), e.height()), (64, 48));
            }
        }
        // the cache holds exactly the (frame, resolution) pairs ever shown
        assert_eq!(m.cached_encodings(), expected_unique.len());
        // a second sample at the same step encodes nothing new and shares the bytes
        let a = m.sample().unwrap();
        let b = m.sample().unwrap();
        let (ImageRef::Jpeg(x), ImageRef::Jpeg(y)) = (&a.recent[0].image, &b.recent[0].image)
        else {
            panic!()
        };
        assert!(Arc::ptr_eq(x, y));
        assert_eq!(m.cached_encodings(), expected_unique.len());
    }

    fn jpegs(s: &Sample) -> Vec<Vec<u8>> {
        let history = s.history.iter().map(|h| &h.image);
        let recent = s.recent.iter().map(|r| &r.image);
        history
            .chain(recent)
            .map(|i| match i {
                ImageRef::Jpeg(e) => e.jpeg().to_vec(),
                other => panic!("{other:?}"),
            })
            .collect()
    }

    #[test]
    fn compaction_keeps_every_sample_and_bounds_memory() {
        let opts = ImageOptions {
            history_height: 24,
            recent_height: 48,
            ..ImageOptions::default()
        };
        let mut whole = EpisodeMemory::with_options("walk", opts.clone());
        let mut compact = EpisodeMemory::with_options("walk", opts);
        let mut freed = 0;
        for i in 0..200 {
            for m in [&mut whole, &mut compact] {
                m.push_frame(f64::from(i), frame(i)).unwrap();
            }
            let (a, b) = (whole.sample().unwrap(), compact.sample().unwrap());
            assert_eq!(jpegs(&a), jpegs(&b), "step {i}");
            assert_eq!(a.recent.len(), b.recent.len());
            for m in [&mut whole, &mut compact] {
                m.record_action_text(format!("Turn left {i}.0 degrees"))
                    .unwrap();
            }
            freed += compact.compact().unwrap();
            // A second sample at the same step still works after compaction.
            assert_eq!(jpegs(&compact.sample().unwrap()), jpegs(&a));
        }
        assert!(freed > 0);
        assert_eq!(
            compact.frames_with_pixels(),
            3,
            "only the recent window keeps pixels"
        );
        assert!(whole.frames_with_pixels() == 200);
        // Frames 1..pick₁ are gone entirely: fewer history JPEGs than frames.
        let held_jpegs = compact.cached_encodings();
        assert!(held_jpegs < 200, "{held_jpegs}");
        assert!(compact.bytes_held() * 10 < whole.bytes_held());
        assert_eq!(compact.actions(5), whole.actions(5));
        assert_eq!(compact.time(5), Some(5.0));
    }

    /// Frame `i` as a camera would send it: even ones PNG, odd ones JPEG.
    fn camera_bytes(i: u32) -> Vec<u8> {
        let format = if i.is_multiple_of(2) {
            image::ImageFormat::Png
        } else {
            image::ImageFormat::Jpeg
        };
        let mut out = std::io::Cursor::new(Vec::new());
        frame(i).write_to(&mut out, format).unwrap();
        out.into_inner()
    }

    #[test]
    fn a_memory_reopened_from_history_images_gives_the_same_samples() {
        let opts = ImageOptions {
            history_height: 24,
            recent_height: 48,
            ..ImageOptions::default()
        };
        let decoded = |i: u32| decode_image(&camera_bytes(i), opts.max_pixels, "test").unwrap();
        let action = |i: u32| format!("Turn left {i}.0 degrees");
        let mut original = EpisodeMemory::with_options("walk", opts.clone());
        for i in 0..20 {
            original.push_frame(f64::from(i), decoded(i)).unwrap();
            original.record_action_text(action(i)).unwrap();
            original.compact().unwrap();
        }
        // What a client that kept only history images of the older frames sends.
        let mut reopened = EpisodeMemory::with_options("walk", opts.clone());
        for i in 0..20 {
            let t = f64::from(i);
            if i < 18 {
                let jpeg = history_image(&camera_bytes(i), &opts).unwrap();
                reopened.push_history_frame(t, jpeg).unwrap();
            } else {
                reopened.push_frame(t, decoded(i)).unwrap();
            }
            reopened.record_action_text(action(i)).unwrap();
        }
        assert_eq!(reopened.frames_with_pixels(), 2);
        for i in 20..60 {
            for m in [&mut original, &mut reopened] {
                m.push_frame(f64::from(i), decoded(i)).unwrap();
            }
            let (a, b) = (original.sample().unwrap(), reopened.sample().unwrap());
            assert_eq!(jpegs(&a), jpegs(&b), "step {i}");
            for m in [&mut original, &mut reopened] {
                m.record_action_text(action(i)).unwrap();
                m.compact().unwrap();
            }
        }
    }

    #[test]
    fn a_history_image_is_never_a_recent_frame_and_must_have_the_history_size() {
        let opts = ImageOptions {
            history_height: 24,
            recent_height: 48,
            ..ImageOptions::default()
        };
        let mut m = EpisodeMemory::with_options("walk", opts.clone());
        let jpeg = history_image(&camera_bytes(0), &opts).unwrap();
        assert_eq!((jpeg.width(), jpeg.height()), (32, 24));
        m.push_history_frame(0.0, jpeg).unwrap();
        let e = m.sample().unwrap_err().to_string();
        assert!(e.contains("frame 0") && e.contains("48p"), "{e}");
        // The recent resolution, an odd width, or a time going back: refused by name.
        let recent = scale_and_encode(&frame(1), 48, 90).unwrap();
        let e = m.push_history_frame(1.0, recent).unwrap_err().to_string();
        assert!(e.contains("frame 1 is a 64x48 history image"), "{e}");
        let mut odd = std::io::Cursor::new(Vec::new());
        RgbImage::new(31, 24)
            .write_to(&mut odd, image::ImageFormat::Jpeg)
            .unwrap();
        let odd = EncodedImage::from_jpeg(odd.into_inner()).unwrap();
        let e = m.push_history_frame(1.0, odd).unwrap_err().to_string();
        assert!(e.contains("31x24"), "{e}");
        let ok = history_image(&camera_bytes(1), &opts).unwrap();
        let e = m.push_history_frame(-1.0, ok).unwrap_err().to_string();
        assert!(e.contains("older than the previous one"), "{e}");
        assert_eq!(m.len(), 1);
    }

    #[test]
    fn sample_actions_follow_frames_and_last_is_null() {
        let mut m = EpisodeMemory::new("x");
        for i in 0..5 {
            m.push_frame(f64::from(i), frame(i)).unwrap();
            m.record_action_text(format!("a{i}")).unwrap();
        }
        let s = m.sample().unwrap();
        assert_eq!(
            s.history.iter().map(|h| h.t).collect::<Vec<_>>(),
            [0.0, 1.0]
        );
        let acts: Vec<_> = s.recent.iter().map(|r| r.actions.clone()).collect();
        assert_eq!(acts, [Some("a2".into()), Some("a3".into()), None]);
    }

    #[test]
    fn rejects_bad_frames() {
        let mut m = EpisodeMemory::new("x");
        assert!(m.push_frame(0.0, RgbImage::new(0, 10)).is_err());
        assert!(m.push_frame(f64::NAN, frame(0)).is_err());
        m.push_frame(2.0, frame(0)).unwrap();
        assert!(
            m.push_frame(1.0, frame(1))
                .unwrap_err()
                .to_string()
                .contains("older")
        );
        let mut small = EpisodeMemory::with_options(
            "x",
            ImageOptions {
                max_pixels: 100,
                ..ImageOptions::default()
            },
        );
        assert!(matches!(
            small.push_frame(0.0, frame(0)),
            Err(Error::ImageTooLarge { .. })
        ));
    }
}
