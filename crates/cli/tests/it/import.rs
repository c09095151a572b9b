//! Scenes from other tools through the binary: `lightmesh info`, rendering
//! an OBJ file, a native scene that imports one, and bad input.

use std::process::Output;

use crate::common;
use common::{TempDir, no_gpu_adapter, ok, reference_model, text};

fn input_error(o: &Output, parts: &[&str]) {
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "stderr:\n{err}");
    assert!(!err.contains("panicked"), "{err}");
    for p in parts {
        assert!(err.contains(p), "{err:?} does not mention {p:?}");
    }
}

#[test]
fn info_summarises_an_obj_file_in_text_and_json() {
    let dir = TempDir::new("info-obj");
    let bunny = reference_model("bunny.obj");
    let o = dir.run(&["info", bunny.to_str().unwrap(), "--json", "info.json"]);
    ok(&o);
    let out = text(&o.stdout);
    assert!(
        out.contains("meshes       1 (3674 triangles; 3674 as placed)"),
        "{out}"
    );
    assert!(
        out.contains("lights       1 (1 point, 0 spot, 0 directional)"),
        "{out}"
    );
    assert!(out.contains("note: the file has no lights"), "{out}");
    let j = dir.json("info.json");
    assert_eq!(j["triangles"], 3674);
    assert_eq!(j["instances"], 1);
    assert_eq!(j["lights"]["point"], 1);
    assert_eq!(j["warnings"].as_array().unwrap().len(), 0);
    let b = &j["bounds"];
    assert!(b[1][1].as_f64().unwrap() > 9.0, "{b}");
}

#[test]
fn an_obj_renders_with_every_method_and_a_native_scene_lights_it_with_a_grid() {
    let dir = TempDir::new("render-obj");
    let bunny = reference_model("bunny.obj");
    for method in ["rrta", "lmm1"] {
        let o = dir.run(&[
            "render",
            bunny.to_str().unwrap(),
            "-o",
            "bunny.png",
            "--width",
            "64",
            "--method",
            method,
        ]);
        ok(&o);
        let img = image::open(dir.path("bunny.png")).unwrap().into_rgb8();
        assert_eq!(img.dimensions(), (64, 48));
        let lit = img.pixels().filter(|p| p[0] > 20).count();
        assert!(lit > 200, "{method}: {lit} lit pixels");
    }
    std::fs::copy(&bunny, dir.path("bunny.obj")).unwrap();
    dir.write(
        "lit.toml",
        r#"
[camera]
position = [0, 1.2, 3]
look_at = [0, 0.5, 0]

[materials.floor]
albedo = 0.6

[[objects]]
type = "quad"
material = "floor"
size = [10, 10]

[[imports]]
file = "bunny.obj"
transform = { scale = 0.1 }

[[imports]]
file = "bunny.obj"
transform = { scale = 0.05, translate = [0.8, 0, 0] }

[[light_grids]]
min = [-2, 3, -2]
max = [2, 3, 2]
count = [10, 1, 20]
intensity = 0.2
"#,
    );
    let o = dir.run(&["info", "lit.toml"]);
    ok(&o);
    let out = text(&o.stdout);
    // One mesh for the two imports of the same file: instances.
    assert!(out.contains("meshes       2 ("), "{out}");
    assert!(out.contains("instances    3 "), "{out}");
    assert!(out.contains("lights       200 (200 point"), "{out}");
    let o = dir.run(&[
        "render", "lit.toml", "-o", "lit.png", "--width", "48", "--method", "lmm1",
    ]);
    ok(&o);
}

