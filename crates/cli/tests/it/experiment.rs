//! `lightmesh experiment cost-model` run for real on a tiny sweep: the CSV's
//! rows and columns, the table, the SVG, and the refusals of bad arguments.

use std::collections::HashMap;
use std::fs;
use std::path::Path;

use crate::common;
use common::TempDir;

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The CSV as one map from column name to value per row.
fn read_csv(path: &Path) -> Vec<HashMap<String, String>> {
    let csv = fs::read_to_string(path).unwrap();
    let mut lines = csv.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            assert_eq!(cells.len(), header.len(), "ragged row {l:?}");
            header
                .iter()
                .cloned()
                .zip(cells.iter().map(|c| c.to_string()))
                .collect()
        })
        .collect()
}

fn num(row: &HashMap<String, String>, col: &str) -> f64 {
    let v = row
        .get(col)
        .unwrap_or_else(|| panic!("no column {col:?} in {row:?}"));
    v.parse()
        .unwrap_or_else(|_| panic!("{col} = {v:?} is not a number"))
}

#[test]
fn tiny_sweep_writes_table_csv_and_plot() {
    let dir = TempDir::new("sweep");
    let o = dir.run(&[
        "experiment",
        "cost-model",
        "--lights",
        "1,8",
        "--resolutions",
        "64x48,96x72",
        "--repeat",
        "1",
        "--threads",
        "2",
        "-o",
        "out",
    ]);
    assert!(
        o.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        text(&o.stdout),
        text(&o.stderr)
    );
    let out = dir.0.join("out");

    // CSV: one row per (resolution, lights), in sweep order.
    let rows = read_csv(&out.join("cost-model.csv"));
    let configs: Vec<(f64, f64, f64)> = rows
        .iter()
        .map(|r| (num(r, "width"), num(r, "height"), num(r, "lights")))
        .collect();
    assert_eq!(
        configs,
        [
            (64.0, 48.0, 1.0),
            (64.0, 48.0, 8.0),
            (96.0, 72.0, 1.0),
            (96.0, 72.0, 8.0)
        ]
    );
    for r in &rows {
        assert_eq!(r["scene"], "many");
        let (w, h, nl) = (num(r, "width"), num(r, "height"), num(r, "lights"));
        for t in ["t_rrta_s", "t_lmm_s", "t_lmm1_s"] {
            let v = num(r, t);
            assert!(v > 0.0 && v < 60.0, "{t} = {v}");
        }
        // CPU seconds over all threads, where the system tells them.
        if cfg!(unix) {
            for t in ["t_rrta_cpu_s", "t_lmm_cpu_s", "t_lmm1_cpu_s"] {
                let v = num(r, t);
                assert!(v > 0.0 && v < 120.0, "{t} = {v}");
            }
        }
        for (dt, a, b) in [
            ("dt_lmm_s", "t_lmm_s", "t_rrta_s"),
            ("dt_lmm1_s", "t_lmm1_s", "t_rrta_s"),
        ] {
            assert!((num(r, dt) - (num(r, a) - num(r, b))).abs() < 1e-5);
        }
        assert!(num(r, "dt_lmm_est_s").is_finite() && num(r, "dt_lmm1_est_s").is_finite());
        // Every pixel sees the ground or a sphere in `many`; mirrors add
        // reflection points.
        let npix = num(r, "npix");
        assert!(npix >= 0.5 * w * h && npix <= 2.0 * w * h, "Npix {npix}");
        assert_eq!(num(r, "rrta_shading_points"), npix);
        // RRTA: at most one shadow segment per shading point and light, and
        // most lights are above most points.
        let shadow = num(r, "rrta_shadow_segments");
        assert!(shadow <= npix * nl && shadow >= 0.3 * npix * nl, "{shadow}");
        // LMM: N_LM masks of nL segments each; about 17 step-3 tests per
        // point at kI = 2 (33 points in the sphere, half above the surface).
        let n_lm = num(r, "n_lm");
        assert!(n_lm > 0.0 && n_lm < 40.0 * npix, "N_LM {n_lm}");
        assert_eq!(num(r, "lmm_mask_segments"), n_lm * nl);
        assert!(num(r, "n_lm1") > 0.0);
        let n_ki = num(r, "n_ki");
        assert!((5.0..40.0).contains(&n_ki), "n(kI) {n_ki}");
        assert!((num(r, "lmm_step3_tests") - n_ki * npix).abs() <= 1e-3 * n_ki * npix + 1.0);
        assert!(num(r, "radius") > 0.0 && num(r, "long") > num(r, "radius"));
        assert!(num(r, "c_long_s") > 0.0 && num(r, "c_short_s") < num(r, "c_long_s"));
        assert!(num(r, "rrta_mean_radiance") > 0.0);
    }
    // Total intensity is kept: 1 and 8 lights give images of similar
    // brightness (within a factor of 2).
    let ratio = num(&rows[0], "rrta_mean_radiance") / num(&rows[1], "rrta_mean_radiance");
    assert!((0.5..2.0).contains(&ratio), "brightness ratio {ratio}");

    // The table, in the file and on stdout.
    let md = fs::read_to_string(out.join("cost-model.md")).unwrap();
    assert!(md.contains("| resolution | nL |"), "{md}");
    assert!(md.contains("| 96x72 | 8 |"), "{md}");
    assert!(md.contains("Crossover"), "{md}");
    assert!(text(&o.stdout).contains(md.trim_end()));

    // The plot: an SVG with a solid curve per resolution and method, and the
    // legend naming the resolutions.
    let svg = fs::read_to_string(out.join("cost-model.svg")).unwrap();
    assert!(svg.trim_start().starts_with("<svg"), "{}", &svg[..100]);
    assert!(svg.trim_end().ends_with("</svg>"));
    assert!(svg.matches("<polyline").count() >= 4, "too few curves");
    assert!(svg.contains("64x48") && svg.contains("96x72"));
    assert!(svg.contains("LMM1"));

    // Atomic writes leave no temporary files.
    let names: Vec<String> = fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 3, "{names:?}");
}

