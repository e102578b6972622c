//! The top-down map of an episode: navigable floor, obstacles, people, the
//! path walked, collisions, start and goal.

use ego_sim::{Collision, Episode, GRID_RESOLUTION, NavGrid, PathOptions};
use image::{Rgb, RgbImage};

use crate::raster::{cross, disc, line};

const PX_PER_CELL: f64 = 3.0;

/// Draws the map. North (+y) is up.
pub fn draw_map(episode: &Episode, path: &[[f64; 2]], collisions: &[Collision]) -> RgbImage {
    let body = ego_sim::BodyConfig::default();
    let grid = NavGrid::new(&episode.scene, &body);
    let (nx, ny) = grid.size();
    let standing = PathOptions {
        crouch: false,
        ..PathOptions::GEODESIC
    };
    let (w, h) = (
        (nx as f64 * PX_PER_CELL) as u32,
        (ny as f64 * PX_PER_CELL) as u32,
    );
    let mut img = RgbImage::from_pixel(w.max(1), h.max(1), Rgb([40, 40, 46]));
    let (x0, y0) = grid.center(0, 0);
    let to_px = |x: f64, y: f64| -> (f64, f64) {
        let px = ((x - x0) / GRID_RESOLUTION + 0.5) * PX_PER_CELL;
        let py = f64::from(h) - ((y - y0) / GRID_RESOLUTION + 0.5) * PX_PER_CELL;
        (px, py)
    };
    for j in 0..ny {
        for i in 0..nx {
            let (x, y) = grid.center(i, j);
            let c = if grid.is_free(x, y, &standing) {
                Rgb([236, 232, 222])
            } else if grid.is_free(x, y, &PathOptions::GEODESIC) {
                Rgb([236, 214, 140])
            } else {
                continue;
            };
            let cell = PX_PER_CELL as i64;
            let (px0, py0) = (i as i64 * cell, i64::from(h) - (j as i64 + 1) * cell);
            for dy in 0..cell {
                for dx in 0..cell {
                    crate::raster::put(&mut img, px0 + dx, py0 + dy, c);
                }
            }
        }
    }
    for p in &episode.scene.people {
        disc(
            &mut img,
            to_px(p.position[0], p.position[1]),
            0.2 / GRID_RESOLUTION * PX_PER_CELL,
            Rgb([230, 140, 40]),
        );
    }
    for pair in path.windows(2) {
        line(
            &mut img,
            to_px(pair[0][0], pair[0][1]),
            to_px(pair[1][0], pair[1][1]),
            3,
            Rgb([40, 90, 220]),
        );
    }
    let g = episode.goal;
    let gp = to_px(g.x, g.y);
    disc(&mut img, gp, 7.0, Rgb([30, 170, 60]));
    line(
        &mut img,
        gp,
        (gp.0 + 14.0 * g.yaw.cos(), gp.1 - 14.0 * g.yaw.sin()),
        2,
        Rgb([30, 170, 60]),
    );
    let s = episode.start;
    let sp = to_px(s.x, s.y);
    disc(&mut img, sp, 6.0, Rgb([40, 90, 220]));
    line(
        &mut img,
        sp,
        (sp.0 + 14.0 * s.yaw.cos(), sp.1 - 14.0 * s.yaw.sin()),
        2,
        Rgb([40, 90, 220]),
    );
    for c in collisions {
        cross(&mut img, to_px(c.x, c.y), 6.0, Rgb([220, 30, 30]));
    }
    img
}
