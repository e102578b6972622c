//! glTF 2.0 scenes as a [`Mesh`]: `.glb`, or `.gltf` with its buffers and
//! images (beside it, or `data:` URIs).
//!
//! What is read: the default scene's node hierarchy with its transforms
//! (matrix or TRS; a mirroring transform keeps faces facing out), triangle
//! primitives (lists, strips, fans; indexed or not), base-colour textures
//! (PNG, JPEG) with their sampler's wrap modes and magnification filter,
//! `TEXCOORD_n` as the material names it, `COLOR_0`, the base-colour factor,
//! `doubleSided` and `KHR_materials_unlit`. Lit materials get the renderer's
//! simple light (ambient 0.6 plus 0.4 of the cosine to a fixed sun).
//!
//! Axes: glTF is y-up (Habitat's scans too), the project is z-up. With
//! [`UpAxis::Y`] a point (x, y, z) of the file becomes (x, −z, y), a rotation
//! of +90° about x: the file's up (+y) becomes +z, its floor plane y = 0 the
//! plane z = 0, and its −z (where a glTF camera looks by default) +y.
//! [`UpAxis::Z`] takes the file's axes as they are.
//!
//! Every count, offset and size read from the file is checked before it is
//! used, and the whole load is bounded: [`MAX_GLTF_BYTES`] per file read,
//! [`MAX_GLTF_URI_BYTES`] in all, [`MAX_GLTF_TRIANGLES`], [`MAX_TEXTURE_SIDE`] and
//! [`MAX_TEXTURE_BYTES`]; each node is visited once (the specification's disjoint
//! trees), and a URI names a file in the document's folder or below it.
//! What cannot be used (an image format without a decoder here, a points or
//! lines primitive) is skipped and listed in [`GltfScene::skipped`].

use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;
use gltf::texture::{MagFilter, WrappingMode};

use crate::error::{Error, Result};
use crate::mesh::{FLAT, Mesh, Tri};
use crate::texture::{MAX_TEXTURE_SIDE, NO_TEXTURE, Paint, Texture, Wrap, srgb_encode};

/// Largest file (document, external buffer or image) read, bytes.
pub const MAX_GLTF_BYTES: u64 = 2 << 30;
/// Most triangles a scene may have.
pub const MAX_GLTF_TRIANGLES: usize = 20_000_000;
/// Most bytes of decoded textures (RGB) a scene may hold.
pub const MAX_TEXTURE_BYTES: u64 = 3 << 30;
/// Deepest node hierarchy followed.
const MAX_NODE_DEPTH: usize = 64;
/// Most bytes read from the files a document's URIs name, all together (100 buffers
/// naming one 1.9 GB file would otherwise hold 190 GB).
pub const MAX_GLTF_URI_BYTES: u64 = 4 << 30;

/// Which axis of a glTF file points up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum UpAxis {
    /// +y, as the glTF specification says (and Habitat's scans are).
    #[default]
    Y,
    /// +z: the file is already in the project's axes.
    Z,
}

impl std::str::FromStr for UpAxis {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<UpAxis, String> {
        match s {
            "y" => Ok(UpAxis::Y),
            "z" => Ok(UpAxis::Z),
            _ => Err(format!("unknown up axis `{s}` (expected y or z)")),
        }
    }
}

/// A loaded glTF scene.
#[derive(Debug, Clone)]
pub struct GltfScene {
    /// The triangles, in the project's z-up world frame.
    pub mesh: Mesh,
    /// What was not used, one line each ("mesh 3 primitive 0: mode Lines").
    pub skipped: Vec<String>,
}

/// The light direction the simulator's flat shading uses (see `mesh.rs`).
const LIGHT: [f64; 3] = [0.45, 0.3, 0.84];

