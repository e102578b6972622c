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

/// A bounded map from frames to their vision features, oldest out first.
pub(crate) struct VisionCache {
    cap: usize,
    map: HashMap<CacheKey, Arc<VisionFeatures>>,
    order: VecDeque<CacheKey>,
}

impl VisionCache {
    /// A cache of at most `cap` frames (0: no cache).
    pub(crate) fn new(cap: usize) -> VisionCache {
        VisionCache {
            cap,
            map: HashMap::new(),
            order: VecDeque::new(),
        }
    }

    pub(crate) fn get(&self, k: &CacheKey) -> Option<Arc<VisionFeatures>> {
        self.map.get(k).cloned()
    }

    /// Forgets every frame.
    pub(crate) fn clear(&mut self) {
        self.map.clear();
        self.order.clear();
    }

    pub(crate) fn put(&mut self, k: CacheKey, v: Arc<VisionFeatures>) {
        if self.cap == 0 {
            return;
        }
        if self.map.insert(k, v).is_none() {
            self.order.push_back(k);
        }
        while self.order.len() > self.cap {
            if let Some(old) = self.order.pop_front() {
                self.map.remove(&old);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
