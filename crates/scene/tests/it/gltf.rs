//! The glTF importer: the shared Blender export of `base` against the
//! built-in scene (numbers and a render), the assimp test models, bad input
//! made from real files, and mutated files that must never panic.

use crate::common;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicUsize;

use lightmesh_core::accel::SceneAccel;
use lightmesh_core::film::{Film, linear_to_srgb};
use lightmesh_core::glam::Vec3;
use lightmesh_core::integrator::{RenderSettings, render};
use lightmesh_core::scene::{Filter, LightKind, Scene, Shape, Wrap};
use lightmesh_scene::gltf::{load_gltf, parse_gltf};
use lightmesh_scene::{ImportOptions, Imported, LightUnits, SceneError, builtin};
use serde_json::{Value, json};

fn base_glb() -> PathBuf {
    common::reference_model("base-blender.glb")
}

fn load(path: &Path) -> Imported {
    load_gltf(path, &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

fn triangles(i: &Imported) -> usize {
    i.objects
        .iter()
        .map(|o| match &o.shape {
            Shape::Mesh(m) => m.indices.len(),
            Shape::Sphere(_) => 0,
        })
        .sum()
}

/// Asserts the error's message contains every one of `parts`.
fn check(e: &SceneError, parts: &[&str]) {
    let msg = e.to_string();
    for p in parts {
        assert!(msg.contains(p), "{msg:?} does not mention {p:?}");
    }
}

fn has_warning(i: &Imported, part: &str) -> bool {
    i.warnings.iter().any(|w| w.contains(part))
}

// ---------------------------------------------------------------------------
// GLB and temporary folders

/// The JSON and BIN chunks of a GLB.
fn glb_parts(bytes: &[u8]) -> (Value, Vec<u8>) {
    let word = |k: usize| u32::from_le_bytes(bytes[k..k + 4].try_into().unwrap()) as usize;
    let json_len = word(12);
    let json: Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    let bin_start = 20 + json_len;
    let bin = if bin_start + 8 <= bytes.len() {
        let n = word(bin_start);
        bytes[bin_start + 8..bin_start + 8 + n].to_vec()
    } else {
        Vec::new()
    };
    (json, bin)
}

fn make_glb(json: &Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while b.len() % 4 != 0 {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + if b.is_empty() { 0 } else { 8 + b.len() };
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    if !b.is_empty() {
        out.extend_from_slice(&(b.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&b);
    }
    out
}

/// A folder under the system's temporary folder, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        static COUNT: AtomicUsize = AtomicUsize::new(0);
        let n = COUNT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir =
            std::env::temp_dir().join(format!("lightmesh-gltf-{}-{name}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.0.join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, bytes).unwrap();
        p
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// `base-blender.glb` as a `.gltf` with its buffer in `scene.bin`, after
/// `edit` changed the JSON and the buffer. Returns the `.gltf`'s path.
fn base_as_gltf(dir: &TempDir, edit: impl FnOnce(&mut Value, &mut Vec<u8>)) -> PathBuf {
    let (mut json, mut bin) = glb_parts(&std::fs::read(base_glb()).unwrap());
    json["buffers"][0]["uri"] = json!("scene.bin");
    edit(&mut json, &mut bin);
    dir.write("scene.bin", &bin);
    dir.write("scene.gltf", &serde_json::to_vec_pretty(&json).unwrap())
}

fn load_err(path: &Path) -> SceneError {
    match load_gltf(path, &ImportOptions::default()) {
        Ok(_) => panic!("{} was accepted", path.display()),
        Err(e) => e,
    }
}

/// Byte offset in the BIN chunk of element `k` of `accessors[a]`.
fn element_offset(json: &Value, a: usize, k: usize, size: usize) -> usize {
    let acc = &json["accessors"][a];
    let view = &json["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
    let stride = view["byteStride"].as_u64().map_or(size, |s| s as usize);
    view["byteOffset"].as_u64().unwrap_or(0) as usize
        + acc["byteOffset"].as_u64().unwrap_or(0) as usize
        + k * stride
}

// ---------------------------------------------------------------------------
// The Blender export of `base`

#[test]
fn base_blender_has_the_base_scene_contents() {
    let imported = load(&base_glb());
    assert_eq!(imported.objects.len(), 6);
    assert!(imported.warnings.is_empty(), "{:?}", imported.warnings);
    let names: Vec<&str> = imported.objects.iter().map(|o| o.name.as_str()).collect();
    for n in ["ground", "mirror_sphere", "red_sphere", "green_box"] {
        assert!(names.contains(&n), "{names:?}");
    }
    // Every object is one mesh with normals (UV spheres of 96 x 48 faces).
    assert!(imported.objects.iter().all(|o| match &o.shape {
        Shape::Mesh(m) => m.normals.is_some(),
        Shape::Sphere(_) => false,
    }));

    // Lights: Blender writes 683 W/sr per W/sr, the note says so.
    assert_eq!(imported.lights.len(), 3);
    let want = [
        (Vec3::new(4.0, 7.0, 5.0), 160.0, Vec3::new(1.0, 0.95, 0.85)),
        (Vec3::new(-6.0, 5.0, 3.0), 70.0, Vec3::new(0.55, 0.65, 1.0)),
        (Vec3::new(2.0, 6.0, -6.0), 70.0, Vec3::new(1.0, 0.75, 0.5)),
    ];
    for (l, (p, i, c)) in imported.lights.iter().zip(want) {
        assert_eq!(l.kind, LightKind::Point);
        assert!(
            (l.position - p).abs().max_element() < 1e-5,
            "{}",
            l.position
        );
        assert!((l.intensity - i).abs() < 1e-3, "{}", l.intensity);
        assert!((l.color - c).abs().max_element() < 1e-6, "{}", l.color);
        assert_eq!(l.range, None);
    }
    assert!(
        imported
            .notes
            .iter()
            .any(|n| n.contains("Blender's exporter") && n.contains("683")),
        "{:?}",
        imported.notes
    );

    // The camera of base.json: 60 degrees at 4:3, from (0, 3.2, 9.5)
    // toward (0, 0.9, 0).
    assert_eq!(imported.cameras.len(), 1);
    let c = &imported.cameras[0];
    assert_eq!(c.name, "cam");
    let cam = &c.camera;
    assert!((cam.hfov_deg - 60.0).abs() < 0.01, "{}", cam.hfov_deg);
    assert_eq!((cam.width, cam.height), (960, 720));
    assert!(
        (cam.position - Vec3::new(0.0, 3.2, 9.5))
            .abs()
            .max_element()
            < 1e-5
    );
    let dir = (cam.look_at - cam.position).normalize();
    let want = (Vec3::new(0.0, 0.9, 0.0) - cam.position).normalize();
    assert!(dir.dot(want) > 0.999_999, "{dir} vs {want}");
    assert!(cam.up.dot(Vec3::Y) > 0.97, "{}", cam.up);

    // Other unit conventions.
    let raw = load_gltf(
        &base_glb(),
        &ImportOptions {
            light_units: LightUnits::Raw,
        },
    )
    .unwrap();
    assert!((raw.lights[0].intensity - 109_280.0).abs() < 0.1);
}

/// The Principled materials as exported map back to `base`'s Whitted
/// materials: `ks` and `kr` to 1e-3, `n` to 1%, except the mirror, whose
/// roughness 0.05 (what Blender's Principled BSDF needs to look like a
/// mirror) gives n = 2 / 0.05^2 - 2 = 798, where `base` has 100.
#[test]
fn base_blender_materials_map_to_base() {
    let imported = load(&base_glb());
    let base = builtin("base").unwrap();
    assert_eq!(imported.materials.len(), 6);
    for m in &imported.materials {
        let want = base
            .materials
            .iter()
            .find(|b| b.name == m.name)
            .unwrap_or_else(|| panic!("base has no material {:?}", m.name));
        assert!(
            (m.albedo - want.albedo).abs().max_element() < 1e-3,
            "{}: albedo {} vs {}",
            m.name,
            m.albedo,
            want.albedo
        );
        assert!(
            (m.ks - want.ks).abs() < 1e-3,
            "{}: ks {} vs {}",
            m.name,
            m.ks,
            want.ks
        );
        assert!(
            (m.kr - want.kr).abs() < 2.5e-3,
            "{}: kr {} vs {}",
            m.name,
            m.kr,
            want.kr
        );
        let want_n = if m.name == "mirror" { 798.0 } else { want.n };
        assert!(
            (m.n - want_n).abs() <= 0.01 * want_n,
            "{}: n {} vs {}",
            m.name,
            m.n,
            want_n
        );
        assert!(m.albedo_texture.is_none());
    }
    let mirror = imported
        .materials
        .iter()
        .find(|m| m.name == "mirror")
        .unwrap();
    // kr = 0.8 (1 - 0.05^2).
    assert!((mirror.kr - 0.798).abs() < 1e-4, "{}", mirror.kr);
}

fn render_at(scene: &mut Scene, width: u32, height: u32) -> Film {
    scene.camera.width = width;
    scene.camera.height = height;
    scene.validate().unwrap();
    let accel = SceneAccel::build(scene);
    render(scene, &accel, &RenderSettings::default())
        .unwrap()
        .film
}

/// The imported scene renders like the built-in `base` (RRTA, 160 x 120).
///
/// They differ where they must: the spheres are UV spheres of 96 x 48 faces
/// with interpolated normals instead of analytic ones (silhouettes and
/// highlights move by a fraction of a pixel), and the mirror's Phong
/// exponent is 798 instead of 100 (a smaller highlight). Measured on sRGB
/// values in [0, 1], the largest channel difference per pixel: mean 0.00028,
/// 99.79% of the 19200 pixels within 0.02 (40 outside, 8 of them above 0.2:
/// silhouette pixels that flip between a sphere and what lies behind it),
/// the largest 0.32. The bounds leave room for a few more flipped pixels on
/// another CPU: mean below 0.001 (3.5 times the measured), at least 99.5%
/// of the pixels within 0.02 (96 outside, 2.4 times the measured).
#[test]
fn base_blender_renders_like_base() {
    let mut imported = load(&base_glb())
        .into_scene("base-blender.glb", "base-blender", None)
        .unwrap()
        .scene;
    let mut base = builtin("base").unwrap();
    let (w, h) = (160, 120);
    let a = render_at(&mut imported, w, h);
    let b = render_at(&mut base, w, h);
    let mut sum = 0.0f64;
    let mut close = 0usize;
    let mut worst = 0.0f32;
    let mut brightness = 0.0f64;
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        let d = (p.to_array())
            .iter()
            .zip(q.to_array())
            .map(|(&x, y)| (linear_to_srgb(x) - linear_to_srgb(y)).abs())
            .fold(0.0, f32::max);
        sum += d as f64;
        brightness += linear_to_srgb(q.y) as f64;
        worst = worst.max(d);
        if d <= 0.02 {
            close += 1;
        }
    }
    let n = (w * h) as f64;
    let mean = sum / n;
    let share = close as f64 / n;
    println!(
        "mean {mean:.5}, within 0.02: {:.2}%, worst {worst:.3}",
        100.0 * share
    );
    // Not a comparison of two black images.
    assert!(
        brightness / n > 0.2,
        "base renders dark: {}",
        brightness / n
    );
    assert!(mean < 0.001, "mean sRGB difference {mean}");
    assert!(
        share >= 0.995,
        "only {:.2}% of the pixels within 0.02",
        100.0 * share
    );
}

// ---------------------------------------------------------------------------
// Lights, textures and URIs, made from the Blender export

/// A glTF 1.0 file (objects where 2.0 has arrays) is named as such, not
/// reported as a type error in its middle.
#[test]
fn gltf_1_is_named() {
    let e = parse_gltf(
        br#"{"asset": {"version": "1.0"}, "meshes": {"truck": {"primitives": []}}}"#,
        "old.gltf",
        None,
        &ImportOptions::default(),
    )
    .unwrap_err();
    check(
        &e,
        &["old.gltf", "glTF 1.0 is not supported", "only glTF 2.0"],
    );
}

/// A value outside what an extension allows is warned about, naming the
/// element: KHR_materials_ior below 1 (other than 0).
#[test]
fn an_ior_below_one_is_warned_about() {
    let dir = TempDir::new("ior");
    let path = base_as_gltf(&dir, |json, _| {
        json["materials"][0]["extensions"]["KHR_materials_ior"] = json!({"ior": 0.5});
        let used = json["extensionsUsed"]
            .as_array()
            .cloned()
            .unwrap_or_default();
        let mut used = used;
        used.push(json!("KHR_materials_ior"));
        json["extensionsUsed"] = json!(used);
    });
    let imported = load(&path);
    assert!(
        has_warning(&imported, "materials[0]: KHR_materials_ior 0.5 is below 1"),
        "{:?}",
        imported.warnings
    );
}

/// What the specification allows is read: `extras` of any JSON type, and a
/// relative URI with a colon after its first segment (`./a:b.bin`).
#[test]
fn extras_of_any_type_and_colons_in_relative_uris() {
    let dir = TempDir::new("extras");
    let plain = load(&base_as_gltf(&dir, |_, _| {}));
    let dir = TempDir::new("extras2");
    let (mut json, bin) = glb_parts(&std::fs::read(base_glb()).unwrap());
    json["buffers"][0]["uri"] = json!("./a:b.bin");
    json["asset"]["extras"] = json!([1, "two", null]);
    json["nodes"][0]["extras"] = json!(5);
    json["materials"][0]["extras"] = json!("a note");
    json["scenes"][0]["extras"] = json!(null);
    dir.write("a:b.bin", &bin);
    let path = dir.write("scene.gltf", &serde_json::to_vec_pretty(&json).unwrap());
    let read = load(&path);
    assert_eq!(read.objects, plain.objects);
}

/// Spot and directional lights in the photometric units of a file that
/// Blender did not write; a spot of equal cone angles is nudged apart, with
/// a warning.
#[test]
fn spot_and_directional_lights() {
    let dir = TempDir::new("lights");
    let path = base_as_gltf(&dir, |json, _| {
        json["asset"]["generator"] = json!("a test");
        json["extensions"]["KHR_lights_punctual"]["lights"] = json!([
            {"type": "spot", "intensity": 683.0, "range": 20.0,
             "spot": {"innerConeAngle": 0.5, "outerConeAngle": 0.5}},
            {"type": "directional", "intensity": 1366.0, "color": [1, 0.5, 0.25]},
            {"type": "point", "intensity": 6830.0}
        ]);
    });
    let imported = load(&path);
    let [spot, sun, point] = &imported.lights[..] else {
        panic!("{:?}", imported.lights)
    };
    // The nodes are rotated -90 degrees about X: -Z becomes -Y.
    match spot.kind {
        LightKind::Spot {
            direction,
            inner_cone,
            outer_cone,
        } => {
            assert!(
                (direction - Vec3::NEG_Y).abs().max_element() < 1e-5,
                "{direction}"
            );
            assert!(
                inner_cone < outer_cone && outer_cone == 0.5,
                "{inner_cone} {outer_cone}"
            );
            assert!(inner_cone > 0.49);
        }
        k => panic!("{k:?}"),
    }
    // Equal angles are out of the specification's range: said, not silent.
    assert!(
        has_warning(
            &imported,
            "innerConeAngle 0.5 and outerConeAngle 0.5 are outside"
        ),
        "{:?}",
        imported.warnings
    );
    assert!((spot.intensity - 1.0).abs() < 1e-6);
    assert_eq!(spot.range, Some(20.0));
    assert!(
        matches!(sun.kind, LightKind::Directional { direction } if (direction - Vec3::NEG_Y).length() < 1e-5)
    );
    assert!((sun.intensity - 2.0).abs() < 1e-6, "lux / 683");
    assert_eq!(sun.color, Vec3::new(1.0, 0.5, 0.25));
    assert!((point.intensity - 10.0).abs() < 1e-5);
    assert!(
        imported
            .notes
            .iter()
            .any(|n| n.contains("photometric") && n.contains("683")),
        "{:?}",
        imported.notes
    );
    let scene = imported
        .into_scene("lights.gltf", "lights", None)
        .unwrap()
        .scene;
    scene.validate().unwrap();

    // Blender's convention leaves the sun as written.
    let blender = load_gltf(
        &path,
        &ImportOptions {
            light_units: LightUnits::Blender,
        },
    )
    .unwrap();
    assert!((blender.lights[1].intensity - 1366.0).abs() < 1e-3);
    assert!((blender.lights[0].intensity - 1.0).abs() < 1e-6);
}

/// A PNG and a JPEG as base colour textures: sRGB decoded to linear, the
/// sampler's filter and wrap modes kept, one texture shared by the
/// materials that use it.
#[test]
fn base_colour_textures() {
    let dir = TempDir::new("textures");
    let mut png = image::RgbImage::new(2, 1);
    png.put_pixel(0, 0, image::Rgb([255, 128, 0]));
    png.put_pixel(1, 0, image::Rgb([0, 64, 255]));
    png.save(dir.0.join("tex.png")).unwrap();
    image::RgbImage::from_pixel(8, 8, image::Rgb([200, 100, 50]))
        .save(dir.0.join("photo.jpg"))
        .unwrap();
    let path = base_as_gltf(&dir, |json, _| {
        json["images"] = json!([{"uri": "tex.png"}, {"uri": "photo.jpg"}]);
        json["samplers"] = json!([{"magFilter": 9728, "wrapS": 33071, "wrapT": 33648}]);
        json["textures"] = json!([{"source": 0, "sampler": 0}, {"source": 1}]);
        json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
        json["materials"][1]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
        json["materials"][2]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 1});
    });
    let imported = load(&path);
    // Blender's meshes here have no TEXCOORD_0.
    assert!(
        has_warning(&imported, "without TEXCOORD_0"),
        "{:?}",
        imported.warnings
    );
    let find = |name: &str| imported.materials.iter().find(|m| m.name == name).unwrap();
    let t = find("ground").albedo_texture.clone().unwrap();
    assert_eq!((t.width, t.height), (2, 1));
    assert_eq!(t.filter, Filter::Nearest);
    assert_eq!(
        (t.wrap_u, t.wrap_v),
        (Wrap::ClampToEdge, Wrap::MirroredRepeat)
    );
    let srgb = |v: f32| lightmesh_core::film::srgb_to_linear(v / 255.0);
    let want = [
        Vec3::new(1.0, srgb(128.0), 0.0),
        Vec3::new(0.0, srgb(64.0), 1.0),
    ];
    for (got, want) in t.texels.iter().zip(want) {
        assert!((*got - want).abs().max_element() < 1e-6, "{got} vs {want}");
    }
    let shared = find("mirror").albedo_texture.clone().unwrap();
    assert!(std::sync::Arc::ptr_eq(&t, &shared));
    let jpeg = find("red").albedo_texture.clone().unwrap();
    assert_eq!(
        (jpeg.width, jpeg.height, jpeg.filter),
        (8, 8, Filter::Linear)
    );
    let c = jpeg.texels[27];
    let want = Vec3::new(srgb(200.0), srgb(100.0), srgb(50.0));
    assert!((c - want).abs().max_element() < 0.02, "{c} vs {want}");
}

/// Data URIs hold the same buffer as the BIN chunk; a file with nothing in
/// it imports as nothing.
#[test]
fn data_uris_and_empty_files() {
    use base64::Engine;
    let bytes = std::fs::read(base_glb()).unwrap();
    let (mut json, bin) = glb_parts(&bytes);
    json["buffers"][0]["uri"] = json!(format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    ));
    let text = serde_json::to_vec(&json).unwrap();
    let a = parse_gltf(&text, "data.gltf", None, &ImportOptions::default()).unwrap();
    let b = load(&base_glb());
    assert_eq!(a.objects, b.objects);

    let empty = parse_gltf(
        br#"{"asset": {"version": "2.0"}}"#,
        "empty.gltf",
        None,
        &ImportOptions::default(),
    )
    .unwrap();
    assert!(empty.objects.is_empty() && empty.warnings.is_empty());
}

// ---------------------------------------------------------------------------
// Bad input made from the Blender export

#[test]
fn truncated_and_foreign_glb_is_refused() {
    let bytes = std::fs::read(base_glb()).unwrap();
    let parse = |b: &[u8]| parse_gltf(b, "bad.glb", None, &ImportOptions::default()).unwrap_err();
    let e = parse(&bytes[..bytes.len() - 1000]);
    assert!(matches!(e, SceneError::Parse { .. }));
    check(&e, &["bad.glb", "truncated GLB", "496384"]);
    check(&parse(&bytes[..7]), &["truncated GLB", "12-byte header"]);
    let mut wrong = bytes.clone();
    wrong[..4].copy_from_slice(b"glTX");
    check(&parse(&wrong), &["bad.glb", "not glTF"]);
    // A header that agrees with the truncation: the JSON chunk is cut.
    let mut cut = bytes[..1000].to_vec();
    cut[8..12].copy_from_slice(&1000u32.to_le_bytes());
    check(&parse(&cut), &["malformed GLB", "JSON chunk"]);
    // A BIN chunk shorter than the buffer's byteLength.
    let (json, bin) = glb_parts(&bytes);
    let short = make_glb(&json, &bin[..bin.len() / 2]);
    check(
        &parse(&short),
        &["buffers[0]", "BIN chunk", "fewer than its byteLength"],
    );
}

#[test]
fn accessors_outside_their_data_are_refused() {
    let dir = TempDir::new("accessors");
    // Elements beyond the end of the view.
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["accessors"][0]["byteOffset"] = json!(40)
    }));
    check(
        &e,
        &[
            "scene.gltf",
            "meshes[0].primitives[0]",
            "POSITION (accessors[0])",
            "do not fit",
            "bufferViews[0]",
        ],
    );
    // A view beyond the end of the buffer.
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["bufferViews"][1]["byteOffset"] = json!(10_000_000)
    }));
    check(
        &e,
        &[
            "NORMAL (accessors[1])",
            "bufferViews[1]",
            "goes beyond",
            "buffers[0]",
        ],
    );
    // A huge declared count allocates nothing: over the limit, and under
    // it but beyond the data.
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["accessors"][0]["count"] = json!(4_000_000_000u64)
    }));
    check(&e, &["accessors[0]", "count 4000000000 exceeds the limit"]);
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["accessors"][2]["count"] = json!(200_000_000u64)
    }));
    check(
        &e,
        &["indices (accessors[2])", "200000000 elements", "do not fit"],
    );
    // The wrong type.
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["accessors"][0]["type"] = json!("VEC2")
    }));
    check(
        &e,
        &[
            "POSITION (accessors[0])",
            "is VEC2 of floats, expected VEC3 of floats",
        ],
    );
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["accessors"][2]["componentType"] = json!(5126)
    }));
    check(
        &e,
        &["indices (accessors[2])", "expected SCALAR of unsigned"],
    );
    // A dangling index.
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = json!(99)
    }));
    check(
        &e,
        &["meshes[0].primitives[0]", "accessors[99] does not exist"],
    );
}

