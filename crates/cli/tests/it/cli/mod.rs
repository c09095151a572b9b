//! The `lightmesh` binary run for real, each test in a fresh folder under
//! Cargo's target temporary directory: outputs, exit codes, messages, atomic
//! writes. Resolutions are tiny so the whole file runs in a few seconds.

use std::fs;

use lightmesh_core::film::linear_to_srgb8;

use crate::common;
use common::{
    SCENE_TOML, TempDir, assert_input_error, assert_success, read_exr, read_png, stderr, stdout,
};

mod compare;

/// No file whose name marks it as an unfinished write.
fn assert_no_partial(dir: &TempDir) {
    let files = dir.files();
    assert!(
        !files.iter().any(|f| f.contains(".partial.")),
        "leftover temporary file: {files:?}"
    );
}

#[test]
fn render_without_arguments_writes_lightmesh_png() {
    let dir = TempDir::new("default");
    let o = dir.run(&["render"]);
    assert_success(&o);
    let out = stderr(&o);
    assert!(out.contains("640x480"), "{out}");
    assert!(out.contains("Mrays/s"), "no rays per second in:\n{out}");
    assert!(out.contains("lightmesh.png"), "{out}");
    let img = read_png(&dir.path("lightmesh.png"));
    assert_eq!(img.dimensions(), (640, 480));
    assert!(img.pixels().any(|p| p.0 != [0, 0, 0]), "all black");
    assert_eq!(dir.files(), ["lightmesh.png"]);
}

#[test]
fn exr_holds_the_linear_values_of_the_png() {
    let dir = TempDir::new("exr");
    let size = ["--width", "64", "--height", "48"];
    assert_success(&dir.run(&[&["render", "many", "-o", "x.exr"][..], &size].concat()));
    assert_success(&dir.run(&[&["render", "many", "-o", "x.png"][..], &size].concat()));
    let (w, h, linear) = read_exr(&dir.path("x.exr"));
    assert_eq!((w, h), (64, 48));
    let png = read_png(&dir.path("x.png"));
    assert_eq!(png.dimensions(), (64, 48));
    let encoded: Vec<u8> = linear.iter().map(|&v| linear_to_srgb8(v)).collect();
    assert_eq!(encoded, png.into_raw());
    assert!(linear.iter().any(|&v| v > 0.0) && linear.iter().all(|v| v.is_finite()));
    assert_no_partial(&dir);
}

#[test]
fn one_side_keeps_the_aspect_ratio() {
    let dir = TempDir::new("aspect");
    assert_success(&dir.run(&["render", "--width", "320", "-o", "w.png"]));
    assert_eq!(read_png(&dir.path("w.png")).dimensions(), (320, 240));
    assert_success(&dir.run(&["render", "--height", "24", "-o", "h.png"]));
    assert_eq!(read_png(&dir.path("h.png")).dimensions(), (32, 24));
}

#[test]
fn spp_must_be_a_square() {
    let dir = TempDir::new("spp");
    assert_success(&dir.run(&["render", "--width", "16", "--spp", "4", "-o", "a.png"]));
    assert_eq!(read_png(&dir.path("a.png")).dimensions(), (16, 12));
    let o = dir.run(&["render", "--width", "16", "--spp", "3", "-o", "b.png"]);
    assert_input_error(&o, &["--spp", "3", "square"]);
    assert!(!dir.path("b.png").exists());
}

#[test]
fn stats_json_has_resolution_rays_and_times() {
    let dir = TempDir::new("stats");
    let o = dir.run(&[
        "render", "--width", "16", "--height", "12", "--spp", "4", "--stats", "s.json", "-o",
        "a.png", "--quiet",
    ]);
    assert_success(&o);
    assert_eq!(stdout(&o), "", "--quiet printed something");
    assert_eq!(stderr(&o), "", "--quiet printed something");
    let s = dir.json("s.json");
    assert_eq!(s["scene"], "base");
    assert_eq!(
        (s["width"].as_u64(), s["height"].as_u64()),
        (Some(16), Some(12))
    );
    assert_eq!(s["spp"], 4);
    let rays = &s["rays"];
    let count = |k: &str| {
        rays[k]
            .as_u64()
            .unwrap_or_else(|| panic!("rays.{k} in {s}"))
    };
    assert_eq!(count("camera"), 16 * 12 * 4);
    assert!(count("shadow") > 0);
    assert_eq!(
        count("total"),
        count("camera") + count("shadow") + count("reflection")
    );
    assert!(rays["rays_per_second"].as_f64().unwrap() > 0.0);
    let times = &s["time_s"];
    for k in ["load", "build", "render", "write", "total"] {
        let t = times[k]
            .as_f64()
            .unwrap_or_else(|| panic!("time_s.{k} in {s}"));
        assert!(
            t >= 0.0 && t <= times["total"].as_f64().unwrap(),
            "time_s.{k} = {t}"
        );
    }
    assert_no_partial(&dir);
}

