//! Frame pixels: sizing rule, SIMD resizing, JPEG encoding and guarded decoding.

use std::io::Cursor;
use std::sync::OnceLock;

use base64::Engine as _;
use fast_image_resize::{FilterType, ResizeAlg, ResizeOptions, Resizer};
use image::{ImageFormat, ImageReader, RgbImage};

use crate::error::{Error, Result};

/// How images are sized, encoded and guarded.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageOptions {
    /// Height of history frames, pixels (the paper's 240p).
    pub history_height: u32,
    /// Height of recent frames, pixels (the paper's 480p).
    pub recent_height: u32,
    /// JPEG quality, 1–100 (chroma is always subsampled 4:2:0, as PIL does).
    pub jpeg_quality: u8,
    /// Images whose header announces more pixels than this are rejected
    /// before decoding (a 20000×20000 PNG would need 1.2 GB).
    pub max_pixels: u64,
}

impl Default for ImageOptions {
    fn default() -> Self {
        Self {
            history_height: 240,
            recent_height: 480,
            jpeg_quality: 90,
            max_pixels: 40_000_000,
        }
    }
}

/// The size a `width`×`height` frame takes at `target_height`: the height is
/// `target_height`, the aspect ratio is kept and the width is rounded to the
/// nearest even number (ties upward), at least 2. Integer arithmetic only.
///
/// ```
/// use ego_context::target_size;
/// assert_eq!(target_size(640, 480, 480), (640, 480));
/// assert_eq!(target_size(640, 480, 240), (320, 240));
/// assert_eq!(target_size(1280, 720, 480), (854, 480));
/// assert_eq!(target_size(848, 480, 240), (424, 240));
/// ```
pub fn target_size(width: u32, height: u32, target_height: u32) -> (u32, u32) {
    if height == 0 {
        return (2, target_height);
    }
    // nearest even of w·H/h = 2·round(w·H / 2h) = 2·floor((w·H + h) / 2h)
    let (w, h, th) = (
        u64::from(width),
        u64::from(height),
        u64::from(target_height),
    );
    let half = (w * th + h) / (2 * h);
    (
        (2 * half).clamp(2, u64::from(u32::MAX - 1)) as u32,
        target_height,
    )
}

/// The widest aspect ratio (long side to short side) a frame may have: Qwen3-VL's
/// processor refuses more, and scaled to 480 rows a 40000×1 image would be 19 million
/// pixels wide (28 GB).
pub const MAX_ASPECT_RATIO: u64 = 200;

/// Why a `width`×`height` image is too narrow or too wide to scale, if it is.
pub(crate) fn aspect_refusal(width: u32, height: u32) -> Option<String> {
    let (long, short) = (width.max(height), width.min(height));
    (short > 0 && u64::from(long) > MAX_ASPECT_RATIO * u64::from(short)).then(|| {
        format!(
            "a {width}x{height} image is more than {MAX_ASPECT_RATIO} times as long as it is wide"
        )
    })
}

/// A JPEG at its final size, shared by `Arc` between samples and renderings.
/// Its base64 `data:` URL is computed once, on first use.
#[derive(Debug)]
pub struct EncodedImage {
    jpeg: Vec<u8>,
    width: u32,
    height: u32,
    data_url: OnceLock<String>,
}

impl EncodedImage {
    /// Wraps JPEG bytes, reading the size from their header.
    pub fn from_jpeg(jpeg: Vec<u8>) -> Result<Self> {
        let origin = "in-memory JPEG";
        let (format, width, height) = probe(&jpeg, origin)?;
        if format != ImageFormat::Jpeg {
            return Err(Error::Decode {
                message: format!("expected JPEG, found {format:?}"),
                origin: origin.into(),
            });
        }
        Ok(Self::new(jpeg, width, height))
    }

    pub(crate) fn new(jpeg: Vec<u8>, width: u32, height: u32) -> Self {
        Self {
            jpeg,
            width,
            height,
            data_url: OnceLock::new(),
        }
    }