#[test]
fn bad_vertex_data_is_refused() {
    let dir = TempDir::new("vertices");
    let e = load_err(&base_as_gltf(&dir, |json, bin| {
        let k = element_offset(json, 2, 0, 2);
        bin[k..k + 2].copy_from_slice(&60000u16.to_le_bytes());
    }));
    check(
        &e,
        &[
            "meshes[0].primitives[0]",
            "indices (accessors[2])",
            "60000",
            "not below the vertex count 4",
        ],
    );
    let e = load_err(&base_as_gltf(&dir, |json, bin| {
        let k = element_offset(json, 0, 0, 12);
        bin[k..k + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    }));
    check(&e, &["meshes[0].primitives[0]: POSITION[0] is not finite"]);
}

#[test]
fn missing_and_outside_files_are_refused() {
    let dir = TempDir::new("uris");
    let path = base_as_gltf(&dir, |_, _| {});
    std::fs::remove_file(dir.0.join("scene.bin")).unwrap();
    check(
        &load_err(&path),
        &["scene.gltf", "buffers[0]", "scene.bin", "file not found"],
    );

    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["images"] = json!([{"uri": "missing.png"}]);
        json["textures"] = json!([{"source": 0}]);
        json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
    }));
    check(&e, &["images[0]", "missing.png", "file not found"]);
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["images"] = json!([{"uri": "scene.bin"}]);
        json["textures"] = json!([{"source": 0}]);
        json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
    }));
    check(&e, &["images[0]", "neither PNG nor JPEG"]);

    for (uri, part) in [
        ("../outside.bin", "leaves the scene's folder"),
        (
            "/etc/hostname",
            "not a relative path inside the scene's folder",
        ),
        (
            "http://example.com/scene.bin",
            "not a relative path inside the scene's folder",
        ),
        (
            "file:///etc/hostname",
            "not a relative path inside the scene's folder",
        ),
    ] {
        let e = load_err(&base_as_gltf(&dir, |json, _| {
            json["buffers"][0]["uri"] = json!(uri)
        }));
        check(&e, &["buffers[0]", part]);
    }
    // Without a folder, no external file at all.
    let (mut json, _) = glb_parts(&std::fs::read(base_glb()).unwrap());
    json["buffers"][0]["uri"] = json!("scene.bin");
    let text = serde_json::to_vec(&json).unwrap();
    let e = parse_gltf(&text, "fuzz.gltf", None, &ImportOptions::default()).unwrap_err();
    check(&e, &["buffers[0]", "\"scene.bin\" refused"]);
}