#[test]
fn bad_arguments_exit_2_without_running() {
    let dir = TempDir::new("bad");
    fs::write(dir.0.join("a-file"), "x").unwrap();
    for (args, says) in [
        (&["--lights", "1,x"][..], "--lights"),
        (&["--lights", "0,4"][..], "--lights"),
        (&["--lights", ""][..], "--lights"),
        (&["--resolutions", "640by480"][..], "--resolutions"),
        (&["--resolutions", "40000x10"][..], "32768"),
        (&["--resolutions", "20000x20000"][..], "pixels"),
        (&["--scene", "nosuchscene"][..], "nosuchscene"),
        (&["--repeat", "0"][..], "--repeat"),
        (&["--threads", "0"][..], "--threads"),
        (&["--mesh-k", "0"][..], "--mesh-k"),
        (&["-o", "a-file"][..], "a-file"),
    ] {
        let mut all = vec!["experiment", "cost-model", "--lights", "1"];
        all.extend_from_slice(args);
        let o = dir.run(&all);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(
            err.contains(says),
            "{args:?}: {err:?} does not mention {says:?}"
        );
    }
    // Nothing was written for any of them.
    assert!(!dir.0.join("cost-model").exists());
}

#[test]
fn error_time_measures_every_method_against_a_truth_it_renders_once() {
    let dir = TempDir::new("error-time");
    let args = [
        "experiment",
        "error-time",
        "--scenes",
        "base,many",
        "--light-samples",
        "1,16",
        "--spp",
        "1,4",
        "--truth-samples",
        "64",
        "--truth-spp",
        "1",
        "--width",
        "24",
        "-o",
        "study",
    ];
    let o = dir.run(&args);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("rendering the converged reference"));
    let rows = read_csv(&dir.path("study").join("error-time.csv"));
    // Per scene and spp: rrta, lmm, lmm1 and two reference ladders' rungs.
    assert_eq!(rows.len(), 2 * 2 * 5);
    for r in &rows {
        assert!(num(r, "seconds") > 0.0, "{r:?}");
        assert!(
            num(r, "rmse_srgb8") >= 0.0 && num(r, "flip") >= 0.0,
            "{r:?}"
        );
    }
    // Every scene has a Pareto front, and more light samples at the same spp
    // come closer to the truth than one.
    for scene in ["base", "many"] {
        let mine: Vec<_> = rows.iter().filter(|r| r["scene"] == scene).collect();
        assert!(mine.iter().any(|r| r["pareto"] == "1"));
        let rung = |n: &str| {
            mine.iter()
                .find(|r| r["method"] == "reference" && r["light_samples"] == n && r["spp"] == "1")
                .map(|r| num(r, "rmse_srgb8"))
                .unwrap()
        };
        assert!(rung("16") < rung("1"), "{scene}");
    }
    let md = fs::read_to_string(dir.path("study").join("error-time.md")).unwrap();
    assert!(md.contains("| many | lmm 4 |"), "{md}");
    let svg = fs::read_to_string(dir.path("study").join("error-time.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("Pareto"));
    assert!(svg.contains("reference, 1..16 light samples, 4 spp"));
    // The truths are kept and read again; --images keeps every render.
    let mut again = args.to_vec();
    again.push("--images");
    let o = dir.run(&again);
    assert!(o.status.success());
    assert!(!text(&o.stderr).contains("rendering the converged reference"));
    for name in [
        "many-lmm-4.exr",
        "base-reference16-1.exr",
        "base-rrta-4.exr",
    ] {
        let path = dir.path("study").join("images").join(name);
        assert!(path.is_file(), "{} missing", path.display());
    }
    for bad in [
        &["--spp", "3"][..],
        &["--light-samples", "0"],
        &["--scenes", "nowhere"],
    ] {
        let mut a = vec!["experiment", "error-time", "-o", "bad"];
        a.extend_from_slice(bad);
        let o = dir.run(&a);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", text(&o.stderr));
    }
}

/// `error-time --device gpu`: the methods on the GPU against the CPU's
/// truth. RRTA and the reference method render on the GPU what they render
/// on the CPU (crates/gpu's tests), so their errors are the CPU study's.
#[test]
fn error_time_on_the_gpu_measures_against_the_cpus_truth() {
    let dir = TempDir::new("error-time-gpu");
    let common = [
        "experiment",
        "error-time",
        "--scenes",
        "base",
        "--light-samples",
        "1,16",
        "--spp",
        "1",
        "--truth-samples",
        "64",
        "--truth-spp",
        "1",
        "--width",
        "24",
        "--truths",
        "truths",
    ];
    let mut cpu = common.to_vec();
    cpu.extend(["-o", "cpu"]);
    let o = dir.run(&cpu);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let mut gpu = common.to_vec();
    gpu.extend(["-o", "gpu", "--device", "gpu"]);
    let o = dir.run(&gpu);
    if crate::common::no_gpu_adapter(&o) {
        return;
    }
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        !text(&o.stderr).contains("rendering the converged reference"),
        "the truth is read again, not rendered on the GPU"
    );
    let (cpu, gpu) = (
        read_csv(&dir.path("cpu").join("error-time.csv")),
        read_csv(&dir.path("gpu").join("error-time.csv")),
    );
    assert_eq!(cpu.len(), gpu.len());
    for (c, g) in cpu.iter().zip(&gpu) {
        assert_eq!(
            (&c["method"], &c["light_samples"]),
            (&g["method"], &g["light_samples"])
        );
        assert!(num(g, "seconds") > 0.0, "{g:?}");
        if c["method"] == "rrta" || c["method"] == "reference" {
            let (a, b) = (num(c, "rmse_srgb8"), num(g, "rmse_srgb8"));
            assert!((a - b).abs() < 0.01, "{}: CPU {a}, GPU {b}", c["method"]);
        }
    }
    let md = std::fs::read_to_string(dir.path("gpu").join("error-time.md")).unwrap();
    assert!(md.contains("the GPU"), "{md}");
    let o = dir.run(&[
        "experiment",
        "error-time",
        "--scenes",
        "base",
        "--spp",
        "1,4",
        "--device",
        "gpu",
        "-o",
        "bad",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("one ray per pixel centre"),
        "{}",
        text(&o.stderr)
    );
}
