//! Tiny drawing helpers for the report images: lines, discs, crosses and
//! 8×8 bitmap text (font8x8), on an `RgbImage`.

use font8x8::UnicodeFonts;
use image::{Rgb, RgbImage};

/// Sets a pixel if it is inside the image.
pub fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if x >= 0
        && y >= 0
        && (x as u64) < u64::from(img.width())
        && (y as u64) < u64::from(img.height())
    {
        img.put_pixel(x as u32, y as u32, c);
    }
}

/// A line `thickness` pixels wide (Bresenham with a square brush).
pub fn line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), thickness: i64, c: Rgb<u8>) {
    let (mut x0, mut y0) = (a.0.round() as i64, a.1.round() as i64);
    let (x1, y1) = (b.0.round() as i64, b.1.round() as i64);
    let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
    let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
    let mut err = dx + dy;
    let r = thickness / 2;
    // Bounded by the line's length in pixels.
    for _ in 0..=(dx - dy + 1) {
        for ox in -r..=r {
            for oy in -r..=r {
                put(img, x0 + ox, y0 + oy, c);
            }
        }
        if x0 == x1 && y0 == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x0 += sx;
        }
        if e2 <= dx {
            err += dx;
            y0 += sy;
        }
    }
}

/// A filled disc.
pub fn disc(img: &mut RgbImage, center: (f64, f64), radius: f64, c: Rgb<u8>) {
    let r = radius.ceil() as i64;
    let (cx, cy) = (center.0.round() as i64, center.1.round() as i64);
    for dy in -r..=r {
        for dx in -r..=r {
            if ((dx * dx + dy * dy) as f64) <= radius * radius {
                put(img, cx + dx, cy + dy, c);
            }
        }
    }
}

/// A cross of half-size `r`.
pub fn cross(img: &mut RgbImage, center: (f64, f64), r: f64, c: Rgb<u8>) {
    line(
        img,
        (center.0 - r, center.1 - r),
        (center.0 + r, center.1 + r),
        2,
        c,
    );
    line(
        img,
        (center.0 - r, center.1 + r),
        (center.0 + r, center.1 - r),
        2,
        c,
    );
}

/// Text in the 8×8 font, `scale` pixels per font pixel, top-left at (x, y).
pub fn text(img: &mut RgbImage, x: i64, y: i64, s: &str, scale: i64, c: Rgb<u8>) {
    for (k, ch) in s.chars().enumerate() {
        let Some(glyph) = font8x8::BASIC_FONTS.get(ch) else {
            continue;
        };
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) != 0 {
                    for sy in 0..scale {
                        for sx in 0..scale {
                            put(
                                img,
                                x + (k as i64 * 8 + col) * scale + sx,
                                y + row as i64 * scale + sy,
                                c,
                            );
                        }
                    }
                }
            }
        }
    }
}

/// Width in pixels of `s` in the 8×8 font at `scale`.
pub fn text_width(s: &str, scale: i64) -> i64 {
    s.chars().count() as i64 * 8 * scale
}