#[test]
fn bad_structure_is_refused() {
    let dir = TempDir::new("structure");
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["extensionsRequired"] = json!(["KHR_lights_punctual", "KHR_draco_mesh_compression"])
    }));
    check(
        &e,
        &[
            "extensionsRequired[1]",
            "requires KHR_draco_mesh_compression",
        ],
    );
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["nodes"][1]["children"] = json!([1])
    }));
    check(&e, &["nodes[1]", "cycle"]);
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["nodes"][1]["children"] = json!([2])
    }));
    check(&e, &["nodes[2]", "reached twice"]);
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["nodes"][1]["children"] = json!([70])
    }));
    check(&e, &["nodes[1].children[0]", "nodes[70] does not exist"]);
    let e = load_err(&base_as_gltf(&dir, |json, _| json["scene"] = json!(3)));
    check(&e, &["scene", "scenes[3] does not exist"]);
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["asset"]["version"] = json!("1.0")
    }));
    check(&e, &["asset.version", "not supported"]);
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["materials"][0]["pbrMetallicRoughness"]["roughnessFactor"] = json!(1e300)
    }));
    check(
        &e,
        &[
            "materials[0].pbrMetallicRoughness.roughnessFactor",
            "not finite",
        ],
    );
    // Malformed JSON names the line and column.
    let path = base_as_gltf(&dir, |_, _| {});
    let mut text = std::fs::read_to_string(&path).unwrap();
    text.insert(text.find("\"nodes\"").unwrap(), '@');
    std::fs::write(&path, text).unwrap();
    let e = load_err(&path);
    assert!(
        matches!(
            e,
            SceneError::Parse {
                location: Some(_),
                ..
            }
        ),
        "{e}"
    );
}

