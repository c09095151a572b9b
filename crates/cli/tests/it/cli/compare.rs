//! `lightmesh compare`: the report and its images, in a headless browser, and its sweeps.

use super::*;

#[test]
fn compare_writes_a_report_whose_images_all_exist() {
    let dir = TempDir::new("compare");
    let o = dir.run(&[
        "compare",
        "base",
        "-o",
        "report",
        "--width",
        "40",
        "--light-samples",
        "4",
        "--quiet",
    ]);
    assert_success(&o);
    let report = dir.path("report");
    let html = fs::read_to_string(report.join("index.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    for method in ["rrta", "lmm1", "lmm", "reference"] {
        assert!(
            html.contains(&format!("<tr><th>{method}</th>")),
            "no row for {method}"
        );
    }
    // Every image the page references is in the folder, decodes, and is not blank.
    let mut srcs = 0;
    for part in html.split("src=\"").skip(1) {
        let src = &part[..part.find('"').unwrap()];
        assert!(
            !src.contains('/') && !src.starts_with("http"),
            "not a local file: {src}"
        );
        let img = read_png(&report.join(src));
        let first = img.get_pixel(0, 0).0;
        if !src.starts_with("reference-flip") {
            assert!(img.pixels().any(|p| p.0 != first), "{src} is blank");
        }
        srcs += 1;
    }
    assert_eq!(srcs, 4 * 3, "three images per method");
    assert_eq!(read_png(&report.join("lmm.png")).dimensions(), (40, 30));
    // The reference against itself: no error.
    assert!(html.contains("<tr><th>reference</th>"));
    assert!(html.contains("&infin;"));

    let o = dir.run(&[
        "compare",
        "base",
        "-o",
        "r2",
        "--methods",
        "lmm",
        "--width",
        "16",
        "--quiet",
        "--light-samples",
        "1",
    ]);
    assert_success(&o);
    let html = fs::read_to_string(dir.path("r2").join("index.html")).unwrap();
    assert!(html.contains("<tr><th>lmm</th>") && html.contains("<tr><th>reference</th>"));
    assert!(!html.contains("<tr><th>rrta</th>"));

    // A scene that gives no radius: its lights have the default one.
    dir.write("plain.toml", SCENE_TOML);
    assert_success(&dir.run(&[
        "compare",
        "plain.toml",
        "--width",
        "16",
        "--light-samples",
        "4",
        "-o",
        "r3",
    ]));
    assert!(dir.path("r3").join("index.html").exists());
    assert_input_error(
        &dir.run(&["compare", "base", "--methods", "lmm9", "-o", "r4"]),
        &["--methods", "lmm9"],
    );
}

/// A real browser opens the report: Debian's `chromium`, headless, takes a
/// screenshot. CI installs it and sets `LIGHTMESH_REQUIRE_CHROMIUM=1`, so the
/// test fails there without it; elsewhere it says it was skipped.
#[test]
fn the_report_renders_in_a_headless_browser() {
    let chromium = ["chromium", "chromium-browser"].into_iter().find(|c| {
        std::process::Command::new(c)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    });
    let Some(chromium) = chromium else {
        assert!(
            std::env::var_os("LIGHTMESH_REQUIRE_CHROMIUM").is_none(),
            "LIGHTMESH_REQUIRE_CHROMIUM is set but chromium is not installed"
        );
        eprintln!("SKIPPED: no chromium (apt-get install chromium) to open the report");
        return;
    };
    let dir = TempDir::new("browser");
    let o = dir.run(&[
        "compare",
        "base",
        "-o",
        "report",
        "--width",
        "64",
        "--light-samples",
        "4",
        "--quiet",
        "--sweep",
        "mesh-k=1.5,2",
    ]);
    assert_success(&o);
    let page = dir.path("report").join("index.html");
    let shot = dir.path("shot.png");
    let o = std::process::Command::new(chromium)
        .args([
            "--headless=new",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-logging=stderr",
        ])
        .arg(format!("--screenshot={}", shot.display()))
        .arg("--window-size=1000,1400")
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("chromium runs");
    let log = stderr(&o);
    assert!(o.status.success(), "chromium failed:\n{log}");
    assert!(!log.contains("CONSOLE"), "console messages:\n{log}");
    let img = read_png(&shot);
    // The page drew images: many distinct colours, not a blank page.
    let mut colours: Vec<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    colours.sort();
    colours.dedup();
    assert!(
        colours.len() > 500,
        "{} colours: a blank page?",
        colours.len()
    );
}

#[test]
fn compare_sweeps_mesh_parameters() {
    let dir = TempDir::new("sweep");
    let o = dir.run(&[
        "compare",
        "base",
        "-o",
        "r",
        "--methods",
        "lmm1,lmm",
        "--width",
        "24",
        "--light-samples",
        "1",
        "--quiet",
        "--sweep",
        "mesh-k=1.5,2",
        "mesh-step=0.2",
    ]);
    assert_success(&o);
    let html = fs::read_to_string(dir.path("r").join("index.html")).unwrap();
    assert!(html.contains("<h2>Parameter sweep</h2>") && html.contains("<circle"));
    for setting in ["mesh-k=1.5 mesh-step=0.2", "mesh-k=2 mesh-step=0.2"] {
        for method in ["lmm1", "lmm"] {
            let row = format!("<tr><th>{method}</th><td>{setting}</td>");
            assert!(html.contains(&row), "no sweep row {row}");
        }
    }
    // With the cost model: its plot is in the folder and on the page.
    let o = dir.run(&[
        "compare",
        "base",
        "-o",
        "cm",
        "--width",
        "16",
        "--light-samples",
        "1",
        "--quiet",
        "--cost-model",
    ]);
    assert_success(&o);
    let html = fs::read_to_string(dir.path("cm").join("index.html")).unwrap();
    assert!(html.contains("<img src=\"cost-model.svg\""));
    let svg = fs::read_to_string(dir.path("cm").join("cost-model.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("</svg>"));
    assert!(dir.path("cm").join("cost-model.csv").exists());
    for (sweep, part) in [
        ("mesh-k=0", "positive"),
        ("mesh-x=1", "not a sweepable"),
        ("mesh-k", "PARAM=V1"),
    ] {
        let o = dir.run(&["compare", "base", "-o", "r", "--sweep", sweep]);
        assert_input_error(&o, &["--sweep", part]);
    }
}