/// Reads a glTF scene from a `.glb` or `.gltf` file.
pub fn load_gltf(path: &Path, up: UpAxis) -> Result<GltfScene> {
    let fail = |message: String| Error::Gltf {
        path: path.to_path_buf(),
        message,
    };
    let bytes = read_bounded(path)?;
    let gltf = gltf::Gltf::from_slice(&bytes).map_err(|e| fail(e.to_string()))?;
    drop(bytes);
    let base = path.parent().unwrap_or(Path::new("."));
    let mut loader = Loader {
        base,
        buffers: Vec::new(),
        images: HashMap::new(),
        textures: Vec::new(),
        texture_keys: HashMap::new(),
        texture_bytes: 0,
        tris: Vec::new(),
        paints: Vec::new(),
        skipped: Vec::new(),
        up,
        visited: Vec::new(),
        uri_bytes: 0,
    };
    let gltf::Gltf { document, blob } = gltf;
    loader.visited = vec![false; document.nodes().count()];
    loader.load_buffers(&document, blob).map_err(fail)?;
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next())
        .ok_or_else(|| fail("the file has no scene".into()))?;
    for node in scene.nodes() {
        loader.node(&node, IDENTITY, 0).map_err(fail)?;
    }
    let Loader {
        tris,
        paints,
        textures,
        skipped,
        ..
    } = loader;
    let mesh = Mesh::from_parts(tris, paints, textures).map_err(fail)?;
    Ok(GltfScene { mesh, skipped })
}

type Mat4 = [[f64; 4]; 4];
const IDENTITY: Mat4 = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

/// `a × b` for column-major matrices (`m[column][row]`, glTF's layout).
fn mul(a: &Mat4, b: &Mat4) -> Mat4 {
    let mut out = [[0.0; 4]; 4];
    for (c, col) in out.iter_mut().enumerate() {
        for (r, v) in col.iter_mut().enumerate() {
            *v = (0..4).map(|k| a[k][r] * b[c][k]).sum();
        }
    }
    out
}

fn transform(m: &Mat4, p: [f32; 3]) -> [f64; 3] {
    let p = p.map(f64::from);
    std::array::from_fn(|r| m[0][r] * p[0] + m[1][r] * p[1] + m[2][r] * p[2] + m[3][r])
}

fn det3(m: &Mat4) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[2][1] * m[1][2])
        - m[1][0] * (m[0][1] * m[2][2] - m[2][1] * m[0][2])
        + m[2][0] * (m[0][1] * m[1][2] - m[1][1] * m[0][2])
}

fn read_bounded(path: &Path) -> Result<Vec<u8>> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::new();
    file.take(MAX_GLTF_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > MAX_GLTF_BYTES {
        return Err(Error::Gltf {
            path: path.to_path_buf(),
            message: format!("more than {MAX_GLTF_BYTES} bytes (the limit for one glTF file)"),
        });
    }
    Ok(bytes)
}

struct Loader<'p> {
    base: &'p Path,
    buffers: Vec<Vec<u8>>,
    /// Decoded images by glTF image index (`None`: skipped).
    images: HashMap<usize, Option<(u32, u32, Vec<u8>)>>,
    textures: Vec<Texture>,
    /// Our texture index by (glTF image, sampler) use.
    texture_keys: HashMap<(usize, Option<usize>), Option<u32>>,
    texture_bytes: u64,
    tris: Vec<Tri>,
    paints: Vec<Paint>,
    skipped: Vec<String>,
    up: UpAxis,
    /// Nodes reached so far, by index: each is reached once.
    visited: Vec<bool>,
    /// Bytes read from URI files so far.
    uri_bytes: u64,
}

/// The bytes a URI names: a `data:` URI, or a file in the document's folder or below.
fn uri_bytes(base: &Path, uri: &str) -> std::result::Result<Vec<u8>, String> {
    use base64::Engine as _;
    use std::path::Component;
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, data) = rest
            .split_once(";base64,")
            .ok_or_else(|| "a data: URI that is not base64".to_string())?;
        return base64::engine::general_purpose::STANDARD
            .decode(data)
            .map_err(|e| format!("a data: URI that does not decode: {e}"));
    }
    if uri.contains("://") {
        return Err(format!(
            "URI `{uri}` is not a local file (nothing is downloaded)"
        ));
    }
    let name = percent_decode(uri)?;
    if Path::new(&name)
        .components()
        .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(format!(
            "URI `{uri}` leaves the document's folder (absolute, or `..`)"
        ));
    }
    let file: PathBuf = base.join(name);
    read_bounded(&file).map_err(|e| e.to_string())
}