// ---------------------------------------------------------------------------
// The assimp test models

const ASSIMP: &str = "/usr/share/assimp/models/glTF2";

/// The assimp test models' folder, or `None` (with a message) where the
/// Debian package `assimp-testmodels` is not installed; CI installs it and
/// sets `LIGHTMESH_REQUIRE_ASSIMP=1`, which turns the skip into a failure.
fn assimp() -> Option<PathBuf> {
    let dir = PathBuf::from(ASSIMP);
    if dir.is_dir() {
        return Some(dir);
    }
    assert!(
        std::env::var_os("LIGHTMESH_REQUIRE_ASSIMP").is_none_or(|v| v == "0"),
        "LIGHTMESH_REQUIRE_ASSIMP is set but {ASSIMP} is missing (install assimp-testmodels)"
    );
    eprintln!("skipped: {ASSIMP} is missing (the Debian package assimp-testmodels)");
    None
}

#[test]
fn assimp_textured_boxes() {
    let Some(dir) = assimp() else { return };
    let mut texels = Vec::new();
    for (f, wrap) in [
        (
            "BoxTextured-glTF/BoxTextured.gltf",
            (Wrap::MirroredRepeat, Wrap::ClampToEdge),
        ),
        (
            "BoxTextured-glTF-Binary/BoxTextured.glb",
            (Wrap::Repeat, Wrap::Repeat),
        ),
        (
            "BoxTextured-glTF-Embedded/BoxTextured.gltf",
            (Wrap::Repeat, Wrap::Repeat),
        ),
    ] {
        let i = load(&dir.join(f));
        assert_eq!((i.objects.len(), triangles(&i)), (1, 12), "{f}");
        assert!(i.warnings.is_empty(), "{f}: {:?}", i.warnings);
        let Shape::Mesh(mesh) = &i.objects[0].shape else {
            unreachable!()
        };
        assert!(mesh.uvs.is_some() && mesh.normals.is_some(), "{f}");
        let t = i.materials[0].albedo_texture.clone().expect(f);
        assert_eq!(
            (t.width, t.height, t.filter),
            (211, 211, Filter::Linear),
            "{f}"
        );
        assert_eq!((t.wrap_u, t.wrap_v), wrap, "{f}");
        texels.push(t.texels.clone());
    }
    // The same image through a file, the BIN chunk and a data URI.
    assert!(texels.windows(2).all(|w| w[0] == w[1]));

    let i = load(&dir.join("BoxTexcoords-glTF/boxTexcoords.gltf"));
    assert_eq!(triangles(&i), 12);
    assert!(i.materials[0].albedo_texture.is_some());
    assert!(has_warning(&i, "TEXCOORD_1"), "{:?}", i.warnings);
    assert!(
        has_warning(&i, "metallic-roughness textures"),
        "{:?}",
        i.warnings
    );

    let i = load(&dir.join("BoxTextured-glTF-pbrSpecularGlossiness/BoxTextured.gltf"));
    assert!(
        has_warning(&i, "KHR_materials_pbrSpecularGlossiness"),
        "{:?}",
        i.warnings
    );
    // Zero normals load; the renderer falls back to face normals there.
    let i = load(&dir.join("BoxBadNormals-glTF-Binary/BoxBadNormals.glb"));
    assert_eq!(triangles(&i), 12);
}