    /// The JPEG bytes.
    pub fn jpeg(&self) -> &[u8] {
        &self.jpeg
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// `data:image/jpeg;base64,…`, encoded on first call and kept.
    pub fn data_url(&self) -> &str {
        self.data_url.get_or_init(|| {
            const PREFIX: &str = "data:image/jpeg;base64,";
            let mut s = String::with_capacity(PREFIX.len() + self.jpeg.len().div_ceil(3) * 4);
            s.push_str(PREFIX);
            base64::engine::general_purpose::STANDARD.encode_string(&self.jpeg, &mut s);
            s
        })
    }
}

impl PartialEq for EncodedImage {
    fn eq(&self, other: &Self) -> bool {
        self.width == other.width && self.height == other.height && self.jpeg == other.jpeg
    }
}

/// Scales `image` to `target_height` by the [`target_size`] rule (Catmull-Rom,
/// as PIL's bicubic) and encodes it as JPEG. A frame already at its target
/// size is encoded without resampling.
pub fn scale_and_encode(image: &RgbImage, target_height: u32, quality: u8) -> Result<EncodedImage> {
    let (w, h) = target_size(image.width(), image.height(), target_height);
    let err = |message: String| Error::Encode {
        width: image.width(),
        height: image.height(),
        message,
    };
    if image.width() == 0 || image.height() == 0 || target_height == 0 {
        return Err(err("zero-sized image".into()));
    }
    if let Some(why) = aspect_refusal(image.width(), image.height()) {
        return Err(err(why));
    }
    if (w, h) == image.dimensions() {
        return encode_jpeg(image, quality);
    }
    let mut dst = RgbImage::new(w, h);
    let options = ResizeOptions::new().resize_alg(ResizeAlg::Convolution(FilterType::CatmullRom));
    Resizer::new()
        .resize(image, &mut dst, &options)
        .map_err(|e| err(e.to_string()))?;
    encode_jpeg(&dst, quality)
}

fn encode_jpeg(image: &RgbImage, quality: u8) -> Result<EncodedImage> {
    let (width, height) = image.dimensions();
    let err = |message: String| Error::Encode {
        width,
        height,
        message,
    };
    let (Ok(w16), Ok(h16)) = (u16::try_from(width), u16::try_from(height)) else {
        return Err(err("JPEG is limited to 65535 pixels a side".into()));
    };
    let out = encode_raw(image, w16, h16, quality.clamp(1, 100)).map_err(err)?;
    Ok(EncodedImage::new(out, width, height))
}

/// 4:2:0 with box-averaged chroma at every quality, as libjpeg/PIL write by default.
#[cfg(not(feature = "turbojpeg"))]
fn encode_raw(
    image: &RgbImage,
    w: u16,
    h: u16,
    quality: u8,
) -> std::result::Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(image.as_raw().len() / 8);
    let mut encoder = jpeg_encoder::Encoder::new(&mut out, quality);
    encoder.set_sampling_factor(jpeg_encoder::SamplingFactor::F_2_2);
    encoder.set_chroma_subsampling_method(jpeg_encoder::ChromaSubsamplingMethod::Average);
    encoder
        .encode(image.as_raw(), w, h, jpeg_encoder::ColorType::Rgb)
        .map_err(|e| e.to_string())?;
    Ok(out)
}

/// libjpeg-turbo, 4:2:0 (its default downsampling is the box average).
#[cfg(feature = "turbojpeg")]
fn encode_raw(
    image: &RgbImage,
    w: u16,
    h: u16,
    quality: u8,
) -> std::result::Result<Vec<u8>, String> {
    thread_local! {
        static COMPRESSOR: std::cell::RefCell<Option<turbojpeg::Compressor>> = const { std::cell::RefCell::new(None) };
    }
    let (w, h) = (usize::from(w), usize::from(h));
    let img = turbojpeg::Image {
        pixels: image.as_raw().as_slice(),
        width: w,
        pitch: w * 3,
        height: h,
        format: turbojpeg::PixelFormat::RGB,
    };
    COMPRESSOR.with(|cell| {
        let mut slot = cell.borrow_mut();
        let c = match &mut *slot {
            Some(c) => c,
            None => slot.insert(turbojpeg::Compressor::new().map_err(|e| e.to_string())?),
        };
        c.set_quality(i32::from(quality));
        c.set_subsamp(turbojpeg::Subsamp::Sub2x2);
        c.compress_to_vec(img).map_err(|e| e.to_string())
    })
}

/// Format and size from the header alone.
fn probe(bytes: &[u8], origin: &str) -> Result<(ImageFormat, u32, u32)> {
    let decode_err = |message: String| Error::Decode {
        message,
        origin: origin.into(),
    };
    let reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| decode_err(e.to_string()))?;
    let Some(format) = reader.format() else {
        return Err(decode_err("unknown image format".into()));
    };
    if format == ImageFormat::Jpeg && !ends_a_jpeg(bytes) {
        // The decoder fills what is missing with grey and says nothing.
        return Err(decode_err(
            "a JPEG cut short: no end-of-image marker (FF D9) at its end".into(),
        ));
    }
    let (w, h) = reader
        .into_dimensions()
        .map_err(|e| decode_err(e.to_string()))?;
    Ok((format, w, h))
}

