//! The head camera from the G1 image server: a ZMQ SUB socket receiving one
//! JPEG per message, optionally prefixed by an f64 timestamp and a u32 frame
//! id (little-endian). Frames are stamped on the driver's clock when they
//! arrive; a camera with no fresh frame fails, which stops the agent loop.

use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use ego_runtime::{Camera, Frame};
use zeromq::{Socket, SocketRecv};

use crate::error::{Error, Result};
use ego_runtime::Clock;

/// A message of the image server, split.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ImageMessage<'a> {
    /// The sender's timestamp, seconds on its clock, if sent.
    pub sender_t: Option<f64>,
    /// The sender's frame id, if sent.
    pub frame_id: Option<u32>,
    /// The JPEG bytes.
    pub jpeg: &'a [u8],
}

const SOI: [u8; 2] = [0xFF, 0xD8];

/// Splits a message: a bare JPEG, or 8 bytes f64 + 4 bytes u32 + JPEG.
pub(crate) fn parse_image_message(bytes: &[u8]) -> Result<ImageMessage<'_>> {
    if bytes.starts_with(&SOI) {
        return Ok(ImageMessage {
            sender_t: None,
            frame_id: None,
            jpeg: bytes,
        });
    }
    if bytes.len() > 12 && bytes[12..].starts_with(&SOI) {
        let mut t = [0u8; 8];
        t.copy_from_slice(&bytes[..8]);
        let mut id = [0u8; 4];
        id.copy_from_slice(&bytes[8..12]);
        return Ok(ImageMessage {
            sender_t: Some(f64::from_le_bytes(t)),
            frame_id: Some(u32::from_le_bytes(id)),
            jpeg: &bytes[12..],
        });
    }
    Err(Error::Camera {
        endpoint: "image message".into(),
        message: format!(
            "{} bytes that are neither a JPEG nor (f64, u32) + JPEG",
            bytes.len()
        ),
    })
}

#[derive(Default)]
struct Latest {
    frame: Option<Frame>,
    error: Option<String>,
    count: u64,
}

/// The newest frame of a source that runs on its own thread, and the stale
/// and first-frame checks every camera here shares.
#[derive(Clone)]
pub(crate) struct FrameStore {
    name: String,
    clock: Arc<dyn Clock>,
    latest: Arc<Mutex<Latest>>,
    max_age_s: f64,
    first_frame_s: f64,
}

impl FrameStore {
    pub(crate) fn new(
        name: &str,
        clock: Arc<dyn Clock>,
        max_age_s: f64,
        first_frame_s: f64,
    ) -> FrameStore {
        FrameStore {
            name: name.into(),
            clock,
            latest: Arc::default(),
            max_age_s,
            first_frame_s,
        }
    }

    pub(crate) fn now(&self) -> f64 {
        self.clock.now()
    }

    /// Stores a frame received at `t` (the source's id when it has one).
    pub(crate) fn publish(
        &self,
        id: Option<u64>,
        t: f64,
        image: image::RgbImage,
        jpeg: Option<Arc<[u8]>>,
    ) {
        let mut l = self.latest.lock().unwrap_or_else(PoisonError::into_inner);
        l.count += 1;
        tracing::trace!(frame = l.count, camera = %self.name, "camera frame");
        l.frame = Some(Frame {
            id: id.unwrap_or(l.count),
            t,
            image: Arc::new(image),
            jpeg,
        });
        l.error = None;
    }

    /// Records why the source has no new frame.
    pub(crate) fn set_error(&self, e: String) {
        self.latest
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .error = Some(e);
    }

    fn received(&self) -> u64 {
        self.latest
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .count
    }

    fn fail(&self, message: String) -> ego_runtime::Error {
        Error::Camera {
            endpoint: self.name.clone(),
            message,
        }
        .into()
    }

    pub(crate) fn capture(&self) -> ego_runtime::Result<Frame> {
        let start = self.clock.now();
        loop {
            let (frame, error) = {
                let l = self.latest.lock().unwrap_or_else(PoisonError::into_inner);
                (l.frame.clone(), l.error.clone())
            };
            let now = self.clock.now();
            match frame {
                Some(f) if now - f.t <= self.max_age_s => return Ok(f),
                Some(f) => {
                    return Err(self.fail(format!(
                        "stale: newest frame {} is {:.3} s old (limit {:.3} s){}",
                        f.id,
                        now - f.t,
                        self.max_age_s,
                        error.map(|e| format!("; {e}")).unwrap_or_default()
                    )));
                }
                None if now - start > self.first_frame_s => {
                    return Err(self.fail(format!(
                        "no frame within {:.1} s{}",
                        self.first_frame_s,
                        error.map(|e| format!(": {e}")).unwrap_or_default()
                    )));
                }
                None => std::thread::sleep(Duration::from_millis(10)),
            }
        }
    }
}

/// Frames from the G1 image server (`tcp://<robot>:5555`).
pub struct ImageServerCamera {
    store: FrameStore,
}

