//! A scanned scene (a glTF mesh, e.g. a `Matterport3D` or HM3D house) as the
//! body's world: its triangles for the camera, and the floor and obstacles
//! derived from them for the body's collisions and the navigation grid.
//!
//! Derivation, on a grid of [`GRID_RESOLUTION`] cells over the mesh's
//! footprint, for one storey (the mesh is shifted so that its `level` is at
//! z = 0):
//! - **walkable**: a cell touched by a triangle that is level enough (normal
//!   within [`MAX_SLOPE_DEG`] of vertical) and lies in
//!   [−[`FLOOR_TOLERANCE`], [`STEP_HEIGHT`]] m;
//! - **obstacle**, for each body height band (standing and crouched): a cell
//!   touched by the part of any triangle between [`STEP_HEIGHT`] and the top of
//!   the body (`BodyConfig::top`), so a table top, a wall or a low beam
//!   blocks, a rug or a threshold does not, and a ceiling above the head is
//!   ignored;
//! - everything not walkable, or an obstacle, is blocked; the clearance of a
//!   point is its distance to the nearest blocked cell (an exact Euclidean
//!   distance transform, Felzenszwalb and Huttenlocher 2012), taken
//!   conservatively: the centre-to-centre distance less the cell's half
//!   diagonal and the point's offset from its cell centre.
//!
//! "Touched" is a conservative overlap (separating axes) of the cell square
//! and the triangle's footprint, so thin walls are never missed between
//! cell centres.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::body::BodyConfig;
use crate::error::{Error, Result};
use crate::gltf_import::{UpAxis, load_gltf};
use crate::grid::GRID_RESOLUTION;
use crate::mesh::{Mesh, Tri};
use crate::scene::MAX_FLOOR_SIDE;

/// Obstacles start this far above the floor, m (steps, thresholds and rugs
/// below it are walked over; Habitat's agents climb 0.2 m too).
pub const STEP_HEIGHT: f64 = 0.2;
/// Floor surfaces may lie this far below the level, m.
pub const FLOOR_TOLERANCE: f64 = 0.2;
/// Steepest walkable surface, degrees.
pub const MAX_SLOPE_DEG: f64 = 35.0;

/// The `scan` entry of a scene file: static geometry from a glTF file,
/// rendered and collided with besides the scene's listed items (which keep
/// working: people, objects, doors). The procedural floor is not drawn.
///
/// ```json
/// "scan": {"file": "house.glb", "up": "y", "level": 0.0}
/// ```
#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneScan {
    /// The glTF file (`.glb`, `.gltf`), relative to the scene file.
    pub file: String,
    /// The file's up axis: `y` (glTF's, the default) or `z`.
    #[serde(default)]
    pub up: UpAxis,
    /// Height of the storey's floor in the file after the up conversion, m
    /// (default 0); the world puts it at z = 0.
    #[serde(default)]
    pub level: f64,
    /// The loaded scan ([`Scene::from_file`](crate::Scene::from_file) loads it).
    #[serde(skip)]
    pub loaded: Option<SharedScan>,
}

impl PartialEq for SceneScan {
    fn eq(&self, o: &SceneScan) -> bool {
        self.file == o.file && self.up == o.up && self.level.to_bits() == o.level.to_bits()
    }
}

impl std::fmt::Debug for SceneScan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneScan")
            .field("file", &self.file)
            .field("up", &self.up)
            .field("level", &self.level)
            .field("loaded", &self.loaded.is_some())
            .finish()
    }
}

/// A loaded scan shared by every world of a scene (compared by identity).
#[derive(Clone, Debug)]
pub struct SharedScan(pub Arc<Scan>);

impl PartialEq for SharedScan {
    fn eq(&self, o: &SharedScan) -> bool {
        Arc::ptr_eq(&self.0, &o.0)
    }
}

/// A scanned scene, ready for a world: the mesh with its level at z = 0, and
/// the clearance field derived from it.
pub struct Scan {
    mesh: Mesh,
    field: ClearanceField,
    name: String,
}

impl std::fmt::Debug for Scan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scan")
            .field("name", &self.name)
            .field("triangles", &self.mesh.tris().len())
            .field("grid", &(self.field.nx, self.field.ny))
            .finish()
    }
}

/// Highest (and lowest) storey floor a scan may be cut at, metres.
pub const MAX_LEVEL_M: f64 = 10_000.0;