#[test]
fn thread_count_does_not_change_the_image() {
    let dir = TempDir::new("threads");
    dir.write("scene.toml", SCENE_TOML);
    let leaves = lightmesh_scene::builtin("leaves").unwrap();
    dir.write(
        "leaves.json",
        &lightmesh_scene::to_reference_json(&leaves).unwrap(),
    );
    for (scene, size) in [("base", "48"), ("scene.toml", "40"), ("leaves.json", "48")] {
        let mut images = Vec::new();
        for threads in ["1", "2"] {
            let out = format!("{scene}-{threads}.png");
            let o = dir.run(&[
                "render",
                scene,
                "--width",
                size,
                "--threads",
                threads,
                "-o",
                &out,
            ]);
            assert_success(&o);
            assert!(stderr(&o).contains(&format!("{threads} thread")));
            images.push(fs::read(dir.path(&out)).unwrap());
        }
        assert!(images[0] == images[1], "{scene}: images differ");
    }
}

#[test]
fn scenes_lists_the_builtins() {
    let dir = TempDir::new("scenes");
    let o = dir.run(&["scenes"]);
    assert_success(&o);
    let out = stdout(&o);
    let names: Vec<&str> = out
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert_eq!(names, ["base", "many", "leaves", "street"], "{out}");
}

#[test]
fn missing_scene_file() {
    let dir = TempDir::new("missing");
    assert_input_error(
        &dir.run(&["render", "nope.toml"]),
        &["nope.toml", "not found"],
    );
    assert_eq!(dir.files(), Vec::<String>::new());
}

#[test]
fn malformed_toml_names_file_line_and_column() {
    let dir = TempDir::new("malformed");
    dir.write(
        "bad.toml",
        "[camera]\nposition = [0, 1, 5]\n[materials.red\n",
    );
    assert_input_error(&dir.run(&["render", "bad.toml"]), &["bad.toml:3:"]);
}

#[test]
fn unknown_builtin_lists_the_builtins() {
    let dir = TempDir::new("unknown");
    assert_input_error(
        &dir.run(&["render", "bsae"]),
        &["bsae", "not a built-in", "base, many, leaves, street"],
    );
}

#[test]
fn folders_do_not_hide_builtins() {
    let dir = TempDir::new("folders");
    // A folder named like a built-in (say, where its renders go) leaves the
    // built-in reachable by name; any other folder is refused as not a scene.
    fs::create_dir_all(dir.path("base")).unwrap();
    fs::create_dir_all(dir.path("renders")).unwrap();
    let o = dir.run(&["render", "base", "--width", "16", "-o", "a.png"]);
    assert_success(&o);
    assert_eq!(read_png(&dir.path("a.png")).dimensions(), (16, 12));
    assert_input_error(
        &dir.run(&["render", "renders", "-o", "b.png"]),
        &["renders", "folder, not a scene file"],
    );
    assert!(!dir.path("b.png").exists());
}

#[test]
fn non_finite_numbers_in_toml() {
    let dir = TempDir::new("nonfinite");
    let nan = SCENE_TOML.replace("radius = 1", "radius = nan");
    dir.write("nan.toml", &nan);
    let line = nan.lines().position(|l| l == "radius = nan").unwrap() + 1;
    assert_input_error(
        &dir.run(&["render", "nan.toml"]),
        &[&format!("nan.toml:{line}:"), "radius", "NaN", "finite"],
    );
    dir.write(
        "inf.toml",
        &SCENE_TOML.replace("intensity = 160", "intensity = inf"),
    );
    assert_input_error(
        &dir.run(&["render", "inf.toml"]),
        &["inf.toml:", "lights[0].intensity", "inf", "finite"],
    );
    dir.write(
        "ninf.toml",
        &SCENE_TOML.replace("[0, 1, 0]", "[0, -inf, 0]"),
    );
    assert_input_error(
        &dir.run(&["render", "ninf.toml"]),
        &["ninf.toml:", "center"],
    );
    assert_eq!(dir.files(), ["inf.toml", "nan.toml", "ninf.toml"]);
}