impl ImageServerCamera {
    /// Subscribes to `endpoint` on a background thread. `capture` fails when
    /// the newest frame is older than `max_age_s`; it waits up to
    /// `first_frame_s` for the first one.
    pub fn connect(
        endpoint: &str,
        clock: Arc<dyn Clock>,
        max_age_s: f64,
        first_frame_s: f64,
    ) -> Result<ImageServerCamera> {
        let store = FrameStore::new(endpoint, clock, max_age_s, first_frame_s);
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| Error::Zmq {
                what: "runtime",
                endpoint: endpoint.into(),
                message: e.to_string(),
            })?;
        let (ep, shared) = (endpoint.to_string(), store.clone());
        std::thread::spawn(move || rt.block_on(receive(ep, shared)));
        Ok(ImageServerCamera { store })
    }

    /// Frames received so far.
    pub fn received(&self) -> u64 {
        self.store.received()
    }
}

async fn receive(endpoint: String, store: FrameStore) {
    let mut sock = zeromq::SubSocket::new();
    if let Err(e) = sock.connect(&endpoint).await {
        return store.set_error(format!("connect: {e}"));
    }
    if let Err(e) = sock.subscribe("").await {
        return store.set_error(format!("subscribe: {e}"));
    }
    loop {
        let mut msg = match sock.recv().await {
            Ok(m) => m,
            Err(e) => {
                store.set_error(format!("receive: {e}"));
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        // Only the newest of the messages already here: frames queued while the last was
        // decoded (a slow CPU) are older than their arrival here, and stamping one with
        // the time it is taken out would pass a stale frame as fresh.
        while let Ok(Ok(newer)) = tokio::time::timeout(Duration::ZERO, sock.recv()).await {
            msg = newer;
        }
        let t = store.now();
        let bytes: Vec<u8> = msg
            .into_vec()
            .iter()
            .flat_map(|b| b.iter().copied())
            .collect();
        let decoded = parse_image_message(&bytes).and_then(|m| {
            let img = image::load_from_memory_with_format(m.jpeg, image::ImageFormat::Jpeg)
                .map_err(|e| Error::Camera {
                    endpoint: endpoint.clone(),
                    message: format!("bad JPEG: {e}"),
                })?;
            Ok((m.frame_id, img.to_rgb8(), Arc::<[u8]>::from(m.jpeg)))
        });
        match decoded {
            Ok((id, img, jpeg)) => store.publish(id.map(u64::from), t, img, Some(jpeg)),
            Err(e) => store.set_error(e.to_string()),
        }
    }
}

/// YUYV 4:2:2 (a UVC camera's usual format) to RGB, BT.601 limited range.
#[cfg_attr(not(feature = "v4l2"), allow(dead_code))] // the V4L2 camera's
pub(crate) fn yuyv_to_rgb(yuyv: &[u8], width: u32, height: u32) -> Option<image::RgbImage> {
    let n = (width as usize) * (height as usize);
    if !width.is_multiple_of(2) || yuyv.len() < n * 2 {
        return None;
    }
    let mut rgb = Vec::with_capacity(n * 3);
    let px = |y: u8, u: u8, v: u8| {
        let c = f32::from(y) - 16.0;
        let d = f32::from(u) - 128.0;
        let e = f32::from(v) - 128.0;
        let k = |x: f32| x.round().clamp(0.0, 255.0) as u8;
        [
            k(1.164 * c + 1.596 * e),
            k(1.164 * c - 0.392 * d - 0.813 * e),
            k(1.164 * c + 2.017 * d),
        ]
    };
    for q in yuyv[..n * 2].chunks_exact(4) {
        rgb.extend_from_slice(&px(q[0], q[1], q[3]));
        rgb.extend_from_slice(&px(q[2], q[1], q[3]));
    }
    image::RgbImage::from_raw(width, height, rgb)
}

impl Camera for ImageServerCamera {
    fn capture(&mut self) -> ego_runtime::Result<Frame> {
        self.store.capture()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_with_and_without_the_prefix() {
        let jpeg = [0xFF, 0xD8, 0xFF, 0xE0, 1, 2];
        let m = parse_image_message(&jpeg).unwrap();
        assert_eq!((m.sender_t, m.frame_id, m.jpeg.len()), (None, None, 6));
        let mut p = 12.5f64.to_le_bytes().to_vec();
        p.extend_from_slice(&7u32.to_le_bytes());
        p.extend_from_slice(&jpeg);
        let m = parse_image_message(&p).unwrap();
        assert_eq!(
            (m.sender_t, m.frame_id, m.jpeg),
            (Some(12.5), Some(7), &jpeg[..])
        );
        assert!(parse_image_message(b"not an image").is_err());
        assert!(parse_image_message(&[]).is_err());
    }

    #[test]
    fn yuyv_grey_and_bounds() {
        let img = yuyv_to_rgb(&[126, 128, 126, 128], 2, 1).unwrap();
        assert_eq!(img.get_pixel(0, 0).0, [128, 128, 128]);
        assert!(yuyv_to_rgb(&[0; 3], 2, 1).is_none());
        assert!(yuyv_to_rgb(&[0; 12], 3, 1).is_none());
    }
}