#[test]
fn assimp_engine_keeps_its_instances() {
    let Some(dir) = assimp() else { return };
    let i = load(&dir.join("2CylinderEngine-glTF-Binary/2CylinderEngine.glb"));
    assert_eq!(i.objects.len(), 115);
    assert_eq!(triangles(&i), 121_496);
    assert_eq!(i.materials.len(), 34);
    assert_eq!(i.cameras.len(), 1);
    let meshes: std::collections::HashSet<*const _> = i
        .objects
        .iter()
        .map(|o| match &o.shape {
            Shape::Mesh(m) => std::sync::Arc::as_ptr(m),
            Shape::Sphere(_) => unreachable!(),
        })
        .collect();
    assert!(meshes.len() < 80, "{} meshes for 115 objects", meshes.len());
    let scene = i.into_scene("engine", "engine", None).unwrap().scene;
    scene.validate().unwrap();
}

#[test]
fn assimp_cameras_skins_and_transforms() {
    let Some(dir) = assimp() else { return };
    let i = load(&dir.join("cameras/Cameras.gltf"));
    assert_eq!(i.cameras.len(), 1);
    let c = &i.cameras[0];
    assert_eq!(c.name, "camera 0");
    assert_eq!((c.camera.width, c.camera.height), (960, 960));
    assert!((c.camera.hfov_deg - 0.7f32.to_degrees()).abs() < 1e-3);
    assert!((c.camera.position - Vec3::new(0.5, 0.5, 3.0)).length() < 1e-6);
    assert!(
        has_warning(&i, "orthographic cameras: 1 skipped"),
        "{:?}",
        i.warnings
    );

    let i = load(&dir.join("simple_skin/simple_skin.gltf"));
    assert_eq!(triangles(&i), 8);
    assert!(has_warning(&i, "skins: 1 ignored"), "{:?}", i.warnings);
    // Its animation turns a joint: played, but with no visible effect.
    assert!(has_warning(&i, "animated skin joints"), "{:?}", i.warnings);

    let i = load(&dir.join("glTF-Sample-Models/AnimatedMorphCube-glTF/AnimatedMorphCube.gltf"));
    assert_eq!(triangles(&i), 12);
    assert!(has_warning(&i, "morph targets"), "{:?}", i.warnings);

    let i = load(&dir.join("textureTransform/TextureTransformTest.gltf"));
    assert_eq!(i.objects.len(), 12);
    assert!(has_warning(&i, "KHR_texture_transform"), "{:?}", i.warnings);
    let t = i.materials[0].albedo_texture.clone().unwrap();
    assert_eq!((t.wrap_u, t.wrap_v), (Wrap::ClampToEdge, Wrap::ClampToEdge));

    let i = load(&dir.join("ClearCoat-glTF/ClearCoatTest.gltf"));
    assert!(
        has_warning(&i, "KHR_materials_clearcoat"),
        "{:?}",
        i.warnings
    );
    assert!(has_warning(&i, "normal textures"), "{:?}", i.warnings);

    // A texture on TEXCOORD_1 only, beside textured meshes (assimp issue 3269).
    let i = load(&dir.join("issue_3269/texcoord_crash.gltf"));
    assert_eq!(i.objects.len(), 5);
    assert!(has_warning(&i, "TEXCOORD_1"), "{:?}", i.warnings);

    // A KHR_texture_transform that is not an object: the extension is
    // ignored, so its schema error is too.
    let i = load(&dir.join("wrongTypes/badExtension.gltf"));
    assert!(has_warning(&i, "KHR_texture_transform"), "{:?}", i.warnings);
}

