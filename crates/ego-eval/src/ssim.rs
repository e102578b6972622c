//! Structural similarity (Wang et al. 2004) as DESIGN.md "Metrics" defines the
//! final view similarity: an 11×11 Gaussian window with sigma 1.5, on
//! luminance, K1 = 0.01, K2 = 0.03, L = 255, population (co)variances, and the
//! mean SSIM over the positions where the window fits inside the image
//! (the "valid" region; equal to scikit-image's `structural_similarity` with
//! `gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
//! data_range=255`, which crops the same border).

use image::RgbImage;

const RADIUS: usize = 5;
const SIGMA: f64 = 1.5;
const C1: f64 = (0.01 * 255.0) * (0.01 * 255.0);
const C2: f64 = (0.03 * 255.0) * (0.03 * 255.0);

/// Rec. 601 luma of an RGB image, row-major, as f64 in 0..=255.
pub fn luminance(img: &RgbImage) -> Vec<f64> {
    img.pixels()
        .map(|p| 0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2]))
        .collect()
}

fn kernel() -> [f64; 2 * RADIUS + 1] {
    let mut k = [0.0; 2 * RADIUS + 1];
    for (i, v) in k.iter_mut().enumerate() {
        let x = i as f64 - RADIUS as f64;
        *v = (-x * x / (2.0 * SIGMA * SIGMA)).exp();
    }
    let sum: f64 = k.iter().sum();
    for v in &mut k {
        *v /= sum;
    }
    k
}

/// Separable Gaussian filter over the valid region: output is
/// (w − 10) × (h − 10).
fn blur_valid(src: &[f64], w: usize, h: usize, k: &[f64]) -> Vec<f64> {
    let n = k.len();
    let (ow, oh) = (w - n + 1, h - n + 1);
    let mut tmp = vec![0.0; ow * h];
    for y in 0..h {
        let row = &src[y * w..(y + 1) * w];
        for x in 0..ow {
            tmp[y * ow + x] = row[x..x + n].iter().zip(k).map(|(a, b)| a * b).sum();
        }
    }
    let mut out = vec![0.0; ow * oh];
    for y in 0..oh {
        for x in 0..ow {
            out[y * ow + x] = (0..n).map(|i| tmp[(y + i) * ow + x] * k[i]).sum();
        }
    }
    out
}

/// Mean SSIM of two luminance images of `w`×`h`. Returns `None` when the sizes
/// differ from `w * h` or the image is smaller than the 11×11 window.
pub fn ssim(a: &[f64], b: &[f64], w: usize, h: usize) -> Option<f64> {
    let n = 2 * RADIUS + 1;
    if a.len() != w * h || b.len() != w * h || w < n || h < n {
        return None;
    }
    let k = kernel();
    let mu_a = blur_valid(a, w, h, &k);
    let mu_b = blur_valid(b, w, h, &k);
    let sq = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| p * q).collect::<Vec<f64>>();
    let aa = blur_valid(&sq(a, a), w, h, &k);
    let bb = blur_valid(&sq(b, b), w, h, &k);
    let ab = blur_valid(&sq(a, b), w, h, &k);
    let mut total = 0.0;
    for i in 0..mu_a.len() {
        let (ma, mb) = (mu_a[i], mu_b[i]);
        let va = aa[i] - ma * ma;
        let vb = bb[i] - mb * mb;
        let cov = ab[i] - ma * mb;
        total +=
            ((2.0 * ma * mb + C1) * (2.0 * cov + C2)) / ((ma * ma + mb * mb + C1) * (va + vb + C2));
    }
    Some(total / mu_a.len() as f64)
}

/// Mean SSIM of two RGB images on their luminance; `None` if their sizes
/// differ or they are smaller than the window.
pub fn ssim_rgb(a: &RgbImage, b: &RgbImage) -> Option<f64> {
    if a.dimensions() != b.dimensions() {
        return None;
    }
    let (w, h) = a.dimensions();
    ssim(&luminance(a), &luminance(b), w as usize, h as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_images_score_one() {
        let img = RgbImage::from_fn(32, 24, |x, y| {
            image::Rgb([(x * 7) as u8, (y * 9) as u8, 40])
        });
        assert!((ssim_rgb(&img, &img).unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn size_mismatch_and_tiny_images_are_none() {
        let a = RgbImage::new(20, 20);
        let b = RgbImage::new(20, 21);
        assert!(ssim_rgb(&a, &b).is_none());
        let t = RgbImage::new(10, 30);
        assert!(ssim_rgb(&t, &t).is_none());
    }

    #[test]
    fn constant_images_follow_the_formula() {
        // Flat images: variances and covariance vanish, so SSIM is the
        // luminance term (2·a·b + C1) / (a² + b² + C1).
        let a = vec![100.0; 16 * 16];
        let b = vec![150.0; 16 * 16];
        let want = (2.0 * 100.0 * 150.0 + C1) / (100.0f64.powi(2) + 150.0f64.powi(2) + C1);
        assert!((ssim(&a, &b, 16, 16).unwrap() - want).abs() < 1e-12);
    }
}