/// A bare model (no lights, no ground) is lit from above and to the side,
/// and `--ground` puts a lit floor under it.
#[test]
fn a_bare_model_gets_a_key_light_and_ground_on_request() {
    let dir = TempDir::new("ground");
    // A unit cube standing at y = 0..1.
    let mut obj = String::new();
    for v in 0..8 {
        obj += &format!("v {} {} {}\n", v & 1, (v >> 1) & 1, (v >> 2) & 1);
    }
    for f in [
        [1, 3, 4, 2],
        [5, 6, 8, 7],
        [1, 2, 6, 5],
        [3, 7, 8, 4],
        [1, 5, 7, 3],
        [2, 4, 8, 6],
    ] {
        obj += &format!("f {} {} {} {}\n", f[0], f[1], f[2], f[3]);
    }
    dir.write("cube.obj", &obj);
    let bottom_row = |png: &str| -> Vec<u8> {
        let img = image::open(dir.path(png)).unwrap().into_rgb8();
        let y = img.height() - 1;
        (0..img.width()).map(|x| img.get_pixel(x, y)[0]).collect()
    };
    let o = dir.run(&["render", "cube.obj", "--width", "64", "-o", "bare.png"]);
    ok(&o);
    assert!(
        text(&o.stderr).contains("above and to the right"),
        "{}",
        text(&o.stderr)
    );
    assert!(
        bottom_row("bare.png").iter().all(|&v| v == 0),
        "nothing under the cube"
    );
    let o = dir.run(&[
        "render",
        "cube.obj",
        "--width",
        "64",
        "--ground",
        "-o",
        "ground.png",
        "--stats",
        "g.json",
    ]);
    ok(&o);
    assert!(
        text(&o.stderr).contains("--ground: a white ground at y = 0"),
        "{}",
        text(&o.stderr)
    );
    assert_eq!(dir.json("g.json")["objects"], 2);
    let row = bottom_row("ground.png");
    assert!(row.iter().any(|&v| v > 40), "the ground is lit: {row:?}");
}

#[test]
fn bad_import_input_exits_2_with_the_file_and_place() {
    let dir = TempDir::new("bad-import");
    let bunny = reference_model("bunny.obj");
    let b = bunny.to_str().unwrap();
    input_error(
        &dir.run(&["info", "missing.obj"]),
        &["missing.obj: file not found"],
    );
    input_error(
        &dir.run(&["render", b, "--camera", "side", "-o", "x.png"]),
        &["--camera: no camera named \"side\" (the file has no cameras)"],
    );
    input_error(
        &dir.run(&["render", "base", "--camera", "side", "-o", "x.png"]),
        &["a built-in scene has one camera"],
    );
    input_error(
        &dir.run(&["info", b, "--light-units", "lumens"]),
        &["unknown light units \"lumens\""],
    );
    dir.write("nan.obj", "v 0 0 0\nv 1 0 0\nv 0 NaN 1\nf 1 2 3\n");
    input_error(
        &dir.run(&["render", "nan.obj", "-o", "x.png"]),
        &["nan.obj:3:1: `v`: NaN is not a finite number"],
    );
    assert!(!dir.path("x.png").exists());
}