/// Whether a JPEG's data runs to its end-of-image marker (FF D9): a file cut short (a
/// copy that stopped, a frame lost in transit) has a header that reads and no end, and
/// the decoder would fill the rest with grey. The marker segments are walked from the
/// start by their lengths (an EXIF thumbnail in APP1, with an end marker of its own, is
/// passed over whole), then each scan's data up to its next marker; what follows the end
/// marker (padding, a Motion Photo's video) is not read.
fn ends_a_jpeg(bytes: &[u8]) -> bool {
    let n = bytes.len();
    let mut i = 2; // after SOI
    loop {
        if bytes.get(i) != Some(&0xFF) {
            return false;
        }
        while bytes.get(i) == Some(&0xFF) {
            i += 1; // fill bytes
        }
        let Some(&code) = bytes.get(i) else {
            return false;
        };
        i += 1;
        match code {
            0xD9 => return true,
            // Markers without a length: restarts and TEM.
            0x01 | 0xD0..=0xD7 => continue,
            _ => {}
        }
        let (Some(&hi), Some(&lo)) = (bytes.get(i), bytes.get(i + 1)) else {
            return false;
        };
        let len = usize::from(u16::from_be_bytes([hi, lo]));
        if len < 2 {
            return false;
        }
        i += len;
        if code == 0xDA {
            // A scan's data: up to the first FF that is neither stuffing (FF 00) nor a
            // restart marker (FF D0..D7).
            loop {
                let Some(k) = bytes
                    .get(i..)
                    .and_then(|rest| rest.iter().position(|&b| b == 0xFF))
                else {
                    return false;
                };
                let mut j = i + k + 1;
                while bytes.get(j) == Some(&0xFF) {
                    j += 1;
                }
                match bytes.get(j) {
                    None => return false,
                    Some(0x00 | 0xD0..=0xD7) => i = j + 1,
                    Some(_) => {
                        i = j - 1;
                        break;
                    }
                }
            }
        }
        if i >= n {
            return false;
        }
    }
}

/// Brings encoded image bytes (any format `image` reads) to `target_height`
/// as JPEG. The header is checked against `max_pixels` before any pixel is
/// decoded; a JPEG already at its target size is passed through untouched.
pub(crate) fn prepare_bytes(
    bytes: Vec<u8>,
    target_height: u32,
    options: &ImageOptions,
    origin: &str,
) -> Result<EncodedImage> {
    let (format, width, height) = probe(&bytes, origin)?;
    if u64::from(width) * u64::from(height) > options.max_pixels {
        return Err(Error::ImageTooLarge {
            width,
            height,
            limit: options.max_pixels,
            origin: origin.into(),
        });
    }
    if format == ImageFormat::Jpeg && target_size(width, height, target_height) == (width, height) {
        return Ok(EncodedImage::new(bytes, width, height));
    }
    let rgb = decode_probed(&bytes, format, options.max_pixels, origin)?;
    scale_and_encode(&rgb, target_height, options.jpeg_quality)
}

/// Decodes encoded image bytes (any format `image` reads) to RGB. The header
/// is checked against `max_pixels` before any pixel is decoded, and the
/// decoder may not allocate past that size.
pub fn decode_image(bytes: &[u8], max_pixels: u64, origin: &str) -> Result<RgbImage> {
    let (format, width, height) = probe(bytes, origin)?;
    if u64::from(width) * u64::from(height) > max_pixels {
        return Err(Error::ImageTooLarge {
            width,
            height,
            limit: max_pixels,
            origin: origin.into(),
        });
    }
    if let Some(message) = aspect_refusal(width, height) {
        return Err(Error::Decode {
            message,
            origin: origin.into(),
        });
    }
    decode_probed(bytes, format, max_pixels, origin)
}

/// Decodes an image sent as a `data:<mime>;base64,<payload>` URL, as
/// [`decode_image`] does: the one `data:` URL decoder (samples, `egoactor
/// serve`, `generate --messages`).
pub fn decode_image_url(url: &str, max_pixels: u64, origin: &str) -> Result<RgbImage> {
    let bytes = decode_data_url(url, origin)?;
    decode_image(&bytes, max_pixels, origin)
}