#[test]
fn absurd_resolution_is_refused_before_allocating() {
    let dir = TempDir::new("absurd");
    for (args, size) in [
        (&["--width", "1000000"][..], "1000000x750000"),
        (
            &["--width", "30000", "--height", "30000"][..],
            "30000x30000",
        ),
    ] {
        let o = dir.run_limited(&[&["render", "--threads", "1"][..], args].concat());
        assert_input_error(&o, &["--width/--height", "resolution", size]);
    }
    for flag in ["--width", "--height"] {
        let o = dir.run(&["render", flag, "0"]);
        assert_input_error(&o, &[&format!("{flag} 0"), "at least one pixel"]);
    }
    assert_eq!(dir.files(), Vec::<String>::new());
}

#[test]
fn unsupported_output_format() {
    let dir = TempDir::new("jpg");
    assert_input_error(
        &dir.run(&["render", "--width", "8", "-o", "out.jpg"]),
        &["out.jpg", "unsupported output format"],
    );
    assert_input_error(
        &dir.run(&["render", "--width", "8", "-o", "out"]),
        &["out", "unsupported output format"],
    );
    assert_eq!(dir.files(), Vec::<String>::new());
}

#[test]
fn output_folder_must_exist() {
    let dir = TempDir::new("nodir");
    let target = dir.path("no_such_dir").join("x.png");
    let o = dir.run(&["render", "--width", "8", "-o", target.to_str().unwrap()]);
    assert_input_error(&o, &["x.png", "no_such_dir", "does not exist"]);
    fs::create_dir(dir.path("d.png")).unwrap();
    let o = dir.run(&["render", "--width", "8", "-o", "d.png"]);
    assert_input_error(&o, &["d.png", "folder"]);
}

#[test]
fn stats_folder_must_exist_before_rendering() {
    let dir = TempDir::new("statsdir");
    let o = dir.run(&[
        "render",
        "--width",
        "8",
        "-o",
        "a.png",
        "--stats",
        "no_such_dir/s.json",
    ]);
    assert_input_error(&o, &["--stats", "no_such_dir", "does not exist"]);
    assert_eq!(dir.files(), Vec::<String>::new(), "rendered anyway");
}

#[test]
fn zero_threads() {
    let dir = TempDir::new("threads0");
    assert_input_error(
        &dir.run(&["render", "--width", "8", "--threads", "0"]),
        &["--threads", "1..=1024"],
    );
    // An absurd count is refused before any thread is started.
    assert_input_error(
        &dir.run(&["render", "--width", "8", "--threads", "100000"]),
        &["--threads", "100000"],
    );
    assert_eq!(dir.files(), Vec::<String>::new());
}

#[test]
fn failed_render_leaves_no_output() {
    let dir = TempDir::new("atomic");
    dir.write("bad.toml", &SCENE_TOML.replace("radius = 1", "radius = -1"));
    for out in ["out.png", "out.exr"] {
        let o = dir.run(&["render", "bad.toml", "-o", out, "--stats", "s.json"]);
        assert_input_error(&o, &["bad.toml:", "radius"]);
    }
    assert_eq!(dir.files(), ["bad.toml"]);
}

#[test]
fn failed_render_keeps_an_existing_output() {
    let dir = TempDir::new("keep");
    dir.write("bad.toml", &SCENE_TOML.replace("radius = 1", "radius = -1"));
    dir.write("out.png", "an earlier image");
    dir.write("s.json", "earlier stats");
    for args in [
        &["bad.toml"][..],
        &["base", "--spp", "3"][..],
        &["base", "--width", "1000000", "--threads", "1"][..],
        &["base", "--threads", "0"][..],
    ] {
        let args = [
            &["render"][..],
            args,
            &["-o", "out.png", "--stats", "s.json"],
        ]
        .concat();
        let o = if args.contains(&"1000000") {
            dir.run_limited(&args)
        } else {
            dir.run(&args)
        };
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert_eq!(
            fs::read_to_string(dir.path("out.png")).unwrap(),
            "an earlier image"
        );
        assert_eq!(
            fs::read_to_string(dir.path("s.json")).unwrap(),
            "earlier stats"
        );
    }
    assert_eq!(dir.files(), ["bad.toml", "out.png", "s.json"]);
}