/// `%XX` escapes of a relative URI reference (RFC 3986).
fn percent_decode(uri: &str) -> std::result::Result<String, String> {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("URI `{uri}`: bad %-escape at byte {i}"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| format!("URI `{uri}` is not UTF-8 once decoded"))
}

impl Loader<'_> {
    /// [`uri_bytes`], counted against [`MAX_GLTF_URI_BYTES`].
    fn read_uri(&mut self, uri: &str) -> std::result::Result<Vec<u8>, String> {
        let bytes = uri_bytes(self.base, uri)?;
        self.uri_bytes += bytes.len() as u64;
        if self.uri_bytes > MAX_GLTF_URI_BYTES {
            return Err(format!(
                "the files the document names hold more than {MAX_GLTF_URI_BYTES} bytes in all"
            ));
        }
        Ok(bytes)
    }

    fn load_buffers(
        &mut self,
        doc: &gltf::Document,
        mut blob: Option<Vec<u8>>,
    ) -> std::result::Result<(), String> {
        for b in doc.buffers() {
            let data = match b.source() {
                gltf::buffer::Source::Bin => blob.take().ok_or_else(|| {
                    format!(
                        "buffer {}: refers to a GLB binary chunk that is missing",
                        b.index()
                    )
                })?,
                gltf::buffer::Source::Uri(uri) => self
                    .read_uri(uri)
                    .map_err(|e| format!("buffer {}: {e}", b.index()))?,
            };
            if data.len() < b.length() {
                return Err(format!(
                    "buffer {}: {} bytes, but the document says {}",
                    b.index(),
                    data.len(),
                    b.length()
                ));
            }
            self.buffers.push(data);
        }
        Ok(())
    }

    /// The bytes of a buffer view, bounds checked.
    fn view(&self, v: &gltf::buffer::View) -> std::result::Result<&[u8], String> {
        let buf = self.buffers.get(v.buffer().index()).ok_or_else(|| {
            format!(
                "buffer view {}: no buffer {}",
                v.index(),
                v.buffer().index()
            )
        })?;
        v.offset()
            .checked_add(v.length())
            .and_then(|end| buf.get(v.offset()..end))
            .ok_or_else(|| {
                format!(
                    "buffer view {}: bytes {}+{} past the end of its buffer ({} bytes)",
                    v.index(),
                    v.offset(),
                    v.length(),
                    buf.len()
                )
            })
    }

    /// Checks that an accessor's elements lie inside its buffer view, so the
    /// reader never computes past a slice.
    fn check(
        &self,
        a: &gltf::Accessor,
        what: &str,
        types: &[DataType],
        dims: &[Dimensions],
    ) -> std::result::Result<(), String> {
        let name = format!("accessor {} ({what})", a.index());
        if a.sparse().is_some() {
            return Err(format!("{name}: sparse accessors are not supported"));
        }
        if !types.contains(&a.data_type()) || !dims.contains(&a.dimensions()) {
            return Err(format!(
                "{name}: {:?} {:?} is not a valid type here",
                a.data_type(),
                a.dimensions()
            ));
        }
        let count = a.count();
        if count == 0 || count > 3 * MAX_GLTF_TRIANGLES {
            return Err(format!(
                "{name}: count {count} must be 1..={}",
                3 * MAX_GLTF_TRIANGLES
            ));
        }
        let view = a
            .view()
            .ok_or_else(|| format!("{name}: has no buffer view"))?;
        let bytes = self.view(&view)?;
        let size = a.size();
        let stride = view.stride().unwrap_or(size).max(size);
        let end = stride
            .checked_mul(count - 1)
            .and_then(|x| x.checked_add(size))
            .and_then(|x| x.checked_add(a.offset()));
        match end {
            Some(end) if end <= bytes.len() => Ok(()),
            _ => Err(format!(
                "{name}: {count} elements of {size} bytes every {stride} from byte {} overrun its view of {} bytes",
                a.offset(),
                bytes.len()
            )),
        }
    }

    fn node(
        &mut self,
        node: &gltf::Node,
        parent: Mat4,
        depth: usize,
    ) -> std::result::Result<(), String> {
        if depth > MAX_NODE_DEPTH {
            return Err(format!(
                "node {}: hierarchy deeper than {MAX_NODE_DEPTH} (a cycle?)",
                node.index()
            ));
        }
        // glTF's nodes are disjoint trees: a node reached twice (the child of two nodes)
        // made a file of 64 nodes a walk of 2^63.
        match self.visited.get_mut(node.index()) {
            Some(seen) if !*seen => *seen = true,
            _ => {
                return Err(format!(
                    "node {}: reached twice (a child of two nodes, or listed twice in the scene)",
                    node.index()
                ));
            }
        }
        let local = node.transform().matrix().map(|c| c.map(f64::from));
        let world = mul(&parent, &local);
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                self.primitive(&mesh, &prim, &world)?;
            }
        }
        for child in node.children() {
            self.node(&child, world, depth + 1)?;
        }
        Ok(())
    }

    fn primitive(
        &mut self,
        mesh: &gltf::Mesh,
        prim: &gltf::Primitive,
        m: &Mat4,
    ) -> std::result::Result<(), String> {
        let at = format!("mesh {} primitive {}", mesh.index(), prim.index());
        let mode = prim.mode();
        if !matches!(
            mode,
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            self.skipped
                .push(format!("{at}: mode {mode:?} (not triangles)"));
            return Ok(());
        }
        let Some(pos) = prim.get(&gltf::Semantic::Positions) else {
            self.skipped.push(format!(
                "{at}: no POSITION (compressed geometry is not supported)"
            ));
            return Ok(());
        };
        self.check(&pos, "POSITION", &[DataType::F32], &[Dimensions::Vec3])
            .map_err(|e| format!("{at}: {e}"))?;
        let material = prim.material();
        let pbr = material.pbr_metallic_roughness();
        let tex_info = pbr.base_color_texture();
        let texture = match &tex_info {
            Some(info) => self.texture(&info.texture())?,
            None => None,
        };
        let uv_set = tex_info.as_ref().map_or(0, gltf::texture::Info::tex_coord);
        let (has_uv, has_color) = self
            .check_attributes(prim, uv_set, texture.is_some())
            .map_err(|e| format!("{at}: {e}"))?;
        let buffers = &self.buffers;
        let reader = prim.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
        let positions: Vec<[f32; 3]> = reader
            .read_positions()
            .map(Iterator::collect)
            .unwrap_or_default();
        let n = positions.len();
        let indices: Vec<u32> = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..n as u32).collect(),
        };
        if let Some((k, &i)) = indices.iter().enumerate().find(|&(_, &i)| i as usize >= n) {
            return Err(format!(
                "{at}: index {k} is {i}, but there are {n} vertices"
            ));
        }
        let uvs: Option<Vec<[f32; 2]>> = has_uv
            .then(|| {
                reader
                    .read_tex_coords(uv_set)
                    .map(|t| t.into_f32().collect())
            })
            .flatten();
        let colors: Option<Vec<[f32; 3]>> = has_color
            .then(|| reader.read_colors(0).map(|c| c.into_rgb_f32().collect()))
            .flatten();
        if uvs.as_ref().is_some_and(|u| u.len() != n)
            || colors.as_ref().is_some_and(|c| c.len() != n)
        {
            return Err(format!("{at}: attributes have different counts"));
        }
        let triangles = corners(mode, &indices);
        if self.tris.len() + triangles.len() > MAX_GLTF_TRIANGLES {
            return Err(format!("more than {MAX_GLTF_TRIANGLES} triangles"));
        }
        let factor = pbr.base_color_factor();
        let surface = Surface {
            factor: [factor[0], factor[1], factor[2]],
            unlit: material.unlit(),
            double_sided: material.double_sided(),
            texture: if uvs.is_some() { texture } else { None },
            mirrored: det3(m) < 0.0,
        };
        let world: Vec<[f32; 3]> = positions.iter().map(|&p| self.to_world(m, p)).collect();
        for [a, b, c] in triangles {
            let (b, c) = if surface.mirrored { (c, b) } else { (b, c) };
            let ids = [a as usize, b as usize, c as usize];
            self.push(
                &surface,
                ids.map(|i| world[i]),
                ids,
                uvs.as_deref(),
                colors.as_deref(),
            );
        }
        Ok(())
    }

    /// Checks the indices, the texture coordinates (when textured) and
    /// `COLOR_0`; says whether the last two are there.
    fn check_attributes(
        &self,
        prim: &gltf::Primitive,
        uv_set: u32,
        textured: bool,
    ) -> std::result::Result<(bool, bool), String> {
        let ints = [DataType::U8, DataType::U16, DataType::U32];
        if let Some(a) = prim.indices() {
            self.check(&a, "indices", &ints, &[Dimensions::Scalar])?;
        }
        let small = [DataType::F32, DataType::U8, DataType::U16];
        let uv = prim
            .get(&gltf::Semantic::TexCoords(uv_set))
            .filter(|_| textured);
        if let Some(a) = &uv {
            self.check(a, "TEXCOORD", &small, &[Dimensions::Vec2])?;
        }
        let color = prim.get(&gltf::Semantic::Colors(0));
        if let Some(a) = &color {
            self.check(a, "COLOR_0", &small, &[Dimensions::Vec3, Dimensions::Vec4])?;
        }
        Ok((uv.is_some(), color.is_some()))
    }

    fn to_world(&self, m: &Mat4, p: [f32; 3]) -> [f32; 3] {
        let q = transform(m, p);
        let q = match self.up {
            UpAxis::Y => [q[0], -q[2], q[1]],
            UpAxis::Z => q,
        };
        q.map(|v| v as f32)
    }

    fn push(
        &mut self,
        s: &Surface,
        v: [[f32; 3]; 3],
        ids: [usize; 3],
        uvs: Option<&[[f32; 2]]>,
        colors: Option<&[[f32; 3]]>,
    ) {
        let d = |i: usize, k: usize| f64::from(v[i][k]) - f64::from(v[0][k]);
        let cr = [
            d(1, 1) * d(2, 2) - d(1, 2) * d(2, 1),
            d(1, 2) * d(2, 0) - d(1, 0) * d(2, 2),
            d(1, 0) * d(2, 1) - d(1, 1) * d(2, 0),
        ];
        let len = (cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]).sqrt();
        if !(len.is_finite() && len > 0.0) {
            return; // degenerate or non-finite: nothing to draw
        }
        let nrm = cr.map(|x| x / len);
        let light = if s.unlit {
            1.0
        } else {
            let l = (LIGHT[0] * LIGHT[0] + LIGHT[1] * LIGHT[1] + LIGHT[2] * LIGHT[2]).sqrt();
            0.6 + 0.4 * ((nrm[0] * LIGHT[0] + nrm[1] * LIGHT[1] + nrm[2] * LIGHT[2]) / l).max(0.0)
        } as f32;
        let tint = ids.map(|i| {
            let vc = colors.map_or([1.0; 3], |c| c[i]);
            std::array::from_fn(|k| srgb_encode(s.factor[k] * vc[k]) * light)
        });
        let uv = uvs.map_or([[0.0; 2]; 3], |u| ids.map(|i| u[i]));
        // The flat colour stands for the paint: the tint and texel at the centroid.
        let texel = s
            .texture
            .and_then(|t| self.textures.get(t as usize))
            .map_or([255.0; 3], |t| {
                t.sample(
                    (uv[0][0] + uv[1][0] + uv[2][0]) / 3.0,
                    (uv[0][1] + uv[1][1] + uv[2][1]) / 3.0,
                )
            });
        let color = std::array::from_fn(|k| {
            let tint = (tint[0][k] + tint[1][k] + tint[2][k]) / 3.0;
            (tint * texel[k]).round().clamp(0.0, 255.0) as u8
        });
        let painted = s.texture.is_some() || colors.is_some();
        let paint = if painted {
            self.paints.push(Paint {
                uv,
                tint,
                texture: s.texture.unwrap_or(NO_TEXTURE),
            });
            (self.paints.len() - 1) as u32
        } else {
            FLAT
        };
        self.tris.push(Tri {
            v,
            n: nrm.map(|x| x as f32),
            color,
            paint,
            double_sided: s.double_sided,
        });
    }

    /// Our texture for a glTF texture (decoded once per image and sampler);
    /// `None` when its image cannot be used (listed in `skipped`).
    fn texture(&mut self, t: &gltf::Texture) -> std::result::Result<Option<u32>, String> {
        let image = t.source();
        let sampler = t.sampler();
        let key = (image.index(), sampler.index());
        if let Some(&k) = self.texture_keys.get(&key) {
            return Ok(k);
        }
        let decoded = self.image(&image)?;
        let made = match decoded {
            Some((w, h, rgb)) => {
                let mut tex = Texture::new(w, h, rgb)
                    .ok_or_else(|| format!("image {}: decoded to a wrong size", image.index()))?;
                let wrap = |m: WrappingMode| match m {
                    WrappingMode::ClampToEdge => Wrap::Clamp,
                    WrappingMode::MirroredRepeat => Wrap::Mirror,
                    WrappingMode::Repeat => Wrap::Repeat,
                };
                tex.wrap_u = wrap(sampler.wrap_s());
                tex.wrap_v = wrap(sampler.wrap_t());
                tex.nearest = sampler.mag_filter() == Some(MagFilter::Nearest);
                self.textures.push(tex);
                Some((self.textures.len() - 1) as u32)
            }
            None => None,
        };
        self.texture_keys.insert(key, made);
        Ok(made)
    }

    fn image(
        &mut self,
        image: &gltf::Image,
    ) -> std::result::Result<Option<(u32, u32, Vec<u8>)>, String> {
        if let Some(d) = self.images.get(&image.index()) {
            return Ok(d.clone());
        }
        let at = format!("image {}", image.index());
        let bytes = match image.source() {
            gltf::image::Source::View { view, .. } => self.view(&view)?.to_vec(),
            gltf::image::Source::Uri { uri, .. } => {
                self.read_uri(uri).map_err(|e| format!("{at}: {e}"))?
            }
        };
        let decoded = match decode_image(&bytes) {
            Ok((w, h, rgb)) => {
                self.texture_bytes += rgb.len() as u64;
                if self.texture_bytes > MAX_TEXTURE_BYTES {
                    return Err(format!("decoded textures exceed {MAX_TEXTURE_BYTES} bytes"));
                }
                Some((w, h, rgb))
            }
            Err(e) => {
                self.skipped
                    .push(format!("{at}: {e} (drawn with its base colour)"));
                None
            }
        };
        self.images.insert(image.index(), decoded.clone());
        Ok(decoded)
    }
}

