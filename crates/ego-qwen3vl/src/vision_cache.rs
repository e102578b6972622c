//! The per-frame vision-feature cache, keyed by the frame's identity and its
//! processed size. An image that arrives encoded (an EgoActing frame's JPEG)
//! is keyed by its bytes and decoded only on a miss, so the frames a step
//! shares with the last one cost neither a decode nor a vision pass.

use std::collections::{HashMap, VecDeque};
use std::hash::{Hash, Hasher};
use std::sync::Arc;

use ego_context::EncodedImage;
use image::RgbImage;

use crate::error::{Error, Result};
use crate::vision::VisionFeatures;

/// An image of a prompt, as it came: decoded pixels or an encoded frame.
#[derive(Debug, Clone)]
pub(crate) enum ImageInput {
    /// Pixels (a chat request's image, decoded when it was read).
    Pixels(Arc<RgbImage>),
    /// A JPEG whose size is known without decoding it.
    Encoded(Arc<EncodedImage>),
}

impl ImageInput {
    /// Width and height, pixels.
    pub(crate) fn dimensions(&self) -> (u32, u32) {
        match self {
            ImageInput::Pixels(img) => img.dimensions(),
            ImageInput::Encoded(e) => (e.width(), e.height()),
        }
    }

    /// The frame's identity: a hash of its JPEG bytes, or of its pixels.
    pub(crate) fn key(&self) -> u64 {
        let mut h = std::hash::DefaultHasher::new();
        match self {
            ImageInput::Pixels(img) => {
                0u8.hash(&mut h);
                img.dimensions().hash(&mut h);
                img.as_raw().hash(&mut h);
            }
            ImageInput::Encoded(e) => {
                1u8.hash(&mut h);
                e.jpeg().hash(&mut h);
            }
        }
        h.finish()
    }

    /// The pixels, decoded now for an encoded frame (image `index` of the prompt).
    pub(crate) fn pixels(&self, index: usize) -> Result<Arc<RgbImage>> {
        match self {
            ImageInput::Pixels(img) => Ok(Arc::clone(img)),
            ImageInput::Encoded(e) => {
                let (w, h) = (e.width(), e.height());
                ego_context::decode_image(e.jpeg(), u64::from(w) * u64::from(h), "frame")
                    .map(Arc::new)
                    .map_err(|err| Error::Image {
                        index,
                        message: err.to_string(),
                    })
            }
        }
    }
}

/// (frame identity, processed width, processed height).
pub(crate) type CacheKey = (u64, u32, u32);

/// A map from frames to their vision features, bounded in frames and in bytes, oldest
/// out first.
pub(crate) struct VisionCache {
    cap: usize,
    max_bytes: u64,
    bytes: u64,
    map: HashMap<CacheKey, (Arc<VisionFeatures>, u64)>,
    order: VecDeque<CacheKey>,
}

/// Bytes the tensors of `v` hold.
fn features_bytes(v: &VisionFeatures) -> u64 {
    std::iter::once(&v.embeds)
        .chain(&v.deepstack)
        .map(|t| (t.elem_count() * t.dtype().size_in_bytes()) as u64)
        .sum()
}

impl VisionCache {
    /// A cache of at most `cap` frames holding at most `max_bytes` of features (either
    /// 0: no cache). One 1280×1280 image's features are about 65 MB for the 4B model in
    /// f32, so a count alone let distinct large images fill many gigabytes.
    pub(crate) fn new(cap: usize, max_bytes: u64) -> VisionCache {
        VisionCache {
            cap,
            max_bytes,
            bytes: 0,
            map: HashMap::new(),
            order: VecDeque::new(),
        }
    }

    pub(crate) fn get(&self, k: &CacheKey) -> Option<Arc<VisionFeatures>> {
        self.map.get(k).map(|(v, _)| Arc::clone(v))
    }

    /// Forgets every frame.
    pub(crate) fn clear(&mut self) {
        self.map.clear();
        self.order.clear();
        self.bytes = 0;
    }

    /// Bytes of features held.
    #[cfg(test)]
    pub(crate) fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Keeps `v` for frame `k`, forgetting the oldest frames past either bound; features
    /// larger than the whole byte bound are not kept.
    pub(crate) fn put(&mut self, k: CacheKey, v: Arc<VisionFeatures>) {
        let size = features_bytes(&v);
        if self.cap == 0 || size > self.max_bytes {
            return;
        }
        match self.map.insert(k, (v, size)) {
            Some((_, old)) => self.bytes -= old,
            None => self.order.push_back(k),
        }
        self.bytes += size;
        while self.order.len() > self.cap || self.bytes > self.max_bytes {
            let Some(old) = self.order.pop_front() else {
                break;
            };
            if let Some((_, freed)) = self.map.remove(&old) {
                self.bytes -= freed;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Features of `tokens` rows of width 4 in f32 (16 bytes a row), with one deepstack.
    fn features(tokens: usize) -> Arc<VisionFeatures> {
        let t = || {
            candle_core::Tensor::zeros(
                (tokens, 4),
                candle_core::DType::F32,
                &candle_core::Device::Cpu,
            )
            .unwrap()
        };
        Arc::new(VisionFeatures {
            embeds: t(),
            deepstack: vec![t()],
        })
    }

    #[test]
    fn the_cache_forgets_the_oldest_frames_past_its_bytes_as_past_its_count() {
        // 32 bytes a token (two tensors of 4 f32); a bound of 1000 bytes.
        let mut c = VisionCache::new(8, 1000);
        for k in 0..3 {
            c.put((k, 1, 1), features(10)); // 320 bytes each
        }
        assert_eq!(c.bytes(), 960);
        c.put((3, 1, 1), features(10));
        assert!(c.get(&(0, 1, 1)).is_none(), "the oldest went");
        assert!(c.get(&(3, 1, 1)).is_some());
        assert_eq!(c.bytes(), 960);
        // Put again: counted once.
        c.put((3, 1, 1), features(10));
        assert_eq!(c.bytes(), 960);
        // Larger than the whole bound: not kept, nothing else lost.
        c.put((9, 1, 1), features(40));
        assert!(c.get(&(9, 1, 1)).is_none());
        assert_eq!(c.bytes(), 960);
        // The count still bounds it.
        let mut c = VisionCache::new(2, 1 << 20);
        for k in 0..5 {
            c.put((k, 1, 1), features(1));
        }
        assert!(c.get(&(2, 1, 1)).is_none() && c.get(&(4, 1, 1)).is_some());
        assert_eq!(c.bytes(), 64);
        c.clear();
        assert_eq!(c.bytes(), 0);
    }

    #[test]
    fn an_encoded_frame_is_keyed_by_its_bytes_and_decodes_to_its_pixels() {
        let img = RgbImage::from_fn(64, 48, |x, y| image::Rgb([x as u8 * 4, y as u8 * 5, 90]));
        let enc = Arc::new(ego_context::scale_and_encode(&img, 48, 90).unwrap());
        let a = ImageInput::Encoded(Arc::clone(&enc));
        let again = Arc::new(ego_context::scale_and_encode(&img, 48, 90).unwrap());
        let b = ImageInput::Encoded(again);
        assert_eq!(a.key(), b.key(), "same bytes, same frame");
        assert_eq!(a.dimensions(), (64, 48));
        let px = a.pixels(0).unwrap();
        assert_eq!(px.dimensions(), (64, 48));
        assert_ne!(
            ImageInput::Pixels(px).key(),
            a.key(),
            "pixels and bytes are other keys"
        );
    }
}
