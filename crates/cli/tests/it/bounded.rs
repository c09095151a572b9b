//! The loaders under a memory bound (issue 21, item 2): small files that
//! declare or share far more than they hold, run by `lightmesh info` under
//! a 1 GiB address-space limit. Each loads within it or gets a clear error
//! (exit 2) naming the limit; none is killed, none blocks. The rule they
//! check is `lightmesh_scene::input`'s: memory is a bounded multiple of the
//! files read plus the texture budget, never what a count declares.

use std::fs;
use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use crate::common;
use common::{TempDir, assert_input_error, assert_success, stderr};

/// A solid grey PNG, small on disk however large it decodes.
fn grey_png(path: &Path, side: u32) {
    image::GrayImage::from_pixel(side, side, image::Luma([128]))
        .save(path)
        .unwrap();
}

/// Base64 of `bytes` (for data URIs).
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                out.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// glTF JSON of `n` nodes, each placing `meshes[i]`, with the given
/// meshes, accessors, buffer views, buffers and extra top-level members.
fn gltf(
    n: usize,
    meshes: &[String],
    accessors: &[String],
    views: &str,
    buffers: &str,
    extra: &str,
) -> String {
    let nodes: Vec<String> = (0..n).map(|i| format!(r#"{{"mesh":{i}}}"#)).collect();
    let roots: Vec<String> = (0..n).map(|i| i.to_string()).collect();
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[{}]}}],"nodes":[{}],"meshes":[{}],"accessors":[{}],"bufferViews":{views},"buffers":{buffers}{extra}}}"#,
        roots.join(","),
        nodes.join(","),
        meshes.join(","),
        accessors.join(",")
    )
}

/// `lightmesh info FILE` under the 1 GiB limit.
fn info_limited(dir: &TempDir, file: &str) -> Output {
    let o = dir.run_limited(&["info", file]);
    assert!(!stderr(&o).contains("panicked"), "{file}: {}", stderr(&o));
    assert!(
        !stderr(&o).contains("memory allocation"),
        "{file} went over the bound: {}",
        stderr(&o)
    );
    o
}

