//! A local V4L2 camera (feature `v4l2`): the head's RGB camera seen as a UVC
//! device, YUYV or MJPG, captured on its own thread.

use std::sync::Arc;

use ego_runtime::{Camera, Frame};
use v4l::buffer::Type;
use v4l::io::traits::CaptureStream;
use v4l::prelude::*;
use v4l::video::Capture;

use crate::camera::{FrameStore, yuyv_to_rgb};
use crate::error::{Error, Result};
use ego_runtime::Clock;

/// Frames from `/dev/videoN`.
pub struct V4l2Camera {
    store: FrameStore,
}

impl V4l2Camera {
    /// Opens `path`, asks for `width`×`height` YUYV (keeping MJPG if the
    /// device insists on it) and captures on a background thread.
    pub fn open(
        path: &str,
        width: u32,
        height: u32,
        clock: Arc<dyn Clock>,
        max_age_s: f64,
    ) -> Result<V4l2Camera> {
        let io = |what: &'static str| {
            let path = path.to_string();
            move |source| Error::Io { what, path, source }
        };
        let dev = Device::with_path(path).map_err(io("opening the V4L2 device"))?;
        let mut fmt = dev.format().map_err(io("reading the V4L2 format"))?;
        fmt.width = width;
        fmt.height = height;
        fmt.fourcc = v4l::FourCC::new(b"YUYV");
        let fmt = dev
            .set_format(&fmt)
            .map_err(io("setting the V4L2 format"))?;
        let fourcc = fmt.fourcc;
        if fourcc != v4l::FourCC::new(b"YUYV") && fourcc != v4l::FourCC::new(b"MJPG") {
            return Err(Error::Camera {
                endpoint: path.into(),
                message: format!("format {fourcc} is neither YUYV nor MJPG"),
            });
        }
        let store = FrameStore::new(path, clock, max_age_s, 5.0);
        let shared = store.clone();
        std::thread::spawn(move || {
            let mut stream = match MmapStream::with_buffers(&dev, Type::VideoCapture, 4) {
                Ok(s) => s,
                Err(e) => return shared.set_error(format!("stream: {e}")),
            };
            loop {
                let (buf, meta) = match stream.next() {
                    Ok(x) => x,
                    Err(e) => return shared.set_error(format!("capture: {e}")),
                };
                let t = shared.now();
                let mjpeg = fourcc == v4l::FourCC::new(b"MJPG");
                let img = if mjpeg {
                    image::load_from_memory_with_format(buf, image::ImageFormat::Jpeg)
                        .ok()
                        .map(|i| i.to_rgb8())
                } else {
                    yuyv_to_rgb(buf, fmt.width, fmt.height)
                };
                let jpeg = mjpeg.then(|| std::sync::Arc::<[u8]>::from(buf));
                match img {
                    Some(i) => shared.publish(Some(u64::from(meta.sequence)), t, i, jpeg),
                    None => shared.set_error("undecodable frame".into()),
                }
            }
        });
        Ok(V4l2Camera { store })
    }
}

impl Camera for V4l2Camera {
    fn capture(&mut self) -> ego_runtime::Result<Frame> {
        self.store.capture()
    }
}