#[test]
fn a_blender_gltf_renders_through_its_camera_and_units_are_told() {
    let dir = TempDir::new("gltf-cli");
    let glb = reference_model("base-blender.glb");
    let g = glb.to_str().unwrap();
    let o = dir.run(&["info", g, "--json", "info.json"]);
    ok(&o);
    let out = text(&o.stdout);
    assert!(out.contains("cameras      1 (cam)"), "{out}");
    assert!(
        out.contains("lights       3 (3 point, 0 spot, 0 directional)"),
        "{out}"
    );
    assert!(out.contains("note: lights: Blender's exporter"), "{out}");
    let j = dir.json("info.json");
    // The camera's 4:3 aspect ratio is kept.
    assert_eq!(
        (
            j["camera"]["width"].as_u64(),
            j["camera"]["height"].as_u64()
        ),
        (Some(960), Some(720))
    );
    assert!((j["camera"]["hfov_deg"].as_f64().unwrap() - 60.0).abs() < 0.01);
    // Rendered by name through its camera with LMM1; the log says what was assumed.
    let o = dir.run(&[
        "render", g, "--camera", "cam", "--width", "64", "--method", "lmm1", "-o", "b.png",
    ]);
    ok(&o);
    assert!(
        text(&o.stderr).contains("divided by 683"),
        "{}",
        text(&o.stderr)
    );
    let img = image::open(dir.path("b.png")).unwrap().into_rgb8();
    assert_eq!(img.dimensions(), (64, 48));
    // Raw units take 109280 "cd" as W/sr: the image is far brighter.
    let o = dir.run(&[
        "render",
        g,
        "--light-units",
        "raw",
        "--width",
        "64",
        "-o",
        "raw.png",
    ]);
    ok(&o);
    let mean = |p: &str| {
        let i = image::open(dir.path(p)).unwrap().into_rgb8();
        i.pixels().map(|p| p[1] as f64).sum::<f64>() / (i.width() * i.height()) as f64
    };
    assert!(
        mean("raw.png") > mean("b.png") + 50.0,
        "{} vs {}",
        mean("raw.png"),
        mean("b.png")
    );
    let o = dir.run(&["render", g, "--camera", "top", "-o", "x.png"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("no camera named \"top\" (cameras: \"cam\")"),
        "{}",
        text(&o.stderr)
    );
}

/// `render --device gpu` needs a Vulkan adapter: without one the test says
/// it was skipped, unless `LIGHTMESH_REQUIRE_GPU=1` (CI, with lavapipe).
#[test]
fn render_on_the_gpu_writes_an_lmm1_image_or_explains_the_missing_adapter() {
    let dir = TempDir::new("gpu-cli");
    // No --method (the GPU's implies lmm1), and no XDG_RUNTIME_DIR: Mesa's
    // complaint about it must not reach the user.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_lightmesh"))
        .args([
            "render",
            "base",
            "--device",
            "gpu",
            "--width",
            "48",
            "--cube-resolution",
            "256",
            "-o",
            "g.png",
            "--stats",
            "g.json",
        ])
        .env_remove("XDG_RUNTIME_DIR")
        .current_dir(dir.path(""))
        .output()
        .unwrap();
    if no_gpu_adapter(&o) {
        return;
    }
    ok(&o);
    let err = text(&o.stderr);
    assert!(err.contains("paper's LMM1"), "{err}");
    assert!(
        err.contains("note: --device gpu implies --method lmm1"),
        "{err}"
    );
    assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
    if err.contains("(Cpu)") {
        assert!(err.contains("is a CPU emulating Vulkan"), "{err}");
    }
    let img = image::open(dir.path("g.png")).unwrap().into_rgb8();
    assert_eq!(img.dimensions(), (48, 36));
    assert!(img.pixels().any(|p| p[0] > 30));
    let j = dir.json("g.json");
    assert_eq!(j["device"], "gpu");
    assert!(j["light_points"].as_u64().unwrap() > 0);
    // Supersampling is refused with exit 2.
    let o = dir.run(&[
        "render", "base", "--device", "gpu", "-o", "x.png", "--method", "lmm1", "--spp", "4",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("one ray per pixel centre"),
        "{}",
        text(&o.stderr)
    );
}

/// `render --device gpu --method rrta` (rays through the BVH) writes the
/// CPU's RRTA image of `base`, mirror sphere included, and `--gpu-masks
/// rays` the CPU's LMM1 and LMM images over the paper's mesh, and `--method
/// reference` the CPU's sphere-light truth: no pixel more than one 8-bit
/// level apart.
#[test]
fn gpu_rays_render_the_cpus_images() {
    let dir = TempDir::new("gpu-rays");
    for (name, gpu_args, cpu_args) in [
        ("rrta", &["--method", "rrta"][..], &["--method", "rrta"][..]),
        (
            "lmm1",
            &["--method", "lmm1", "--gpu-masks", "rays"][..],
            &["--method", "lmm1", "--mesh-adaptive", "off"][..],
        ),
        (
            "lmm",
            &["--method", "lmm", "--gpu-masks", "rays"][..],
            &["--method", "lmm", "--mesh-adaptive", "off"][..],
        ),
        (
            "reference",
            &["--method", "reference", "--light-samples", "4"][..],
            &["--method", "reference", "--light-samples", "4"][..],
        ),
    ] {
        let gpu_png = format!("{name}-gpu.png");
        let cpu_png = format!("{name}-cpu.png");
        let mut args = vec![
            "render", "base", "--width", "48", "--device", "gpu", "-o", &gpu_png,
        ];
        args.extend(gpu_args);
        let o = dir.run(&args);
        if no_gpu_adapter(&o) {
            return;
        }
        ok(&o);
        let mut args = vec!["render", "base", "--width", "48", "-o", &cpu_png];
        args.extend(cpu_args);
        let o = dir.run(&args);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let g = image::open(dir.path(&gpu_png)).unwrap().into_rgb8();
        let c = image::open(dir.path(&cpu_png)).unwrap().into_rgb8();
        assert_eq!(g.dimensions(), c.dimensions());
        let off = g
            .pixels()
            .zip(c.pixels())
            .filter(|(a, b)| (0..3).any(|k| a[k].abs_diff(b[k]) > 1))
            .count();
        assert_eq!(off, 0, "{name}: {off} pixels differ by more than one level");
    }
}

/// `compare --device gpu`: the report's four methods rendered on the GPU,
/// each image the CPU's `compare` writes (over the paper's mesh) but for a
/// level here and there, and the report without ray counts.
#[test]
fn compare_on_the_gpu_writes_the_cpus_images() {
    let dir = TempDir::new("gpu-compare");
    let common = ["compare", "base", "--width", "40", "--light-samples", "4"];
    let mut gpu = common.to_vec();
    gpu.extend([
        "--mesh-adaptive",
        "off",
        "--gpu-masks",
        "rays",
        "--device",
        "gpu",
    ]);
    gpu.extend(["-o", "g", "--quiet"]);
    let o = dir.run(&gpu);
    if no_gpu_adapter(&o) {
        return;
    }
    ok(&o);
    let mut cpu = common.to_vec();
    cpu.extend(["--mesh-adaptive", "off", "-o", "c", "--quiet"]);
    ok(&dir.run(&cpu));
    for method in ["rrta", "lmm1", "lmm", "reference"] {
        let g = image::open(dir.path(&format!("g/{method}.png")))
            .unwrap()
            .into_rgb8();
        let c = image::open(dir.path(&format!("c/{method}.png")))
            .unwrap()
            .into_rgb8();
        let off = g
            .pixels()
            .zip(c.pixels())
            .filter(|(a, b)| (0..3).any(|k| a[k].abs_diff(b[k]) > 1))
            .count();
        assert_eq!(
            off, 0,
            "{method}: {off} pixels differ by more than one level"
        );
    }
    let html = std::fs::read_to_string(dir.path("g/index.html")).unwrap();
    assert!(html.contains("<tr><th>lmm</th>"), "{html}");
    // The sweep on the GPU measures what the CPU's measures (the same
    // images within one level), and its settings change the images.
    let sweep = [
        "--sweep",
        "mesh-k=1.5,3",
        "--methods",
        "lmm1,lmm",
        "--quiet",
    ];
    let mut gpu = common.to_vec();
    gpu.extend([
        "--mesh-adaptive",
        "off",
        "--gpu-masks",
        "rays",
        "--device",
        "gpu",
        "-o",
        "gs",
    ]);
    gpu.extend(sweep);
    ok(&dir.run(&gpu));
    let mut cpu = common.to_vec();
    cpu.extend(["--mesh-adaptive", "off", "-o", "cs"]);
    cpu.extend(sweep);
    ok(&dir.run(&cpu));
    let rows = |d: &str| -> Vec<(String, String, f64)> {
        let html = std::fs::read_to_string(dir.path(&format!("{d}/index.html"))).unwrap();
        let table = &html[html
            .find("<h2>Parameter sweep</h2>")
            .expect("a sweep section")..];
        table
            .split("<tr><th>")
            .skip(2)
            .map(|r| {
                let cells: Vec<&str> = r
                    .split(['<', '>'])
                    .filter(|c| !c.is_empty() && !c.starts_with('/') && !c.starts_with("td"))
                    .collect();
                (
                    cells[0].to_string(),
                    cells[1].to_string(),
                    cells[3].parse().unwrap(),
                )
            })
            .collect()
    };
    let (g, c) = (rows("gs"), rows("cs"));
    assert_eq!(g.len(), 4, "{g:?}");
    for (a, b) in g.iter().zip(&c) {
        assert_eq!((&a.0, &a.1), (&b.0, &b.1));
        assert!(
            (a.2 - b.2).abs() < 2e-3,
            "{a:?} on the GPU, {b:?} on the CPU"
        );
    }
    let flip = |m: &str, k: &str| {
        g.iter()
            .find(|r| r.0 == m && r.1 == format!("mesh-k={k}"))
            .unwrap_or_else(|| panic!("no {m} {k} in {g:?}"))
            .2
    };
    eprintln!("GPU sweep: {g:?}");
    assert!(
        flip("lmm1", "1.5") != flip("lmm1", "3"),
        "mesh-k changes the GPU's image: {g:?}"
    );
    let o = dir.run(&["compare", "base", "--device", "gpu", "--cost-model"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("runs on the CPU only"),
        "{}",
        text(&o.stderr)
    );
}