#[test]
fn successful_render_replaces_the_output_and_leaves_no_temporary() {
    let dir = TempDir::new("replace");
    dir.write("out.png", "an earlier image");
    assert_success(&dir.run(&[
        "render", "--width", "8", "-o", "out.png", "--stats", "s.json",
    ]));
    assert_eq!(read_png(&dir.path("out.png")).dimensions(), (8, 6));
    assert_eq!(dir.files(), ["out.png", "s.json"]);
}

#[test]
fn light_mesh_methods_report_the_papers_statistics() {
    let dir = TempDir::new("lmm");
    let mut images = Vec::new();
    for method in ["rrta", "lmm1", "lmm"] {
        let out = format!("{method}.png");
        let stats = format!("{method}.json");
        // The paper's method (the adaptive mesh has its own test).
        let o = dir.run(&[
            "render",
            "base",
            "--width",
            "64",
            "--method",
            method,
            "--mesh-adaptive",
            "off",
            "-o",
            &out,
            "--stats",
            &stats,
        ]);
        assert_success(&o);
        let s = dir.json(&stats);
        assert_eq!(s["method"], method);
        let mesh = &s["light_mesh"];
        if method == "rrta" {
            assert!(mesh.is_null(), "rrta has no light mesh: {s}");
            assert!(!stderr(&o).contains("light mesh"));
        } else {
            let n = |k: &str| {
                mesh[k]
                    .as_f64()
                    .unwrap_or_else(|| panic!("light_mesh.{k} in {s}"))
            };
            assert!(stderr(&o).contains("light mesh"), "{}", stderr(&o));
            assert_eq!(
                n("shading_points") as u64,
                s["rays"]["shading_points"].as_u64().unwrap()
            );
            assert!(n("computed_points") > 0.0);
            assert_eq!(
                n("mask_segments"),
                n("computed_points") * 3.0,
                "3 lights per mask"
            );
            assert_eq!(s["rays"]["mask"].as_f64().unwrap(), n("mask_segments"));
            assert_eq!(
                n("segments_to_lights"),
                n("mask_segments") + s["rays"]["shadow"].as_f64().unwrap()
            );
            assert!(n("storage_bytes") > 0.0);
            assert!(n("mean_candidates_step1") >= n("mean_candidates_step2"));
            assert!(n("mean_candidates_step2") >= n("mean_used"));
            let step3 = n("mean_step3_tests");
            if method == "lmm1" {
                assert_eq!(step3, 0.0);
                assert_eq!(s["rays"]["visibility"].as_u64(), Some(0));
            } else {
                assert_eq!(
                    step3,
                    n("mean_candidates_step2"),
                    "every step-2 candidate is tested"
                );
            }
            assert!((0.0..=1.0).contains(&n("fallback_share")));
            // Only LMM1 reuses mask groups (LMM's step 3 depends on P).
            let (reused, updated) = (n("reused_share"), n("updated_share"));
            if method == "lmm1" {
                assert!((0.0..=1.0).contains(&reused));
                assert!((0.0..=1.0).contains(&updated) && reused + updated <= 1.0);
            } else {
                assert_eq!((reused, updated), (0.0, 0.0));
            }
            let levels = mesh["levels"].as_array().unwrap();
            assert_eq!(levels[0]["name"], "outer");
            let (h, k) = (
                levels[0]["step"].as_f64().unwrap(),
                levels[0]["k"].as_f64().unwrap(),
            );
            assert!((levels[0]["radius"].as_f64().unwrap() - h * k).abs() < 1e-6);
        }
        images.push(read_png(&dir.path(&out)));
    }
    assert!(
        images[0] != images[1] && images[0] != images[2],
        "soft shadows changed nothing"
    );
}