impl Scan {
    /// A scan of `mesh` (z-up, metres) for the storey whose floor is at
    /// height `level`, for a body like `body`. Fails when the footprint is
    /// larger than [`MAX_FLOOR_SIDE`] or the mesh is empty.
    pub fn new(mesh: &Mesh, level: f64, body: &BodyConfig, name: &str) -> Result<Scan> {
        let fail = |message: String| Error::Scene {
            origin: name.to_string(),
            message,
        };
        // Past f32's range the shift below was infinite and every vertex -inf.
        if !(level.is_finite() && level.abs() <= MAX_LEVEL_M) {
            return Err(fail(format!(
                "level {level} is not a height within {MAX_LEVEL_M} m"
            )));
        }
        let shift = level as f32;
        let tris: Vec<Tri> = mesh
            .tris()
            .iter()
            .map(|t| {
                let mut t = *t;
                for v in &mut t.v {
                    v[2] -= shift;
                }
                t
            })
            .collect();
        let mesh = Mesh::from_parts(tris, mesh.paints().to_vec(), mesh.textures().to_vec())
            .map_err(fail)?;
        let (lo, hi) = mesh
            .bounds()
            .ok_or_else(|| fail("the mesh has no triangles".into()))?;
        let (w, h) = (f64::from(hi[0] - lo[0]), f64::from(hi[1] - lo[1]));
        if !(w <= MAX_FLOOR_SIDE && h <= MAX_FLOOR_SIDE) {
            return Err(fail(format!(
                "footprint {w:.1} m x {h:.1} m is larger than {MAX_FLOOR_SIDE} m on a side"
            )));
        }
        let field =
            ClearanceField::build(&mesh, [f64::from(lo[0]), f64::from(lo[1])], [w, h], body);
        Ok(Scan {
            mesh,
            field,
            name: name.to_string(),
        })
    }

    /// Loads a glTF file and makes the scan of one storey.
    pub fn load(
        path: &std::path::Path,
        up: UpAxis,
        level: f64,
        body: &BodyConfig,
    ) -> Result<Arc<Scan>> {
        let loaded = load_gltf(path, up)?;
        Ok(Arc::new(Scan::new(
            &loaded.mesh,
            level,
            body,
            &path.display().to_string(),
        )?))
    }

    /// The triangles, the level at z = 0.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// Where the scan came from.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The footprint: lower and upper corners (x, y), m.
    pub fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        let f = &self.field;
        (
            f.origin,
            [
                f.origin[0] + f.nx as f64 * f.res,
                f.origin[1] + f.ny as f64 * f.res,
            ],
        )
    }

    /// Whether (x, y) is on walkable floor (obstacles aside).
    pub fn walkable(&self, x: f64, y: f64) -> bool {
        self.field
            .cell(x, y)
            .is_some_and(|i| self.field.walkable[i])
    }

    pub(crate) fn field(&self) -> &ClearanceField {
        &self.field
    }
}

/// Distances to the nearest blocked cell for a standing and a crouched body.
pub(crate) struct ClearanceField {
    origin: [f64; 2],
    nx: usize,
    ny: usize,
    res: f64,
    /// Body tops of the two bands: crouched, standing.
    tops: [f64; 2],
    /// Distance (m, between cell centres) to the nearest blocked cell, per band.
    dist: [Vec<f32>; 2],
    walkable: Vec<bool>,
}

impl ClearanceField {
    fn build(mesh: &Mesh, origin: [f64; 2], size: [f64; 2], body: &BodyConfig) -> ClearanceField {
        let res = GRID_RESOLUTION;
        let nx = ((size[0] / res).ceil() as usize).max(1);
        let ny = ((size[1] / res).ceil() as usize).max(1);
        let tops = [body.top(body.min_height), body.top(body.max_height)];
        let mut walkable = vec![false; nx * ny];
        let mut blocked = [vec![false; nx * ny], vec![false; nx * ny]];
        let grid = Grid {
            origin,
            nx,
            ny,
            res,
        };
        let level_enough = MAX_SLOPE_DEG.to_radians().cos();
        for t in mesh.tris() {
            let v = t.v.map(|p| p.map(f64::from));
            let (zmin, zmax) = (
                v[0][2].min(v[1][2]).min(v[2][2]),
                v[0][2].max(v[1][2]).max(v[2][2]),
            );
            if f64::from(t.n[2]).abs() >= level_enough
                && zmin >= -FLOOR_TOLERANCE
                && zmax <= STEP_HEIGHT
            {
                let poly: Vec<[f64; 2]> = v.iter().map(|p| [p[0], p[1]]).collect();
                grid.mark(&poly, &mut walkable);
            }
            for (band, top) in tops.iter().enumerate() {
                if zmax <= STEP_HEIGHT || zmin >= *top {
                    continue;
                }
                let poly = clip_slab(&v, STEP_HEIGHT, *top);
                if !poly.is_empty() {
                    grid.mark(&poly, &mut blocked[band]);
                }
            }
        }
        let dist = blocked.map(|mut b| {
            for (c, w) in b.iter_mut().zip(&walkable) {
                *c |= !w;
            }
            distance_transform(&b, nx, ny, res)
        });
        ClearanceField {
            origin,
            nx,
            ny,
            res,
            tops,
            dist,
            walkable,
        }
    }

