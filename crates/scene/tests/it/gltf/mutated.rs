//! Mutated files (fixed seeds) must never panic the importer.

use super::*;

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