#[test]
fn mesh_flags_override_the_scene() {
    let dir = TempDir::new("mesh-flags");
    let o = dir.run(&[
        "render",
        "base",
        "--width",
        "32",
        "--method",
        "lmm1",
        "--penumbra",
        "0.8",
        "--mesh-k",
        "4",
        "--stats",
        "s.json",
        "-o",
        "a.png",
    ]);
    assert_success(&o);
    let s = dir.json("s.json");
    let level = &s["light_mesh"]["levels"][0];
    assert_eq!(level["k"], 4.0);
    assert!(
        (level["radius"].as_f64().unwrap() - 0.4).abs() < 1e-6,
        "{level}"
    );
    assert!(
        (level["step"].as_f64().unwrap() - 0.1).abs() < 1e-6,
        "{level}"
    );
}

#[test]
fn bad_mesh_parameters_exit_2() {
    let dir = TempDir::new("mesh-bad");
    for (args, parts) in [
        (&["--mesh-step", "0"][..], &["--mesh-step", "positive"][..]),
        (&["--mesh-step", "NaN"], &["--mesh-step", "NaN"]),
        (&["--mesh-k", "-1"], &["--mesh-k", "positive"]),
        (&["--mesh-k", "100"], &["--mesh-k", "largest"]),
        (&["--penumbra", "inf"], &["--penumbra"]),
        (
            &["--mesh-step", "1e-9"],
            &["base", "light points", "larger step"],
        ),
        (
            &["--mesh-step", "1", "--penumbra", "1"],
            &["--penumbra", "--mesh-step"],
        ),
        (&["--method", "lmm2"], &["lmm2"]),
    ] {
        let mut all = vec!["render", "base", "--width", "8", "-o", "a.png"];
        if args[0] != "--method" {
            all.extend_from_slice(&["--method", "lmm"]);
        }
        all.extend_from_slice(args);
        let o = dir.run_limited(&[&all[..], &["--threads", "1"]].concat());
        if args[0] == "--mesh-step" && args.len() == 4 || args[0] == "--method" {
            // clap's own errors: exit 2 and name the flags.
            assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
            for p in parts {
                assert!(stderr(&o).contains(p), "{args:?}: {}", stderr(&o));
            }
        } else {
            assert_input_error(&o, parts);
        }
        assert!(!dir.path("a.png").exists(), "{args:?} wrote an image");
    }
}

#[test]
fn light_mesh_over_a_scene_without_geometry() {
    let dir = TempDir::new("lmm-empty");
    let scene = SCENE_TOML
        .split("[[objects]]")
        .next()
        .expect("the scene starts before its objects");
    dir.write("empty.toml", scene);
    for method in ["lmm", "lmm1"] {
        let o = dir.run(&[
            "render",
            "empty.toml",
            "--method",
            method,
            "--width",
            "8",
            "--stats",
            "s.json",
        ]);
        assert_success(&o);
        assert!(stderr(&o).contains("no geometry"), "{}", stderr(&o));
        // An empty scene is said to be one; no per-point figure of no points.
        assert!(
            stderr(&o).contains("warning: empty.toml: the scene is empty (no objects)"),
            "{}",
            stderr(&o)
        );
        assert!(stderr(&o).contains("(n/a per point)"), "{}", stderr(&o));
        let s = dir.json("s.json");
        assert_eq!(s["light_mesh"]["levels"].as_array().map(Vec::len), Some(0));
        assert!(s["light_mesh"]["bytes_per_computed_point"].is_null(), "{s}");
    }
}

#[test]
fn light_mesh_images_do_not_depend_on_the_thread_count() {
    let dir = TempDir::new("lmm-threads");
    for method in ["lmm", "lmm1"] {
        let mut images = Vec::new();
        for threads in ["1", "3"] {
            let out = format!("{method}-{threads}.png");
            let o = dir.run(&[
                "render",
                "leaves",
                "--method",
                method,
                "--width",
                "64",
                "--threads",
                threads,
                "-o",
                &out,
            ]);
            assert_success(&o);
            images.push(fs::read(dir.path(&out)).unwrap());
        }
        assert!(images[0] == images[1], "{method}: images differ");
    }
}

