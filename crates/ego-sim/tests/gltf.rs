//! glTF scenes: the export → load round trip, the axis conversion, textured
//! and perspective-correct rendering, hostile files, and third-party assets.
#![allow(missing_docs, clippy::unwrap_used)] // test helpers unwrap like the tests do

use std::path::PathBuf;

use base64::Engine as _;
use ego_sim::{
    BodyConfig, Camera, Mesh, Pose, Renderer, Scene, UpAxis, export_glb, generate_episode,
    load_gltf,
};

fn temp_file(name: &str, bytes: &[u8]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    (dir, path)
}

fn round_trip(mesh: &Mesh) -> Mesh {
    let glb = export_glb(mesh, "test").unwrap();
    let (_dir, path) = temp_file("scene.glb", &glb);
    let loaded = load_gltf(&path, UpAxis::Y).unwrap();
    assert!(loaded.skipped.is_empty(), "{:?}", loaded.skipped);
    loaded.mesh
}

#[test]
fn export_then_load_gives_back_every_triangle_with_its_colour_and_the_floor_at_z_0() {
    for (suite, seed) in [(ego_sim::Suite::HriMulti, 3), (ego_sim::Suite::Traverse, 1)] {
        let scene = generate_episode(suite, seed, 0).unwrap().scene;
        let mesh = Mesh::build(&scene);
        let back = round_trip(&mesh);
        assert_eq!(back.tris().len(), mesh.tris().len());
        for (i, (a, b)) in mesh.tris().iter().zip(back.tris()).enumerate() {
            assert_eq!(a.v, b.v, "triangle {i}: vertices");
            assert_eq!(a.color, b.color, "triangle {i}: colour");
        }
        let (lo, _) = back.bounds().unwrap();
        assert!(
            lo[2].abs() < 1e-9,
            "{suite:?}: the floor is the lowest surface, at {}",
            lo[2]
        );
        assert_eq!(back.textures().len(), 1, "one palette texture");
    }
}

#[test]
fn the_exported_door_is_on_the_right_when_the_body_faces_it() {
    // A wall along x = 4 with a closed red door at y 0.5..1.4; the body at
    // (2, 2.5) faces +x, so the door (lower y) is on its right.
    let scene = Scene::from_json(
        r#"{"version": 1, "floor": {"min": [0, 0], "max": [6, 5]},
            "walls": [{"from": [4, 0], "to": [4, 5], "openings": [{"offset": 0.5, "width": 0.9}]}],
            "doors": [{"name": "door", "wall": 0, "opening": 0, "open": false, "color": "red"}]}"#,
        "<test>",
    )
    .unwrap();
    let back = round_trip(&Mesh::build(&scene));
    let img = Renderer::new().render(
        &back,
        &Pose::new(2.0, 2.5, 0.0),
        &Camera::default(),
        &BodyConfig::default(),
    );
    let red = |x: u32, y: u32| {
        let p = img.get_pixel(x, y).0;
        p[0] > 90 && p[1] < 40 && p[2] < 40
    };
    let (mut left, mut right) = (0, 0);
    for y in 0..480 {
        for x in 0..640 {
            if red(x, y) {
                if x < 320 { left += 1 } else { right += 1 }
            }
        }
    }
    assert!(right > 2000, "door pixels on the right: {right}");
    assert_eq!(left, 0, "door pixels on the left");
}