/// glTF-Asset-Generator's primitive modes: the triangle modes (lists,
/// strips, fans, with and without indices of each size) all give the same
/// square of two triangles facing the same way; points and lines give
/// nothing, with a warning.
#[test]
fn assimp_primitive_modes() {
    let Some(dir) = assimp() else { return };
    let dir = dir.join("glTF-Asset-Generator/Mesh_PrimitiveMode");
    let mut reference: Option<(f32, Vec3)> = None;
    for k in 0..16 {
        let i = load(&dir.join(format!("Mesh_PrimitiveMode_{k:02}.gltf")));
        if matches!(k, 0..=3 | 7..=10) {
            assert!(i.objects.is_empty(), "{k}");
            assert!(
                has_warning(&i, "points and lines: 1 primitives skipped"),
                "{k}: {:?}",
                i.warnings
            );
            continue;
        }
        assert_eq!(triangles(&i), 2, "{k}");
        let o = &i.objects[0];
        let Shape::Mesh(m) = &o.shape else {
            unreachable!()
        };
        let mut area = 0.0;
        let mut normal = Vec3::ZERO;
        for t in 0..2 {
            let [a, b, c] = m
                .triangle(t)
                .map(|p| o.world_from_object.transform_point3(p));
            let n = (b - a).cross(c - a);
            area += n.length() / 2.0;
            normal += n.normalize();
        }
        let got = (area, normal.normalize());
        let (a, n) = *reference.get_or_insert(got);
        assert!(
            (got.0 - a).abs() < 1e-5 && got.1.dot(n) > 0.9999,
            "{k}: {got:?} vs {a} {n}"
        );
    }
}