#[test]
fn reference_method_takes_the_radius_from_the_flag_or_a_default() {
    let dir = TempDir::new("reference");
    dir.write("scene.toml", SCENE_TOML);
    // No radius anywhere: the default (median object size / 16).
    let o = dir.run(&[
        "render",
        "scene.toml",
        "--method",
        "reference",
        "--light-samples",
        "4",
        "--width",
        "16",
        "-o",
        "a.png",
    ]);
    assert_success(&o);
    let o = dir.run(&[
        "render",
        "scene.toml",
        "--method",
        "reference",
        "--light-radius",
        "0.4",
        "--light-samples",
        "4",
        "--width",
        "16",
        "-o",
        "a.png",
        "--stats",
        "s.json",
    ]);
    assert_success(&o);
    let s = dir.json("s.json");
    assert_eq!(s["method"], "reference");
    // Four directions per light and shading point that faces it.
    assert!(s["rays"]["shadow"].as_u64().unwrap() > 4 * 16 * 12);
    for (args, parts) in [
        (&["--light-radius", "-1"][..], &["--light-radius"][..]),
        (
            &["--light-radius", "0.4", "--light-samples", "0"],
            &["--light-samples", "1..=4096"],
        ),
        (
            &["--light-radius", "0.4", "--light-samples", "5000"],
            &["--light-samples", "1..=4096"],
        ),
    ] {
        let mut all = vec![
            "render",
            "scene.toml",
            "--method",
            "reference",
            "-o",
            "b.png",
        ];
        all.extend_from_slice(args);
        assert_input_error(&dir.run(&all), parts);
    }
}

#[test]
fn diff_reports_metrics_and_writes_a_heatmap() {
    let dir = TempDir::new("diff");
    // The paper's mesh: soft everywhere (at 48 pixels the adaptive mesh's
    // penumbrae are narrower than a pixel, and it renders RRTA's image).
    for (method, out) in [("rrta", "a.png"), ("lmm", "b.png"), ("rrta", "a.exr")] {
        let o = dir.run(&[
            "render",
            "base",
            "--width",
            "48",
            "--method",
            method,
            "--mesh-adaptive",
            "off",
            "-o",
            out,
        ]);
        assert_success(&o);
    }
    let metrics = |args: &[&str]| -> serde_json::Value {
        let mut all = vec!["diff"];
        all.extend_from_slice(args);
        all.extend_from_slice(&["--json", "m.json"]);
        let o = dir.run(&all);
        assert_success(&o);
        for k in ["RMSE linear", "RMSE sRGB 8", "PSNR", "SSIM", "FLIP"] {
            assert!(stdout(&o).contains(k), "{k} missing:\n{}", stdout(&o));
        }
        dir.json("m.json")
    };
    let same = metrics(&["a.png", "a.png"]);
    assert_eq!(same["rmse_srgb8"], 0.0);
    assert_eq!(same["flip"], 0.0);
    assert!(
        same["psnr_srgb8"].is_null(),
        "equal images: infinite PSNR -> null"
    );
    // The EXR holds the same render in linear floats: its bytes are the PNG's.
    let exr = metrics(&["a.png", "a.exr"]);
    assert_eq!(exr["rmse_srgb8"], 0.0, "{exr}");
    let soft = metrics(&["a.png", "b.png", "--heatmap", "heat.png"]);
    for k in ["rmse_linear", "rmse_srgb8", "flip"] {
        assert!(soft[k].as_f64().unwrap() > 0.0, "{k}: {soft}");
    }
    assert!(soft["ssim"].as_f64().unwrap() < 1.0);
    assert!(soft["psnr_srgb8"].as_f64().unwrap() > 10.0);
    let heat = read_png(&dir.path("heat.png"));
    assert_eq!(heat.dimensions(), (48, 36));
    assert!(
        heat.pixels().any(|p| p.0 != heat.get_pixel(0, 0).0),
        "a flat heatmap"
    );
    assert_no_partial(&dir);

    let o = dir.run(&["render", "base", "--width", "32", "-o", "small.png"]);
    assert_success(&o);
    assert_input_error(
        &dir.run(&["diff", "a.png", "small.png"]),
        &["48x36 against 32x24"],
    );
    assert_input_error(
        &dir.run(&["diff", "a.png", "missing.png"]),
        &["missing.png"],
    );
    assert_input_error(
        &dir.run(&["diff", "a.png", "b.png", "--heatmap", "h.exr"]),
        &["--heatmap", ".png"],
    );
}

