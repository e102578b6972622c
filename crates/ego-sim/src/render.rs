//! A z-buffer rasterizer on the CPU: the head camera's RGB view.
//!
//! Pinhole camera at the head (body position, yaw, camera height plus the
//! body height offset, head pitch), square pixels, horizontal field of view
//! configurable. Triangles are back-face culled, clipped against the near
//! plane, and filled with their flat pre-shaded colour; depth is tested on
//! 1/z. Arithmetic is plain `f32` in a fixed order, so pixels are
//! deterministic for a given state and build.

use image::RgbImage;
use serde::{Deserialize, Serialize};

use crate::body::BodyConfig;
use crate::error::{Error, Result};
use crate::geom::Pose;
use crate::mesh::{Mesh, Tri};

/// Camera intrinsics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Camera {
    /// Image width, px (640).
    pub width: u32,
    /// Image height, px (480).
    pub height: u32,
    /// Horizontal field of view, degrees (87, the RealSense D455's RGB).
    pub hfov_deg: f64,
}

impl Default for Camera {
    fn default() -> Camera {
        Camera {
            width: 640,
            height: 480,
            hfov_deg: 87.0,
        }
    }
}

impl Camera {
    /// A camera of a size with the default field of view; checks the values.
    pub fn new(width: u32, height: u32, hfov_deg: f64) -> Result<Camera> {
        if width == 0 || height == 0 || width > 8192 || height > 8192 {
            return Err(Error::Camera(format!(
                "size {width}x{height} must be 1..=8192 on both axes"
            )));
        }
        if !(hfov_deg.is_finite() && hfov_deg > 1.0 && hfov_deg < 179.0) {
            return Err(Error::Camera(format!(
                "horizontal field of view {hfov_deg} must be in (1, 179) degrees"
            )));
        }
        Ok(Camera {
            width,
            height,
            hfov_deg,
        })
    }

    /// Focal length in pixels.
    pub fn focal(&self) -> f64 {
        f64::from(self.width) / 2.0 / (self.hfov_deg.to_radians() / 2.0).tan()
    }
}

/// The camera's position and axes in the world frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct View {
    pub eye: [f64; 3],
    pub right: [f64; 3],
    pub up: [f64; 3],
    pub fwd: [f64; 3],
}

impl View {
    pub(crate) fn new(pose: &Pose, body: &BodyConfig) -> View {
        let (sy, cy) = pose.yaw.sin_cos();
        let (sp, cp) = pose.pitch.sin_cos();
        let fwd = [cp * cy, cp * sy, sp];
        let right = [sy, -cy, 0.0];
        // up = right × fwd
        let up = [
            right[1] * fwd[2] - right[2] * fwd[1],
            right[2] * fwd[0] - right[0] * fwd[2],
            right[0] * fwd[1] - right[1] * fwd[0],
        ];
        View {
            eye: [pose.x, pose.y, body.camera_height + pose.height],
            right,
            up,
            fwd,
        }
    }

    /// Camera coordinates (right, up, forward) of a world point.
    pub(crate) fn to_camera(self, p: [f64; 3]) -> [f64; 3] {
        let d = [p[0] - self.eye[0], p[1] - self.eye[1], p[2] - self.eye[2]];
        let dot = |a: [f64; 3]| a[0] * d[0] + a[1] * d[1] + a[2] * d[2];
        [dot(self.right), dot(self.up), dot(self.fwd)]
    }
}

const NEAR: f32 = 0.05;
const BACKGROUND: [u8; 3] = [228, 226, 220];

/// The CPU z-buffer rasterizer, with reusable colour and depth buffers.
///
/// Pinhole camera at the head (body position and yaw, camera height plus the
/// body height offset, head pitch), square pixels, configurable horizontal
/// field of view. Triangles are back-face culled, clipped at the near plane
/// and filled with their flat pre-shaded colour, depth-tested on 1/z, in plain
/// `f32` in a fixed order: the same state gives the same pixels.
#[derive(Debug, Clone, Default)]
pub struct Renderer {
    color: Vec<u8>,
    depth: Vec<f32>,
}

impl Renderer {
    /// An empty renderer; buffers grow to the first frame's size.
    pub fn new() -> Renderer {
        Renderer::default()
    }