#[test]
fn assimp_incomplete_arrays_are_drawn_as_far_as_they_go() {
    let Some(dir) = assimp() else { return };
    // Unused buffer views beyond the buffer are not read; triangle lists of
    // 35 vertices or indices lose their incomplete last triangle; lines are
    // skipped.
    let i = load(&dir.join("IncorrectVertexArrays/Cube.gltf"));
    let counts: Vec<usize> = i
        .objects
        .iter()
        .map(|o| match &o.shape {
            Shape::Mesh(m) => m.indices.len(),
            Shape::Sphere(_) => 0,
        })
        .collect();
    assert_eq!(counts, [12, 11, 12, 11]);
    assert!(has_warning(&i, "not a multiple of 3"), "{:?}", i.warnings);
    assert!(
        has_warning(&i, "points and lines: 4 primitives skipped"),
        "{:?}",
        i.warnings
    );
}

#[test]
fn assimp_broken_files_are_refused() {
    let Some(dir) = assimp() else { return };
    let cases: [(&str, &[&str]); 14] = [
        (
            "IndexOutOfRange/IndexOutOfRange.gltf",
            &[
                "meshes[0].primitives[0]",
                "= 255 is not below the vertex count 24",
            ],
        ),
        (
            "IndexOutOfRange/AllIndicesOutOfRange.gltf",
            &["meshes[0].primitives[0]", "not below the vertex count 24"],
        ),
        (
            "MissingBin/BoxTextured.gltf",
            &["buffers[0]", "BoxTextured0.bin: file not found"],
        ),
        ("RecursiveNodes/RecursiveNodes.gltf", &["nodes[0]", "cycle"]),
        (
            "SchemaFailures/sceneWrongType.gltf",
            &["sceneWrongType.gltf:6:", "invalid type: string \"hello\""],
        ),
        (
            "BoxWithInfinites-glTF-Binary/BoxWithInfinites.glb",
            &["meshes[0].primitives[0]: POSITION[0] is not finite"],
        ),
        (
            "draco/2CylinderEngine.gltf",
            &["extensionsRequired[0]", "KHR_draco_mesh_compression"],
        ),
        (
            "BoxTextured-glTF-techniqueWebGL/BoxTextured.gltf",
            &["extensionsRequired[0]", "KHR_technique_webgl"],
        ),
        (
            "TestNoRootNode/NoScene.gltf",
            &["scene: scenes[0] does not exist"],
        ),
        (
            "wrongTypes/badArray.gltf",
            &["badArray.gltf:44:", "expected an array"],
        ),
        (
            "wrongTypes/badNumber.gltf",
            &["badNumber.gltf:132:", "expected f32"],
        ),
        (
            "wrongTypes/badObject.gltf",
            &["badObject.gltf:125:", "not an object"],
        ),
        (
            "wrongTypes/badString.gltf",
            &["badString.gltf:12:", "expected a string"],
        ),
        ("wrongTypes/badUint.gltf", &["badUint.gltf:128:", "-1"]),
    ];
    for (f, parts) in cases {
        check(&load_err(&dir.join(f)), parts);
    }
    // `scenes: [{}]` is valid glTF (a scene's nodes are optional) but the
    // gltf crate's schema requires them: a parse error, not a panic.
    let e = load_err(&dir.join("TestNoRootNode/SceneWithoutNodes.gltf"));
    check(&e, &["missing field `nodes`"]);
}

// ---------------------------------------------------------------------------
// Mutations

/// A small random number generator (PCG-XSH-RR), for fixed mutations.
struct Pcg(u64);

impl Pcg {
    fn next(&mut self) -> u32 {
        let x = self.0;
        self.0 = x
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        let xorshifted = (((x >> 18) ^ x) >> 27) as u32;
        xorshifted.rotate_right((x >> 59) as u32)
    }

    fn below(&mut self, n: usize) -> usize {
        ((self.next() as u64 * n as u64) >> 32) as usize
    }
}

/// Parses `bytes` in `catch_unwind`: a panic fails the test with `what`,
/// and so does a scene that imports but does not validate. Returns whether
/// it imported.
fn must_not_panic(bytes: &[u8], what: &str) -> bool {
    let result =
        std::panic::catch_unwind(|| parse_gltf(bytes, "mutated", None, &ImportOptions::default()));
    let Ok(result) = result else {
        panic!("parse_gltf panicked on {what}");
    };
    let Ok(imported) = result else {
        return false;
    };
    let scene = imported
        .into_scene("mutated", "mutated", None)
        .unwrap()
        .scene;
    if let Err(e) = scene.validate() {
        panic!("{what} imported a scene that does not validate: {e}");
    }
    true
}

/// Overwrites bytes at `n` positions of `bytes` (two in three among `hot`:
/// the JSON outside base64 payloads), each mutation alone, then truncates
/// at `cuts` lengths. Returns how many mutated files still loaded.
fn mutate(bytes: &[u8], name: &str, seed: u64, n: usize, hot: &[usize], cuts: usize) -> usize {
    const JSONISH: &[u8] = b"0123456789-+.eE{}[]:,\" \\aznt";
    let mut rng = Pcg(seed);
    let mut loaded = 0;
    for m in 0..n {
        let mut b = bytes.to_vec();
        let pos = if m % 3 == 0 {
            rng.below(b.len())
        } else {
            hot[rng.below(hot.len())]
        };
        let how = rng.below(4);
        match how {
            0 => b[pos] ^= 1 << rng.below(8),
            1 => b[pos] = JSONISH[rng.below(JSONISH.len())],
            2 => b[pos] = rng.next() as u8,
            // A run of digits: large numbers where counts and offsets are.
            _ => {
                for k in pos..(pos + 6).min(b.len()) {
                    b[k] = b'9';
                }
            }
        }
        let what = format!("{name} with seed {seed}, mutation {m}: kind {how} at byte {pos}");
        if must_not_panic(&b, &what) {
            loaded += 1;
        }
    }
    for c in 0..cuts {
        let len = c * bytes.len() / cuts;
        must_not_panic(&bytes[..len], &format!("{name} truncated to {len} bytes"));
    }
    loaded
}