    fn cell(&self, x: f64, y: f64) -> Option<usize> {
        let i = ((x - self.origin[0]) / self.res).floor();
        let j = ((y - self.origin[1]) / self.res).floor();
        if i >= 0.0 && j >= 0.0 && (i as usize) < self.nx && (j as usize) < self.ny {
            Some(j as usize * self.nx + i as usize)
        } else {
            None
        }
    }

    /// A lower bound of the distance from (x, y) to anything blocked for a
    /// body reaching up to `top`; negative off the grid or inside.
    pub(crate) fn clearance(&self, x: f64, y: f64, top: f64) -> f64 {
        let Some(i) = self.cell(x, y) else {
            return -self.res;
        };
        let band = usize::from(top > self.tops[0] + 1e-9);
        let (ci, cj) = (i % self.nx, i / self.nx);
        let cx = self.origin[0] + (ci as f64 + 0.5) * self.res;
        let cy = self.origin[1] + (cj as f64 + 0.5) * self.res;
        let offset = ((x - cx) * (x - cx) + (y - cy) * (y - cy)).sqrt();
        f64::from(self.dist[band][i]) - self.res * std::f64::consts::FRAC_1_SQRT_2 - offset
    }
}

struct Grid {
    origin: [f64; 2],
    nx: usize,
    ny: usize,
    res: f64,
}

impl Grid {
    /// Sets every cell whose square overlaps the convex polygon `poly`.
    fn mark(&self, poly: &[[f64; 2]], cells: &mut [bool]) {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in poly {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if !(lo[0].is_finite() && lo[1].is_finite() && hi[0].is_finite() && hi[1].is_finite()) {
            return;
        }
        let to_cell = |v: f64, o: f64, n: usize| {
            ((v - o) / self.res).floor().clamp(0.0, n as f64 - 1.0) as usize
        };
        let (i0, i1) = (
            to_cell(lo[0] - 1e-9, self.origin[0], self.nx),
            to_cell(hi[0] + 1e-9, self.origin[0], self.nx),
        );
        let (j0, j1) = (
            to_cell(lo[1] - 1e-9, self.origin[1], self.ny),
            to_cell(hi[1] + 1e-9, self.origin[1], self.ny),
        );
        // Edge normals of the polygon: the separating axes besides x and y.
        let normals: Vec<[f64; 2]> = (0..poly.len())
            .map(|k| {
                let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
                [a[1] - b[1], b[0] - a[0]]
            })
            .collect();
        // A hair wider than the cell, so a footprint that only touches a corner counts.
        let half = self.res / 2.0 + 1e-9;
        for j in j0..=j1 {
            for i in i0..=i1 {
                let c = [
                    self.origin[0] + (i as f64 + 0.5) * self.res,
                    self.origin[1] + (j as f64 + 0.5) * self.res,
                ];
                let separated = normals.iter().any(|n| {
                    let r = half * (n[0].abs() + n[1].abs());
                    let s = n[0] * c[0] + n[1] * c[1];
                    let (pmin, pmax) =
                        poly.iter()
                            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                                let d = n[0] * p[0] + n[1] * p[1];
                                (a.min(d), b.max(d))
                            });
                    s + r < pmin || s - r > pmax
                });
                if !separated {
                    cells[j * self.nx + i] = true;
                }
            }
        }
    }
}

/// The footprint (x, y) of the part of a triangle with lo ≤ z ≤ hi.
fn clip_slab(v: &[[f64; 3]; 3], lo: f64, hi: f64) -> Vec<[f64; 2]> {
    let clip = |poly: Vec<[f64; 3]>, keep: &dyn Fn(f64) -> bool, at: f64| {
        let mut out = Vec::with_capacity(poly.len() + 1);
        for k in 0..poly.len() {
            let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
            if keep(a[2]) {
                out.push(a);
            }
            if keep(a[2]) != keep(b[2]) {
                let s = (at - a[2]) / (b[2] - a[2]);
                out.push([a[0] + (b[0] - a[0]) * s, a[1] + (b[1] - a[1]) * s, at]);
            }
        }
        out
    };
    let p = clip(v.to_vec(), &|z| z >= lo, lo);
    let p = clip(p, &|z| z <= hi, hi);
    p.iter().map(|q| [q[0], q[1]]).collect()
}