fn decode_probed(
    bytes: &[u8],
    format: ImageFormat,
    max_pixels: u64,
    origin: &str,
) -> Result<RgbImage> {
    let decode_err = |message: String| Error::Decode {
        message,
        origin: origin.into(),
    };
    let mut reader = ImageReader::with_format(Cursor::new(bytes), format);
    let mut limits = image::Limits::default();
    // RGBA16 is the widest decode target of the enabled codecs: 8 bytes a pixel.
    limits.max_alloc = Some(max_pixels.saturating_mul(8).max(1 << 20));
    reader.limits(limits);
    Ok(reader
        .decode()
        .map_err(|e| decode_err(e.to_string()))?
        .into_rgb8())
}

/// Splits `data:<mime>[;base64],<payload>` and decodes the base64 payload.
pub(crate) fn decode_data_url(url: &str, origin: &str) -> Result<Vec<u8>> {
    let err = |message: &str| Error::DataUrl {
        message: message.into(),
        origin: origin.into(),
    };
    let rest = url
        .strip_prefix("data:")
        .ok_or_else(|| err("does not start with `data:`"))?;
    let (header, payload) = rest
        .split_once(',')
        .ok_or_else(|| err("no `,` before the payload"))?;
    if !header.split(';').any(|p| p.eq_ignore_ascii_case("base64")) {
        return Err(err("only base64 payloads are supported"));
    }
    base64::engine::general_purpose::STANDARD
        .decode(payload.trim())
        .map_err(|e| Error::DataUrl {
            message: e.to_string(),
            origin: origin.into(),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(w: u32, h: u32) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([(x % 256) as u8, (y % 256) as u8, ((x + y) % 256) as u8])
        })
    }

    #[test]
    fn regression_an_image_past_200_to_1_is_refused_before_it_is_scaled() {
        // 40000x1 passed the 40 MP limit; at 480 rows it became 19.2 M x 480 (27.6 GB).
        let mut png = std::io::Cursor::new(Vec::new());
        gradient(40_000, 1)
            .write_to(&mut png, image::ImageFormat::Png)
            .unwrap();
        let e = decode_image(png.get_ref(), 40_000_000, "wide.png")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("40000x1") && e.contains("200 times") && e.contains("wide.png"),
            "{e}"
        );
        let e = scale_and_encode(&gradient(1, 201), 480, 90)
            .unwrap_err()
            .to_string();
        assert!(e.contains("200 times"), "{e}");
        // 200:1 exactly still scales: 96000x480 is past JPEG's 65535, 400x2 is not.
        assert_eq!(
            scale_and_encode(&gradient(400, 2), 2, 90).unwrap().width(),
            400
        );
        let mut m = crate::EpisodeMemory::new("walk");
        let e = m.push_frame(0.0, gradient(603, 3)).unwrap_err().to_string();
        assert!(e.contains("frame 0") && e.contains("200 times"), "{e}");
    }

    #[test]
    fn target_sizes_of_common_cameras() {
        assert_eq!(target_size(640, 480, 480), (640, 480));
        assert_eq!(target_size(640, 480, 240), (320, 240));
        assert_eq!(target_size(1280, 720, 480), (854, 480)); // 853.33 → 854
        assert_eq!(target_size(1280, 720, 240), (426, 240)); // 426.67 → 426
        assert_eq!(target_size(848, 480, 480), (848, 480));
        assert_eq!(target_size(848, 480, 240), (424, 240));
        assert_eq!(target_size(1, 1000, 240), (2, 240));
        assert_eq!(target_size(641, 480, 480), (642, 480)); // 641 is odd: nearest even, tie upward
    }

    #[test]
    fn resizes_and_encodes_each_camera_size() {
        for ((w, h), recent, history) in [
            ((640, 480), (640, 480), (320, 240)),
            ((1280, 720), (854, 480), (426, 240)),
            ((848, 480), (848, 480), (424, 240)),
        ] {
            let img = gradient(w, h);
            for (height, want) in [(480, recent), (240, history)] {
                let enc = scale_and_encode(&img, height, 90).unwrap();
                assert_eq!((enc.width(), enc.height()), want);
                let back =
                    image::load_from_memory_with_format(enc.jpeg(), ImageFormat::Jpeg).unwrap();
                assert_eq!((back.width(), back.height()), want, "{w}x{h} at {height}p");
            }
        }
    }

    #[test]
    fn resampling_keeps_content() {
        // a flat grey frame stays grey after resize + JPEG
        let img = RgbImage::from_pixel(1280, 720, image::Rgb([120, 120, 120]));
        let enc = scale_and_encode(&img, 240, 90).unwrap();
        let back = image::load_from_memory(enc.jpeg()).unwrap().into_rgb8();
        assert!(
            back.pixels()
                .all(|p| p.0.iter().all(|&c| (118..=122).contains(&c)))
        );
    }

    #[test]
    fn data_url_round_trip() {
        let enc = scale_and_encode(&gradient(64, 48), 48, 90).unwrap();
        let url = enc.data_url();
        assert!(url.starts_with("data:image/jpeg;base64,/9j/"));
        assert_eq!(decode_data_url(url, "t").unwrap(), enc.jpeg());
        assert!(matches!(
            decode_data_url("data:image/png,abc", "t"),
            Err(Error::DataUrl { .. })
        ));
        assert!(matches!(
            decode_data_url("data:image/png;base64", "t"),
            Err(Error::DataUrl { .. })
        ));
        assert!(matches!(
            decode_data_url("data:;base64,@@@", "t"),
            Err(Error::DataUrl { .. })
        ));
    }

    #[test]
    fn jpeg_at_target_size_passes_through() {
        let enc = scale_and_encode(&gradient(640, 480), 480, 90).unwrap();
        let bytes = enc.jpeg().to_vec();
        let again = prepare_bytes(bytes.clone(), 480, &ImageOptions::default(), "t").unwrap();
        assert_eq!(again.jpeg(), bytes);
        let smaller = prepare_bytes(bytes, 240, &ImageOptions::default(), "t").unwrap();
        assert_eq!((smaller.width(), smaller.height()), (320, 240));
    }

    #[test]
    fn undecodable_bytes_are_an_error() {
        let e = prepare_bytes(
            b"not an image at all".to_vec(),
            240,
            &ImageOptions::default(),
            "x.jpg",
        )
        .unwrap_err();
        assert!(e.to_string().contains("x.jpg"), "{e}");
        // a JPEG header cut short
        let enc = scale_and_encode(&gradient(64, 48), 48, 90).unwrap();
        let cut = enc.jpeg()[..enc.jpeg().len() / 3].to_vec();
        assert!(prepare_bytes(cut, 240, &ImageOptions::default(), "cut.jpg").is_err());
    }

    #[test]
    fn regression_a_jpeg_cut_short_is_refused_not_passed_through_or_filled() {
        // Its header reads 640x480, the recent frames' size, so it was copied as it was.
        let whole = scale_and_encode(&gradient(640, 480), 480, 90).unwrap();
        for keep in [2000, whole.jpeg().len() / 2, whole.jpeg().len() - 1] {
            let cut = whole.jpeg()[..keep].to_vec();
            let e = prepare_bytes(cut.clone(), 480, &ImageOptions::default(), "cut.jpg");
            let e = e.err().unwrap_or_else(|| panic!("{keep} bytes accepted"));
            assert!(
                e.to_string().contains("cut short") && e.to_string().contains("cut.jpg"),
                "{e}"
            );
            // Decoded for any other use, too: the decoder would fill the rest with grey.
            assert!(
                decode_image(&cut, 1 << 24, "cut.jpg").is_err(),
                "{keep} bytes decoded"
            );
        }
        // What follows the end marker is not read: zero padding (some cameras' buffers),
        // or bytes that are not a JPEG at all (a Motion Photo's video).
        for tail in [vec![0u8; 16], b"ftypmp42\xff\xda\x00\x10 no end".to_vec()] {
            let mut longer = whole.jpeg().to_vec();
            longer.extend(&tail);
            let got =
                prepare_bytes(longer.clone(), 480, &ImageOptions::default(), "p.jpg").unwrap();
            assert_eq!(got.jpeg(), longer.as_slice());
        }
        // An EXIF thumbnail's own end marker does not stand for the main image's.
        let thumb = scale_and_encode(&gradient(32, 24), 24, 90).unwrap();
        let mut app1 = b"Exif\0\0".to_vec();
        app1.extend(thumb.jpeg());
        let mut with_thumb = vec![0xFF, 0xD8, 0xFF, 0xE1];
        with_thumb.extend(u16::try_from(app1.len() + 2).unwrap().to_be_bytes());
        with_thumb.extend(&app1);
        with_thumb.extend(&whole.jpeg()[2..]);
        assert!(ends_a_jpeg(&with_thumb));
        let cut = &with_thumb[..with_thumb.len() - whole.jpeg().len() / 2];
        assert!(
            !ends_a_jpeg(cut),
            "a main image cut short behind a whole thumbnail"
        );
    }
}