/// A small `.gltf` with everything in data URIs: a textured, indexed square
/// under a node hierarchy, a camera and a spot light, a sparse accessor.
fn small_gltf() -> Vec<u8> {
    use base64::Engine;
    let b64 = |b: &[u8]| base64::engine::general_purpose::STANDARD.encode(b);
    let mut buf = Vec::new();
    for p in [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ] {
        p.iter()
            .for_each(|c| buf.extend_from_slice(&c.to_le_bytes()));
    }
    for uv in [[0.0f32, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]] {
        uv.iter()
            .for_each(|c| buf.extend_from_slice(&c.to_le_bytes()));
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        buf.extend_from_slice(&i.to_le_bytes());
    }
    // Sparse: vertex 2 moved to (1, 1, 0.5).
    buf.extend_from_slice(&2u16.to_le_bytes());
    buf.extend_from_slice(&[0, 0]);
    [1.0f32, 1.0, 0.5]
        .iter()
        .for_each(|c| buf.extend_from_slice(&c.to_le_bytes()));
    let mut png = Vec::new();
    image::RgbImage::from_pixel(2, 2, image::Rgb([10, 200, 30]))
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let doc = json!({
        "asset": {"version": "2.0", "generator": "lightmesh test"},
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"type": "spot", "intensity": 500, "spot": {"outerConeAngle": 0.6}}]}},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"children": [1, 2, 3], "translation": [0, 1, 0]},
            {"mesh": 0, "rotation": [0, h, 0, h]},
            {"camera": 0, "translation": [0, 0, 5]},
            {"extensions": {"KHR_lights_punctual": {"light": 0}}, "matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,3,0,1]}
        ],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "roughnessFactor": 0.3}}],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"magFilter": 9728}],
        "images": [{"uri": format!("data:image/png;base64,{}", b64(&png))}],
        "buffers": [{"byteLength": buf.len(), "uri": format!("data:application/octet-stream;base64,{}", b64(&buf))}],
        "bufferViews": [
            {"buffer": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 32},
            {"buffer": 0, "byteOffset": 80, "byteLength": 12},
            {"buffer": 0, "byteOffset": 92, "byteLength": 4},
            {"buffer": 0, "byteOffset": 96, "byteLength": 12}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0,0,0], "max": [1,1,0.5],
             "sparse": {"count": 1, "indices": {"bufferView": 3, "componentType": 5123}, "values": {"bufferView": 4}}},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}
        ]
    });
    serde_json::to_vec_pretty(&doc).unwrap()
}

#[test]
fn the_small_gltf_loads_fully() {
    let i = parse_gltf(&small_gltf(), "small.gltf", None, &ImportOptions::default()).unwrap();
    assert!(i.warnings.is_empty(), "{:?}", i.warnings);
    assert_eq!(
        (i.objects.len(), i.cameras.len(), i.lights.len()),
        (1, 1, 1)
    );
    let Shape::Mesh(m) = &i.objects[0].shape else {
        unreachable!()
    };
    assert_eq!(m.positions[2], Vec3::new(1.0, 1.0, 0.5), "the sparse value");
    assert_eq!(m.uvs.as_ref().unwrap()[2], lightmesh_core::glam::Vec2::ONE);
    let t = i.materials[0].albedo_texture.clone().unwrap();
    assert_eq!((t.width, t.filter), (2, Filter::Nearest));
    // The rotated child node: +X of the square becomes -Z, then up 1.
    let p = i.objects[0].world_from_object.transform_point3(Vec3::X);
    assert!((p - Vec3::new(0.0, 1.0, -1.0)).length() < 1e-5, "{p}");
    // No aspect ratio: 4:3 with a note.
    let c = &i.cameras[0].camera;
    assert_eq!((c.width, c.height), (960, 720));
    assert!(i.notes.iter().any(|n| n.contains("4:3")), "{:?}", i.notes);
    assert_eq!(i.lights[0].position, Vec3::new(0.0, 4.0, 0.0));
    let scene = i.into_scene("small.gltf", "small", None).unwrap().scene;
    scene.validate().unwrap();
}

/// Hundreds of one-byte mutations and truncations of the Blender export and
/// of the small `.gltf` (fixed seeds): `parse_gltf` returns, it never
/// panics.
#[test]
fn mutated_files_never_panic() {
    let glb = std::fs::read(base_glb()).unwrap();
    let json_end = 20 + u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let hot: Vec<usize> = (0..json_end).collect();
    let loaded = mutate(&glb, "base-blender.glb", 0x5eed_0001, 600, &hot, 300);
    println!("base-blender.glb: {loaded} of 600 mutated files imported");
    // Many mutations still give a scene: the test reaches the geometry and
    // not only the parser.
    assert!(loaded > 60, "only {loaded} of 600 mutated files imported");
    let small = small_gltf();
    // The JSON outside the data URIs is the interesting part.
    let mut hot = Vec::new();
    let mut in_uri = false;
    for (k, w) in small.windows(5).enumerate() {
        if w == b"data:" {
            in_uri = true;
        } else if w[0] == b'"' {
            in_uri = false;
        }
        if !in_uri {
            hot.push(k);
        }
    }
    let loaded = mutate(&small, "small.gltf", 0x5eed_0002, 800, &hot, small.len());
    println!("small.gltf: {loaded} of 800 mutated files imported");
    assert!(loaded > 40, "only {loaded} of 800 mutated files imported");
}