/// A glTF document with data URIs: one buffer, attributes given as
/// (accessor JSON, bytes) pairs in order, and a PNG texture.
fn gltf_json(
    attrs: &[(&str, &str, usize, Vec<u8>)],
    indices: &[u16],
    png: &[u8],
    material: &str,
) -> String {
    let mut bin = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut names = Vec::new();
    for (i, (name, ty, count, bytes)) in attrs.iter().enumerate() {
        views.push(format!(
            r#"{{"buffer":0,"byteOffset":{},"byteLength":{}}}"#,
            bin.len(),
            bytes.len()
        ));
        bin.extend_from_slice(bytes);
        let bounds = if *name == "POSITION" {
            let v: Vec<f32> = bytes
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            let axis = |k: usize| v.iter().skip(k).step_by(3).copied();
            let lo: Vec<f32> = (0..3)
                .map(|k| axis(k).fold(f32::INFINITY, f32::min))
                .collect();
            let hi: Vec<f32> = (0..3)
                .map(|k| axis(k).fold(f32::NEG_INFINITY, f32::max))
                .collect();
            format!(r#","min":{lo:?},"max":{hi:?}"#)
        } else {
            String::new()
        };
        accessors.push(format!(
            r#"{{"bufferView":{i},"componentType":5126,"count":{count},"type":"{ty}"{bounds}}}"#
        ));
        names.push(format!(r#""{name}":{i}"#));
    }
    let iv = attrs.len();
    views.push(format!(
        r#"{{"buffer":0,"byteOffset":{},"byteLength":{}}}"#,
        bin.len(),
        indices.len() * 2
    ));
    bin.extend(indices.iter().flat_map(|i| i.to_le_bytes()));
    accessors.push(format!(
        r#"{{"bufferView":{iv},"componentType":5123,"count":{},"type":"SCALAR"}}"#,
        indices.len()
    ));
    let b64 = |b: &[u8]| base64::engine::general_purpose::STANDARD.encode(b);
    format!(
        r#"{{"asset":{{"version":"2.0"}},"extensionsUsed":["KHR_materials_unlit"],"scene":0,"scenes":[{{"nodes":[0]}}],
        "nodes":[{{"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{{}}},"indices":{iv},"material":0}}]}}],
        "materials":[{material}],
        "textures":[{{"sampler":0,"source":0}}],
        "samplers":[{{"magFilter":9728,"minFilter":9728}}],
        "images":[{{"uri":"data:image/png;base64,{}"}}],
        "accessors":[{}],"bufferViews":[{}],
        "buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{}"}}]}}"#,
        names.join(","),
        b64(png),
        accessors.join(","),
        views.join(","),
        bin.len(),
        b64(&bin)
    )
}

fn f32s(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn png(w: u32, h: u32, rgb: Vec<u8>) -> Vec<u8> {
    let img = image::RgbImage::from_raw(w, h, rgb).unwrap();
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

const UNLIT: &str = r#"{"pbrMetallicRoughness":{"baseColorTexture":{"index":0}},"extensions":{"KHR_materials_unlit":{}}}"#;

/// Screen position of a world point seen from a level camera at the origin looking +y.
fn project(p: [f64; 3], camera: &Camera, eye_z: f64) -> (u32, u32) {
    let f = camera.focal();
    let x = f64::from(camera.width) / 2.0 + f * p[0] / p[1];
    let y = f64::from(camera.height) / 2.0 - f * (p[2] - eye_z) / p[1];
    (x as u32, y as u32)
}

#[test]
fn a_textured_quad_shows_each_texel_where_its_uvs_put_it_with_v_down_and_y_up() {
    // glTF quad at z = -2 (our y = 2), x in [-1, 1], y in [0.4, 2.4] (our z),
    // facing +z (towards the camera); uv (0, 0) at the top left.
    let pos = f32s(&[
        -1.0, 2.4, -2.0, -1.0, 0.4, -2.0, 1.0, 0.4, -2.0, 1.0, 2.4, -2.0,
    ]);
    let uv = f32s(&[0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.0]);
    let texture = png(2, 2, vec![255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255]);
    let doc = gltf_json(
        &[("POSITION", "VEC3", 4, pos), ("TEXCOORD_0", "VEC2", 4, uv)],
        &[0, 1, 2, 0, 2, 3],
        &texture,
        UNLIT,
    );
    let (_dir, path) = temp_file("quad.gltf", doc.as_bytes());
    let mesh = load_gltf(&path, UpAxis::Y).unwrap().mesh;
    assert_eq!(mesh.tris().len(), 2);
    let body = BodyConfig::default();
    let camera = Camera::default();
    let img = Renderer::new().render(
        &mesh,
        &Pose::new(0.0, 0.0, 90f64.to_radians()),
        &camera,
        &body,
    );
    let eye = body.camera_height;
    for (p, want) in [
        ([-0.5, 2.0, 1.9], [255, 0, 0]),
        ([0.5, 2.0, 1.9], [0, 255, 0]),
        ([-0.5, 2.0, 0.9], [0, 0, 255]),
        ([0.5, 2.0, 0.9], [255, 255, 255]),
    ] {
        let (x, y) = project(p, &camera, eye);
        assert_eq!(
            img.get_pixel(x, y).0,
            want,
            "at world {p:?} (pixel {x}, {y})"
        );
    }
}

#[test]
fn a_receding_floor_changes_texel_at_the_world_midpoint_not_the_screen_midpoint() {
    // A floor strip from our y = 1 to y = 9 (glTF z = -1 .. -9), red on the
    // far half (v < 0.5), blue on the near half.
    let pos = f32s(&[
        -1.0, 0.0, -9.0, -1.0, 0.0, -1.0, 1.0, 0.0, -1.0, 1.0, 0.0, -9.0,
    ]);
    let uv = f32s(&[0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.0]);
    let texture = png(1, 2, vec![255, 0, 0, 0, 0, 255]);
    let material = r#"{"doubleSided":true,"pbrMetallicRoughness":{"baseColorTexture":{"index":0}},"extensions":{"KHR_materials_unlit":{}}}"#;
    let doc = gltf_json(
        &[("POSITION", "VEC3", 4, pos), ("TEXCOORD_0", "VEC2", 4, uv)],
        &[0, 1, 2, 0, 2, 3],
        &texture,
        material,
    );
    let (_dir, path) = temp_file("floor.gltf", doc.as_bytes());
    let mesh = load_gltf(&path, UpAxis::Y).unwrap().mesh;
    let body = BodyConfig::default();
    let camera = Camera::default();
    let img = Renderer::new().render(
        &mesh,
        &Pose::new(0.0, 0.0, 90f64.to_radians()),
        &camera,
        &body,
    );
    let (x, y) = project([0.0, 5.0, 0.0], &camera, body.camera_height);
    assert_eq!(img.get_pixel(x, y - 3).0, [255, 0, 0], "just beyond y = 5");
    assert_eq!(
        img.get_pixel(x, y + 3).0,
        [0, 0, 255],
        "just short of y = 5"
    );
    // Affine interpolation would put the change at the screen midpoint of the
    // strip's ends, far below: that row is blue here.
    let (_, near) = project([0.0, 1.0, 0.0], &camera, body.camera_height);
    let (_, far) = project([0.0, 9.0, 0.0], &camera, body.camera_height);
    let mid = u32::midpoint(near.min(479), far);
    assert!(mid > y + 20);
    assert_eq!(img.get_pixel(x, mid).0, [0, 0, 255]);
}

#[test]
fn vertex_colours_and_the_base_colour_factor_tint_a_lit_surface() {
    // A triangle facing up (glTF +y → our +z), COLOR_0 pure green at every
    // vertex, base-colour factor 0.5 linear (sRGB ≈ 0.735), lit from the
    // fixed sun: 0.6 + 0.4 × cos = 0.6 + 0.4 × 0.84/|L|.
    let pos = f32s(&[-3.0, 0.0, -1.0, 3.0, 0.0, -1.0, 0.0, 0.0, -9.0]);
    let color = f32s(&[0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0]);
    let texture = png(1, 1, vec![255, 255, 255]);
    let material =
        r#"{"doubleSided":true,"pbrMetallicRoughness":{"baseColorFactor":[0.5,0.5,0.5,1]}}"#;
    let doc = gltf_json(
        &[("POSITION", "VEC3", 3, pos), ("COLOR_0", "VEC3", 3, color)],
        &[0, 1, 2],
        &texture,
        material,
    );
    let (_dir, path) = temp_file("tri.gltf", doc.as_bytes());
    let mesh = load_gltf(&path, UpAxis::Y).unwrap().mesh;
    let body = BodyConfig::default();
    let camera = Camera::default();
    let img = Renderer::new().render(
        &mesh,
        &Pose::new(0.0, 0.0, 90f64.to_radians()),
        &camera,
        &body,
    );
    let (x, y) = project([0.0, 3.0, 0.0], &camera, body.camera_height);
    let l = (0.45f64 * 0.45 + 0.3 * 0.3 + 0.84 * 0.84).sqrt();
    let want = 255.0 * 0.735_357 * (0.6 + 0.4 * 0.84 / l);
    let got = img.get_pixel(x, y).0;
    assert_eq!(got[0], 0);
    assert_eq!(got[2], 0);
    assert!(
        (f64::from(got[1]) - want).abs() <= 1.0,
        "green {} vs {want:.1}",
        got[1]
    );
}

#[test]
fn broken_and_hostile_files_are_refused_with_the_reason_and_never_panic() {
    let pos = f32s(&[-1.0, 2.4, -2.0, -1.0, 0.4, -2.0, 1.0, 0.4, -2.0]);
    let good = gltf_json(
        &[("POSITION", "VEC3", 3, pos)],
        &[0, 1, 2],
        &png(1, 1, vec![9, 9, 9]),
        UNLIT,
    );
    let cases: Vec<(String, &str)> = vec![
        (
            good.replace(
                "\"count\":3,\"type\":\"VEC3\"",
                "\"count\":4000000000,\"type\":\"VEC3\"",
            ),
            "count",
        ),
        (
            good.replace(
                "\"count\":3,\"type\":\"VEC3\"",
                "\"count\":4,\"type\":\"VEC3\"",
            ),
            "overrun",
        ),
        (
            good.replace(
                "\"count\":3,\"type\":\"SCALAR\"",
                "\"count\":0,\"type\":\"SCALAR\"",
            ),
            "count 0",
        ),
        (
            good.replace(
                "data:application/octet-stream;base64,",
                "data:application/octet-stream;base64,!!",
            ),
            "decode",
        ),
        (
            good.replace("data:application/octet-stream;base64,", "missing.bin#"),
            "missing.bin",
        ),
        (
            good.replace(
                "data:application/octet-stream;base64,",
                "http://example.com/x.bin?",
            ),
            "not a local file",
        ),
        ("{".to_string(), ""),
        (String::new(), ""),
    ];
    for (doc, needle) in cases {
        let (_dir, path) = temp_file("bad.gltf", doc.as_bytes());
        let err = load_gltf(&path, UpAxis::Y).unwrap_err().to_string();
        assert!(err.contains("bad.gltf"), "{err}");
        assert!(err.contains(needle), "expected `{needle}` in: {err}");
    }
    // Indices past the vertices.
    let doc = gltf_json(
        &[("POSITION", "VEC3", 3, f32s(&[0.0; 9]))],
        &[0, 1, 7],
        &png(1, 1, vec![9, 9, 9]),
        UNLIT,
    );
    let (_dir, path) = temp_file("idx.gltf", doc.as_bytes());
    let err = load_gltf(&path, UpAxis::Y).unwrap_err().to_string();
    assert!(
        err.contains("index 2 is 7, but there are 3 vertices"),
        "{err}"
    );
    // Every prefix and many corruptions of a real GLB: errors or loads, no panic.
    let scene = generate_episode(ego_sim::Suite::Manip, 2, 0).unwrap().scene;
    let glb = export_glb(&Mesh::build(&scene), "x").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.glb");
    for len in (0..glb.len())
        .step_by(glb.len() / 97 + 1)
        .chain([glb.len() - 1])
    {
        std::fs::write(&path, &glb[..len]).unwrap();
        assert!(
            load_gltf(&path, UpAxis::Y).is_err(),
            "a GLB cut to {len} bytes loaded"
        );
    }
    let mut rng = ego_sim::Rng::new(7);
    for _ in 0..300 {
        let mut bad = glb.clone();
        for _ in 0..4 {
            let i = (rng.next_u64() % bad.len() as u64) as usize;
            bad[i] = (rng.next_u64() & 0xff) as u8;
        }
        std::fs::write(&path, &bad).unwrap();
        let _ = load_gltf(&path, UpAxis::Y); // must return, whatever it returns
    }
}

#[test]
fn regression_shared_children_and_uris_outside_the_folder_are_refused() {
    let pos = f32s(&[-1.0, 2.4, -2.0, -1.0, 0.4, -2.0, 1.0, 0.4, -2.0]);
    let good = gltf_json(
        &[("POSITION", "VEC3", 3, pos)],
        &[0, 1, 2],
        &png(1, 1, vec![9, 9, 9]),
        UNLIT,
    );
    // Node k has node k+1 twice as its child: a walk of 2^63 visits for 64 nodes.
    let mut nodes: Vec<String> = (0..63)
        .map(|k| format!(r#"{{"children":[{0},{0}]}}"#, k + 1))
        .collect();
    nodes.push(r#"{"mesh":0}"#.into());
    let shared = good.replace(
        r#""nodes":[{"mesh":0}]"#,
        &format!(r#""nodes":[{}]"#, nodes.join(",")),
    );
    assert_ne!(shared, good);
    let t = std::time::Instant::now();
    let (_dir, path) = temp_file("shared.gltf", shared.as_bytes());
    let err = load_gltf(&path, UpAxis::Y).unwrap_err().to_string();
    assert!(err.contains("node 63: reached twice"), "{err}");
    assert!(t.elapsed().as_secs() < 10, "{:?}", t.elapsed());
    // A scene listing a node twice is the same.
    let twice = good.replace(
        r#""scenes":[{"nodes":[0]}]"#,
        r#""scenes":[{"nodes":[0,0]}]"#,
    );
    let (_dir, path) = temp_file("twice.gltf", twice.as_bytes());
    let err = load_gltf(&path, UpAxis::Y).unwrap_err().to_string();
    assert!(err.contains("node 0: reached twice"), "{err}");
    // Buffers and images name files in the document's folder or below it.
    for uri in [
        "../x.bin#",
        "/etc/hostname#",
        "sub/../../x.bin#",
        "%2Fetc%2Fhostname#",
    ] {
        let doc = good.replace("data:application/octet-stream;base64,", uri);
        let (_dir, path) = temp_file("out.gltf", doc.as_bytes());
        let err = load_gltf(&path, UpAxis::Y).unwrap_err().to_string();
        assert!(err.contains("leaves the document's folder"), "{uri}: {err}");
    }
}

/// Khronos sample models as Debian's `assimp-testmodels` package ships them
/// (`/usr/share/assimp/models/glTF2`; .ci/run installs it). Skipped when
/// absent unless `EGO_GLTF_SAMPLES_REQUIRED=1`.
fn samples() -> Option<PathBuf> {
    let dir = std::env::var_os("EGO_GLTF_SAMPLES").map_or_else(
        || PathBuf::from("/usr/share/assimp/models/glTF2"),
        PathBuf::from,
    );
    if dir.join("BoxTextured-glTF").is_dir() {
        return Some(dir);
    }
    assert!(
        std::env::var("EGO_GLTF_SAMPLES_REQUIRED").as_deref() != Ok("1"),
        "EGO_GLTF_SAMPLES_REQUIRED=1 but {} has no sample models (apt install assimp-testmodels)",
        dir.display()
    );
    eprintln!("skipped: no glTF sample models at {}", dir.display());
    None
}

fn render_box(mesh: &Mesh) -> image::RgbImage {
    // The 1 m cube at the origin, seen from 2.5 m away, looking down at it.
    let mut pose = Pose::new(-2.5, 0.0, 0.0);
    pose.pitch = (-25f64).to_radians();
    Renderer::new().render(mesh, &pose, &Camera::default(), &BodyConfig::default())
}

#[test]
fn the_khronos_textured_box_loads_from_gltf_and_glb_alike_and_shows_its_texture() {
    let Some(dir) = samples() else { return };
    let gltf = load_gltf(&dir.join("BoxTextured-glTF/BoxTextured.gltf"), UpAxis::Y).unwrap();
    let glb = load_gltf(
        &dir.join("BoxTextured-glTF-Binary/BoxTextured.glb"),
        UpAxis::Y,
    )
    .unwrap();
    let embedded = load_gltf(
        &dir.join("BoxTextured-glTF-Embedded/BoxTextured.gltf"),
        UpAxis::Y,
    )
    .unwrap();
    assert_eq!(gltf.mesh.tris().len(), 12);
    assert_eq!(gltf.mesh.textures().len(), 1);
    assert_eq!(gltf.mesh.textures()[0].size(), (211, 211));
    let (lo, hi) = gltf.mesh.bounds().unwrap();
    for k in 0..3 {
        assert!(
            (lo[k] + 0.5).abs() < 1e-6 && (hi[k] - 0.5).abs() < 1e-6,
            "{lo:?} {hi:?}"
        );
    }
    // The GLB and the embedded .gltf hold the same data (repeat wrapping);
    // the .gltf with external files samples with mirror/clamp wrapping, which
    // only changes texels at the texture's edges.
    let a = render_box(&glb.mesh);
    assert!(
        a == render_box(&embedded.mesh),
        "GLB and embedded .gltf render alike"
    );
    let b = render_box(&gltf.mesh);
    let differ = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
    assert!(
        differ < 640 * 480 / 100,
        "{differ} pixels differ between wrap modes"
    );
    // The cube fills the centre with many texture colours, not one flat colour.
    let mut colours = std::collections::HashSet::new();
    for y in 200..280 {
        for x in 280..360 {
            colours.insert(a.get_pixel(x, y).0);
        }
    }
    assert!(
        colours.len() > 20,
        "{} colours in the centre",
        colours.len()
    );
}

#[test]
fn the_khronos_broken_samples_are_refused_or_loaded_without_a_panic() {
    let Some(dir) = samples() else { return };
    let must_fail = [
        "MissingBin/BoxTextured.gltf",
        "IndexOutOfRange/IndexOutOfRange.gltf",
        "IndexOutOfRange/AllIndicesOutOfRange.gltf",
    ];
    for f in must_fail {
        let err = load_gltf(&dir.join(f), UpAxis::Y).unwrap_err().to_string();
        assert!(err.contains(f.split('/').next_back().unwrap()), "{err}");
    }
    // Every other glTF file of the package (broken ones among them): each
    // loads and renders, or is refused naming the file.
    let mut stack = vec![dir.clone()];
    let mut seen = 0;
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
            if ext != "gltf" && ext != "glb" {
                continue;
            }
            seen += 1;
            match load_gltf(&path, UpAxis::Y) {
                Ok(s) => drop(render_box(&s.mesh)),
                Err(e) => {
                    let name = path.file_name().unwrap().to_str().unwrap();
                    assert!(e.to_string().contains(name), "{e}");
                }
            }
        }
    }
    assert!(seen >= 20, "only {seen} sample files");
}