fn decode_image(bytes: &[u8]) -> std::result::Result<(u32, u32, Vec<u8>), String> {
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_TEXTURE_SIDE);
    limits.max_image_height = Some(MAX_TEXTURE_SIDE);
    limits.max_alloc = Some(2 * u64::from(MAX_TEXTURE_SIDE) * u64::from(MAX_TEXTURE_SIDE) * 4);
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?;
    reader.limits(limits);
    let img = reader.decode().map_err(|e| e.to_string())?.to_rgb8();
    let (w, h) = img.dimensions();
    Ok((w, h, img.into_raw()))
}

/// How one primitive's triangles are drawn.
struct Surface {
    factor: [f32; 3],
    unlit: bool,
    double_sided: bool,
    texture: Option<u32>,
    mirrored: bool,
}

/// The vertex triples of a primitive's triangles.
fn corners(mode: Mode, idx: &[u32]) -> Vec<[u32; 3]> {
    match mode {
        Mode::TriangleStrip => (0..idx.len().saturating_sub(2))
            .map(|k| {
                if k % 2 == 0 {
                    [idx[k], idx[k + 1], idx[k + 2]]
                } else {
                    [idx[k + 1], idx[k], idx[k + 2]]
                }
            })
            .collect(),
        Mode::TriangleFan => (1..idx.len().saturating_sub(1))
            .map(|k| [idx[0], idx[k], idx[k + 1]])
            .collect(),
        _ => idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
    }
}