    /// Renders `mesh` from the head camera at `pose`.
    pub fn render(
        &mut self,
        mesh: &Mesh,
        pose: &Pose,
        camera: &Camera,
        body: &BodyConfig,
    ) -> RgbImage {
        let (w, h) = (camera.width.max(1) as usize, camera.height.max(1) as usize);
        self.color.clear();
        self.color.resize(w * h * 3, 0);
        for px in self.color.chunks_exact_mut(3) {
            px.copy_from_slice(&BACKGROUND);
        }
        self.depth.clear();
        self.depth.resize(w * h, 0.0);
        let view = View::new(pose, body);
        let f = camera.focal() as f32;
        let r = Raster {
            w,
            h,
            f,
            cx: w as f32 / 2.0,
            cy: h as f32 / 2.0,
        };
        let eye = view.eye.map(|v| v as f32);
        let m = [view.right, view.up, view.fwd].map(|a| a.map(|v| v as f32));
        for t in &mesh.tris {
            let d0 = [t.v[0][0] - eye[0], t.v[0][1] - eye[1], t.v[0][2] - eye[2]];
            if t.n[0] * d0[0] + t.n[1] * d0[1] + t.n[2] * d0[2] >= 0.0 {
                continue;
            }
            let cam = t.v.map(|p| {
                let d = [p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]];
                m.map(|a| a[0] * d[0] + a[1] * d[1] + a[2] * d[2])
            });
            self.clip_and_fill(&r, &cam, t);
        }
        let buf = std::mem::take(&mut self.color);
        let img = RgbImage::from_raw(w as u32, h as u32, buf)
            .unwrap_or_else(|| RgbImage::new(w as u32, h as u32));
        self.color = Vec::with_capacity(w * h * 3);
        img
    }

    fn clip_and_fill(&mut self, r: &Raster, cam: &[[f32; 3]; 3], t: &Tri) {
        let inside = cam.map(|p| p[2] >= NEAR);
        if !inside.iter().any(|&b| b) {
            return;
        }
        // Quick reject: entirely outside one side of the frustum.
        let tx = r.cx / r.f;
        let ty = r.cy / r.f;
        if cam.iter().all(|p| p[0] > p[2] * tx) || cam.iter().all(|p| -p[0] > p[2] * tx) {
            return;
        }
        if cam.iter().all(|p| p[1] > p[2] * ty) || cam.iter().all(|p| -p[1] > p[2] * ty) {
            return;
        }
        let mut poly: [[f32; 3]; 4] = [[0.0; 3]; 4];
        let mut n = 0;
        for i in 0..3 {
            let a = cam[i];
            let b = cam[(i + 1) % 3];
            if inside[i] {
                poly[n] = a;
                n += 1;
            }
            if inside[i] != inside[(i + 1) % 3] {
                let s = (NEAR - a[2]) / (b[2] - a[2]);
                poly[n] = [a[0] + (b[0] - a[0]) * s, a[1] + (b[1] - a[1]) * s, NEAR];
                n += 1;
            }
        }
        let proj = poly.map(|p| {
            let iz = 1.0 / p[2].max(NEAR);
            [r.cx + r.f * p[0] * iz, r.cy - r.f * p[1] * iz, iz]
        });
        for k in 1..n.saturating_sub(1) {
            self.fill(r, proj[0], proj[k], proj[k + 1], t.color);
        }
    }

    fn fill(&mut self, r: &Raster, a: [f32; 3], b: [f32; 3], c: [f32; 3], color: [u8; 3]) {
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        if area.abs() < 1e-8 {
            return;
        }
        // Make the winding positive.
        let (b, c, area) = if area < 0.0 {
            (c, b, -area)
        } else {
            (b, c, area)
        };
        let minx = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
        let maxx = (a[0].max(b[0]).max(c[0]).ceil().min(r.w as f32)) as usize;
        let miny = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
        let maxy = (a[1].max(b[1]).max(c[1]).ceil().min(r.h as f32)) as usize;
        if minx >= maxx || miny >= maxy {
            return;
        }
        let inv = 1.0 / area;
        // Edge functions e_i(p) = (q - p0) × (p1 - p0) style, linear in x and y.
        let edge = |p0: [f32; 3], p1: [f32; 3]| {
            let dx = p1[0] - p0[0];
            let dy = p1[1] - p0[1];
            // value at (x, y): (x - p0x) * dy - (y - p0y) * dx ... sign chosen so inside > 0
            (-dy, dx, dy * p0[0] - dx * p0[1])
        };
        let e0 = edge(b, c); // weight of a
        let e1 = edge(c, a); // weight of b
        let e2 = edge(a, b); // weight of c
        let z = [a[2] * inv, b[2] * inv, c[2] * inv];
        for y in miny..maxy {
            let py = y as f32 + 0.5;
            let row = y * r.w;
            let px0 = minx as f32 + 0.5;
            let mut w0 = e0.0 * px0 + e0.1 * py + e0.2;
            let mut w1 = e1.0 * px0 + e1.1 * py + e1.2;
            let mut w2 = e2.0 * px0 + e2.1 * py + e2.2;
            for x in minx..maxx {
                if w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0 {
                    let d = w0 * z[0] + w1 * z[1] + w2 * z[2];
                    let i = row + x;
                    if d > self.depth[i] {
                        self.depth[i] = d;
                        self.color[i * 3..i * 3 + 3].copy_from_slice(&color);
                    }
                }
                w0 += e0.0;
                w1 += e1.0;
                w2 += e2.0;
            }
        }
    }
}

struct Raster {
    w: usize,
    h: usize,
    f: f32,
    cx: f32,
    cy: f32,
}

/// Renders a scene from a pose in one call (e.g. the reference frame at an
/// episode's goal pose).
pub fn render_pose(
    scene: &crate::scene::Scene,
    pose: &Pose,
    camera: &Camera,
    body: &BodyConfig,
) -> RgbImage {
    Renderer::new().render(&Mesh::build(scene), pose, camera, body)
}

/// Writes a frame as PNG.
pub fn save_png(img: &RgbImage, path: &std::path::Path) -> Result<()> {
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|e| Error::Image {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
}