#[test]
fn a_light_radius_picks_the_light_mesh() {
    let dir = TempDir::new("radius-mesh");
    // The paper's mesh imitates sphere lights with one radius, r = 0.3 R.
    let o = dir.run(&[
        "render",
        "base",
        "--width",
        "16",
        "--method",
        "lmm1",
        "--mesh-adaptive",
        "off",
        "--light-radius",
        "0.5",
        "--stats",
        "s.json",
        "-o",
        "a.png",
    ]);
    assert_success(&o);
    let s = dir.json("s.json");
    let level = &s["light_mesh"]["levels"][0];
    assert!(
        (level["radius"].as_f64().unwrap() - 0.15).abs() < 1e-6,
        "{level}"
    );
    assert!(s["light_mesh"]["adaptive"].is_null());
    // The adaptive mesh's finest step is the paper's (median object size /
    // 16: 0.1784 in `base`) or the light radius / 4 where that is coarser,
    // and its pyramid reaches the widest penumbra.
    for (radius, step, lattices) in [("0.5", 0.1784, 2), ("1", 0.25, 2), ("4", 1.0, 2)] {
        let o = dir.run(&[
            "render",
            "base",
            "--width",
            "16",
            "--method",
            "lmm1",
            "--light-radius",
            radius,
            "--stats",
            "s.json",
            "-o",
            "a.png",
        ]);
        assert_success(&o);
        let s = dir.json("s.json");
        let mesh = &s["light_mesh"];
        assert!(
            (mesh["levels"][0]["step"].as_f64().unwrap() - step).abs() < 1e-4,
            "{mesh}"
        );
        assert_eq!(mesh["adaptive"]["lattices_per_level"], lattices, "{mesh}");
    }
    // An explicit mesh flag wins.
    let o = dir.run(&[
        "render",
        "base",
        "--width",
        "16",
        "--method",
        "lmm1",
        "--light-radius",
        "0.5",
        "--mesh-step",
        "0.2",
        "--stats",
        "s.json",
        "-o",
        "a.png",
    ]);
    assert_success(&o);
    let s = dir.json("s.json");
    assert!((s["light_mesh"]["levels"][0]["step"].as_f64().unwrap() - 0.2).abs() < 1e-6);
}

#[test]
fn the_adaptive_mesh_reports_its_decisions_and_its_flags_are_checked() {
    let dir = TempDir::new("adaptive");
    let o = dir.run(&[
        "render", "base", "--width", "64", "--method", "lmm", "--stats", "s.json", "-o", "a.png",
    ]);
    assert_success(&o);
    assert!(
        stderr(&o).contains("adaptive: 2 lattice(s) per level"),
        "{}",
        stderr(&o)
    );
    let s = dir.json("s.json");
    let a = &s["light_mesh"]["adaptive"];
    let d = &a["decisions"];
    let n = |k: &str| d[k].as_u64().unwrap_or_else(|| panic!("{k} in {a}"));
    assert!(n("agreed") > 0 && n("partial") > 0, "{a}");
    // Every pair near an edge ends one way.
    let kernels: u64 = d["kernels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(
        n("unblocked") + n("out_of_cone") + n("narrow_agreed") + n("narrow_traced") + kernels,
        n("partial"),
        "{a}"
    );
    assert!(a["distance_bytes"].as_u64().unwrap() > 0, "{a}");
    assert!(a["mean_penumbra_radius"].as_f64().unwrap() > 0.0, "{a}");
    let by: Vec<u64> = a["computed_by_lattice"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(by.len(), 2);
    assert_eq!(
        by.iter().sum::<u64>(),
        s["light_mesh"]["computed_points"].as_u64().unwrap()
    );
    for (args, flag) in [
        (&["--mesh-levels", "0"][..], "--mesh-levels"),
        (&["--mesh-levels", "9"][..], "--mesh-levels"),
        (&["--mesh-adaptive", "maybe"][..], "--mesh-adaptive"),
        (&["--mesh-weights", "gauss"][..], "--mesh-weights"),
    ] {
        let mut all = vec![
            "render", "base", "--width", "8", "--method", "lmm", "-o", "b.png",
        ];
        all.extend_from_slice(args);
        let o = dir.run(&all);
        assert!(!o.status.success(), "{args:?}");
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(stderr(&o).contains(flag), "{args:?}: {}", stderr(&o));
    }
    // Box weights and one lattice per level are accepted.
    assert_success(&dir.run(&[
        "render",
        "base",
        "--width",
        "16",
        "--method",
        "lmm1",
        "--mesh-weights",
        "box",
        "--mesh-levels",
        "1",
        "-o",
        "c.png",
    ]));
}
