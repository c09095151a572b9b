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

mod assimp;
mod mutated;
mod refused;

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