/// 200 meshes over one zero-filled sparse accessor of 4 M vertices (a
/// file of about 30 KB): one mesh, shared, not 200 of 64 MB each.
#[test]
fn primitives_of_one_sparse_accessor_share_one_mesh() {
    let dir = TempDir::new("bounded-sparse");
    let n = 200;
    // One sparse index (u32 0) and its value (three floats).
    let mut data = 0u32.to_le_bytes().to_vec();
    for v in [1.0f32, 2.0, 3.0] {
        data.extend_from_slice(&v.to_le_bytes());
    }
    let buffers = format!(
        r#"[{{"byteLength":16,"uri":"data:application/octet-stream;base64,{}"}}]"#,
        base64(&data)
    );
    let views = r#"[{"buffer":0,"byteOffset":0,"byteLength":4},{"buffer":0,"byteOffset":4,"byteLength":12}]"#;
    let accessor = r#"{"componentType":5126,"count":4194304,"type":"VEC3","sparse":{"count":1,"indices":{"bufferView":0,"componentType":5125},"values":{"bufferView":1}}}"#;
    let meshes: Vec<String> = (0..n)
        .map(|_| r#"{"primitives":[{"attributes":{"POSITION":0}}]}"#.to_string())
        .collect();
    let text = gltf(n, &meshes, &[accessor.to_string()], views, &buffers, "");
    assert!(text.len() < 40_000);
    fs::write(dir.path("sparse.gltf"), text).unwrap();
    let o = info_limited(&dir, "sparse.gltf");
    assert_success(&o);

    // 200 distinct such accessors are as many meshes: refused once they
    // would hold more than the budget, before they fill memory.
    let accessors: Vec<String> = (0..n).map(|_| accessor.to_string()).collect();
    let meshes: Vec<String> = (0..n)
        .map(|i| format!(r#"{{"primitives":[{{"attributes":{{"POSITION":{i}}}}}]}}"#))
        .collect();
    fs::write(
        dir.path("many.gltf"),
        gltf(n, &meshes, &accessors, views, &buffers, ""),
    )
    .unwrap();
    let o = info_limited(&dir, "many.gltf");
    assert_input_error(
        &o,
        &["many.gltf", "primitives[0]", "over the limit", "times the"],
    );
}

/// Textures that name one image many times (glTF images naming one file by
/// several spellings, OBJ materials naming one PNG) decode it once: a 4096²
/// PNG holds 200 MB of texels, six or eight copies would not fit.
#[test]
fn textures_of_one_image_decode_it_once() {
    let dir = TempDir::new("bounded-textures");
    grey_png(&dir.path("tex.png"), 4096);
    let (k, tri) = (6, r#"[{"buffer":0,"byteLength":36}]"#);
    let mut tri_bytes = Vec::new();
    for v in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        tri_bytes.extend_from_slice(&v.to_le_bytes());
    }
    let buffers = format!(
        r#"[{{"byteLength":36,"uri":"data:application/octet-stream;base64,{}"}}]"#,
        base64(&tri_bytes)
    );
    let meshes: Vec<String> = (0..k)
        .map(|i| format!(r#"{{"primitives":[{{"attributes":{{"POSITION":0}},"material":{i}}}]}}"#))
        .collect();
    let accessor = r#"{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}"#;
    let spell = [
        "tex.png",
        "./tex.png",
        "tex%2Epng",
        "./././tex.png",
        "tex.png",
        "./tex.png",
    ];
    let images: Vec<String> = spell
        .iter()
        .map(|u| format!(r#"{{"uri":"{u}"}}"#))
        .collect();
    let textures: Vec<String> = (0..k).map(|i| format!(r#"{{"source":{i}}}"#)).collect();
    let materials: Vec<String> = (0..k)
        .map(|i| format!(r#"{{"pbrMetallicRoughness":{{"baseColorTexture":{{"index":{i}}}}}}}"#))
        .collect();
    let extra = format!(
        r#","images":[{}],"textures":[{}],"materials":[{}]"#,
        images.join(","),
        textures.join(","),
        materials.join(",")
    );
    fs::write(
        dir.path("images.gltf"),
        gltf(k, &meshes, &[accessor.to_string()], tri, &buffers, &extra),
    )
    .unwrap();
    assert_success(&info_limited(&dir, "images.gltf"));

    let mut obj = String::from("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\n");
    let mut mtl = String::new();
    for i in 0..8 {
        obj.push_str(&format!("usemtl m{i}\nf 1 2 3\n"));
        mtl.push_str(&format!("newmtl m{i}\nKd 1 1 1\nmap_Kd tex.png\n"));
    }
    fs::write(dir.path("t.obj"), obj).unwrap();
    fs::write(dir.path("m.mtl"), mtl).unwrap();
    assert_success(&info_limited(&dir, "t.obj"));
}

/// One mesh's bytes reused by 400 accessors: refused with the budget's
/// numbers once the meshes would hold 8 times the files read plus 256 MiB.
#[test]
fn accessors_that_reuse_one_buffer_are_held_to_the_budget() {
    let dir = TempDir::new("bounded-views");
    let (n, verts) = (400, 100_000usize);
    let mut bin = Vec::with_capacity(verts * 12);
    for i in 0..verts {
        for v in [i as f32, (i % 7) as f32, (i % 3) as f32] {
            bin.extend_from_slice(&v.to_le_bytes());
        }
    }
    fs::write(dir.path("big.bin"), &bin).unwrap();
    let buffers = format!(r#"[{{"byteLength":{},"uri":"big.bin"}}]"#, bin.len());
    let views = format!(r#"[{{"buffer":0,"byteLength":{}}}]"#, bin.len());
    let accessors: Vec<String> = (0..n)
        .map(|_| {
            format!(r#"{{"bufferView":0,"componentType":5126,"count":{verts},"type":"VEC3"}}"#)
        })
        .collect();
    let meshes: Vec<String> = (0..n)
        .map(|i| format!(r#"{{"primitives":[{{"attributes":{{"POSITION":{i}}}}}]}}"#))
        .collect();
    fs::write(
        dir.path("views.gltf"),
        gltf(n, &meshes, &accessors, &views, &buffers, ""),
    )
    .unwrap();
    let o = info_limited(&dir, "views.gltf");
    assert_input_error(
        &o,
        &["views.gltf", "over the limit", "bytes of the files read"],
    );
}

/// What is not a regular file is refused before it is read: a FIFO (which
/// would block the open) and a link to `/dev/zero` (which never ends).
#[cfg(unix)]
#[test]
fn pipes_and_devices_are_refused_without_blocking() {
    let dir = TempDir::new("bounded-special");
    assert!(
        Command::new("mkfifo")
            .arg(dir.path("fifo.toml"))
            .status()
            .unwrap()
            .success()
    );
    std::os::unix::fs::symlink("/dev/zero", dir.path("zero.glb")).unwrap();
    fs::write(
        dir.path("imports.toml"),
        "[[imports]]\nfile = \"zero.glb\"\n[[lights]]\nposition = [0, 5, 0]\nintensity = 10\n",
    )
    .unwrap();
    for file in ["fifo.toml", "zero.glb", "imports.toml"] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_lightmesh"))
            .args(["info", file])
            .current_dir(&dir.0)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let start = Instant::now();
        while child.try_wait().unwrap().is_none() {
            if start.elapsed() > Duration::from_secs(60) {
                child.kill().unwrap();
                panic!("lightmesh info {file} did not return in 60 s");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let o = child.wait_with_output().unwrap();
        assert_input_error(&o, &["not a regular file"]);
    }
}
