//! `success_vs_threshold.png`: success rate against the distance threshold,
//! one line per suite (mean of runs).

use image::{Rgb, RgbImage};

use crate::metrics::{SUCCESS_THRESHOLDS, threshold_key};
use crate::raster::{disc, line, text, text_width};
use crate::report::Report;

const COLORS: [Rgb<u8>; 6] = [
    Rgb([31, 119, 180]),
    Rgb([255, 127, 14]),
    Rgb([44, 160, 44]),
    Rgb([214, 39, 40]),
    Rgb([148, 103, 189]),
    Rgb([140, 86, 75]),
];

/// Draws the plot.
pub fn success_plot(report: &Report) -> RgbImage {
    let (w, h) = (760u32, 480u32);
    let (left, right, top, bottom) = (70.0, 190.0, 40.0, 60.0);
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let (pw, ph) = (f64::from(w) - left - right, f64::from(h) - top - bottom);
    let (xmin, xmax) = (0.5, 3.0);
    let to = |d: f64, v: f64| (left + (d - xmin) / (xmax - xmin) * pw, top + (1.0 - v) * ph);
    let grey = Rgb([200, 200, 200]);
    let black = Rgb([0, 0, 0]);
    for k in 0..=5 {
        let v = f64::from(k) / 5.0;
        let (_, y) = to(xmin, v);
        line(&mut img, (left, y), (left + pw, y), 1, grey);
        let label = format!("{}", k * 20);
        text(
            &mut img,
            left as i64 - 8 - text_width(&label, 1),
            y as i64 - 4,
            &label,
            1,
            black,
        );
    }
    for d in SUCCESS_THRESHOLDS {
        let (x, _) = to(d, 0.0);
        line(&mut img, (x, top), (x, top + ph), 1, grey);
        let label = threshold_key(d);
        text(
            &mut img,
            x as i64 - text_width(&label, 1) / 2,
            (top + ph) as i64 + 8,
            &label,
            1,
            black,
        );
    }
    line(&mut img, (left, top), (left, top + ph), 2, black);
    line(&mut img, (left, top + ph), (left + pw, top + ph), 2, black);
    let title = format!("Success rate vs threshold: {}", report.policy);
    text(
        &mut img,
        (f64::from(w) / 2.0) as i64 - text_width(&title, 2) / 2,
        10,
        &title,
        2,
        black,
    );
    let xl = "distance threshold (m)";
    text(
        &mut img,
        (left + pw / 2.0) as i64 - text_width(xl, 1) / 2,
        (top + ph) as i64 + 30,
        xl,
        1,
        black,
    );
    text(&mut img, 8, (top - 16.0) as i64, "success (%)", 1, black);
    for (k, (name, s)) in report.suites.iter().enumerate() {
        let c = COLORS[k % COLORS.len()];
        let pts: Vec<(f64, f64)> = SUCCESS_THRESHOLDS
            .iter()
            .map(|d| {
                to(
                    *d,
                    s.mean
                        .success_at
                        .get(&threshold_key(*d))
                        .copied()
                        .unwrap_or(0.0),
                )
            })
            .collect();
        for p in pts.windows(2) {
            line(&mut img, p[0], p[1], 2, c);
        }
        for p in &pts {
            disc(&mut img, *p, 3.5, c);
        }
        let ly = top + 10.0 + 22.0 * k as f64;
        line(
            &mut img,
            (left + pw + 20.0, ly),
            (left + pw + 45.0, ly),
            3,
            c,
        );
        text(
            &mut img,
            (left + pw + 52.0) as i64,
            ly as i64 - 4,
            name,
            1,
            black,
        );
    }
    img
}