/// Euclidean distance (m) from every cell centre to the nearest set cell
/// (`f32::MAX` when none is set).
fn distance_transform(blocked: &[bool], nx: usize, ny: usize, res: f64) -> Vec<f32> {
    const FAR: f64 = 1e20;
    let mut d: Vec<f64> = blocked.iter().map(|&b| if b { 0.0 } else { FAR }).collect();
    let mut line = Vec::new();
    let mut out = Vec::new();
    for i in 0..nx {
        line.clear();
        line.extend((0..ny).map(|j| d[j * nx + i]));
        edt_1d(&line, &mut out);
        for j in 0..ny {
            d[j * nx + i] = out[j];
        }
    }
    for j in 0..ny {
        line.clear();
        line.extend_from_slice(&d[j * nx..(j + 1) * nx]);
        edt_1d(&line, &mut out);
        d[j * nx..(j + 1) * nx].copy_from_slice(&out);
    }
    d.iter()
        .map(|&v| {
            if v >= FAR / 2.0 {
                f32::MAX
            } else {
                (v.sqrt() * res) as f32
            }
        })
        .collect()
}

/// The 1-D squared distance transform of sampled function `f` (lower
/// envelope of parabolas), in cell units.
fn edt_1d(f: &[f64], out: &mut Vec<f64>) {
    let n = f.len();
    out.clear();
    out.resize(n, 0.0);
    let mut v = vec![0usize; n];
    let mut z = vec![0.0f64; n + 1];
    let mut k = 0usize;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    let key = |i: usize| f[i] + (i * i) as f64;
    for q in 1..n {
        let mut s;
        loop {
            let p = v[k];
            s = (key(q) - key(p)) / (2.0 * (q - p) as f64);
            // z[0] is −∞, so this stops at k = 0 at the latest.
            if s <= z[k] && k > 0 {
                k -= 1;
            } else {
                break;
            }
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    let mut k = 0;
    for (q, o) in out.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        *o = (q as f64 - p as f64).powi(2) + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_distance_transform_matches_brute_force() {
        let (nx, ny) = (23, 17);
        let mut rng = ego_rng::Rng::new(3);
        let blocked: Vec<bool> = (0..nx * ny).map(|_| rng.unit() < 0.05).collect();
        let d = distance_transform(&blocked, nx, ny, 0.05);
        for j in 0..ny {
            for i in 0..nx {
                let mut best = f64::INFINITY;
                for (b, _) in blocked.iter().enumerate().filter(|(_, on)| **on) {
                    {
                        let (bi, bj) = ((b % nx) as f64, (b / nx) as f64);
                        best = best
                            .min(((i as f64 - bi).powi(2) + (j as f64 - bj).powi(2)).sqrt() * 0.05);
                    }
                }
                let got = f64::from(d[j * nx + i]);
                assert!(
                    (got - best).abs() < 1e-5,
                    "cell ({i}, {j}): {got} vs {best}"
                );
            }
        }
    }

    #[test]
    fn a_thin_diagonal_wall_blocks_every_cell_it_crosses() {
        let grid = Grid {
            origin: [0.0, 0.0],
            nx: 40,
            ny: 40,
            res: 0.05,
        };
        let mut cells = vec![false; 1600];
        // A zero-width segment from (0.1, 0.1) to (1.9, 1.3).
        grid.mark(&[[0.1, 0.1], [1.9, 1.3], [0.1, 0.1]], &mut cells);
        for s in 0..=100 {
            let t = f64::from(s) / 100.0;
            let (x, y) = (0.1 + 1.8 * t, 0.1 + 1.2 * t);
            let (i, j) = ((x / 0.05) as usize, (y / 0.05) as usize);
            assert!(cells[j * 40 + i], "({x:.3}, {y:.3}) not marked");
        }
        // Far from the segment nothing is marked.
        assert!(!cells[35 * 40 + 2]);
    }

    #[test]
    fn slab_clipping_keeps_the_band() {
        let tri = [[0.0, 0.0, 0.0], [1.0, 0.0, 2.0], [0.0, 1.0, 2.0]];
        let p = clip_slab(&tri, 0.5, 1.0);
        assert_eq!(p.len(), 4);
        for q in &p {
            let z = 2.0 * (q[0] + q[1]); // the triangle's plane
            assert!((0.5 - 1e-9..=1.0 + 1e-9).contains(&z), "{q:?} at z {z}");
        }
        assert!(clip_slab(&tri, 3.0, 4.0).is_empty());
    }
}
