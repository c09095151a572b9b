//! `lightmesh view` in a real window: Xvfb's X server, lavapipe presenting,
//! xdotool's mouse and keys. One run takes a screenshot; a second drags a
//! light, saves with Ctrl+S and exits; the saved scene must render (with
//! `lightmesh render`) to the image the window showed, with the shadow
//! moved.
//!
//! Needs `xvfb-run`, `xdotool` and a Vulkan driver (Mesa's lavapipe). CI
//! installs them and sets `LIGHTMESH_REQUIRE_XVFB=1`, so the test fails
//! there without them; elsewhere it says it was skipped.

use crate::common;

use std::io::{BufRead, BufReader};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use common::TempDir;

/// The window's size, and the render's (small: the CPU renders it).
const SIZE: &str = "640x400";
const WIDTH: &str = "160";
const HEIGHT: &str = "120";

/// FLIP between the window's screenshot and `lightmesh render` of the saved
/// scene. Both are the same renderer on the same camera, so they are equal
/// pixel for pixel (measured: 0); the bound leaves room for a camera written
/// to TOML and read back a last bit apart.
const MAX_FLIP_SAVED: f64 = 0.01;
/// The least FLIP between the screenshots before and after the drag: the
/// light and its shadow moved (measured: 0.062 for light 2 of base dragged
/// 40 px at 160x120).
const MIN_FLIP_MOVED: f64 = 0.02;

fn has(tool: &str, arg: &str) -> bool {
    Command::new(tool)
        .arg(arg)
        .output()
        .is_ok_and(|o| o.status.success() || !o.stderr.is_empty() || !o.stdout.is_empty())
}

/// Whether the tools are there; without them, skipped (or failed where
/// required).
fn tools() -> bool {
    let missing: Vec<&str> = [("xvfb-run", "--help"), ("xdotool", "version")]
        .into_iter()
        .filter(|(t, a)| !has(t, a))
        .map(|(t, _)| t)
        .collect();
    if missing.is_empty() {
        return true;
    }
    assert!(
        std::env::var_os("LIGHTMESH_REQUIRE_XVFB").is_none(),
        "LIGHTMESH_REQUIRE_XVFB is set but {missing:?} are not installed (apt-get install xvfb xauth xdotool)"
    );
    eprintln!("SKIPPED: no {missing:?} (apt-get install xvfb xauth xdotool) to open a window");
    false
}

/// `lightmesh view` under its own X server; its stdout lines arrive on the
/// receiver, the first being `env DISPLAY XAUTHORITY` (printed by the shell
/// that starts it).
fn spawn_view(dir: &TempDir, args: &[&str]) -> (Session, Receiver<String>) {
    let mut child = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 800x600x24", "sh", "-c"])
        // Its own process group, so that a timeout ends Xvfb and the window
        // too (xvfb-run leaves them running when it is killed alone).
        .process_group(0)
        .arg(r#"echo "env $DISPLAY $XAUTHORITY"; exec "$0" "$@""#)
        .arg(env!("CARGO_BIN_EXE_lightmesh"))
        .arg("view")
        .args(args)
        .current_dir(dir.path(""))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("xvfb-run starts");
    let (tx, rx) = channel();
    let out = child.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    (Session(Some(child)), rx)
}

/// The next stdout line starting with `prefix`, within `secs` seconds.
fn next_line(rx: &Receiver<String>, prefix: &str, secs: u64) -> Option<String> {
    let end = Instant::now() + Duration::from_secs(secs);
    while let Some(left) = end.checked_duration_since(Instant::now()) {
        match rx.recv_timeout(left) {
            Ok(l) if l.starts_with(prefix) => return Some(l),
            Ok(_) => {}
            Err(_) => return None,
        }
    }
    None
}

/// Ends `child`'s process group (xvfb-run, Xvfb, the window).
fn kill_group(child: &Child) {
    let _ = Command::new("kill")
        .args(["-KILL", "--", &format!("-{}", child.id())])
        .status();
}

/// The window's processes, ended when the test ends, passed or not.
struct Session(Option<Child>);

impl Drop for Session {
    fn drop(&mut self) {
        if let Some(c) = &mut self.0 {
            kill_group(c);
            let _ = c.wait();
        }
    }
}

/// Waits for `child` to exit (its group killed after `secs` seconds);
/// whether it succeeded, and its stderr.
fn finish(mut session: Session, secs: u64) -> (bool, String) {
    let mut child = session.0.take().unwrap();
    let end = Instant::now() + Duration::from_secs(secs);
    let ok = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status.success();
        }
        if Instant::now() > end {
            kill_group(&child);
            let _ = child.wait();
            break false;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        use std::io::Read;
        let _ = e.read_to_string(&mut err);
    }
    (ok, err)
}

fn flip(a: &Path, b: &Path) -> f64 {
    let a = lightmesh_metrics::read::read_image(a).unwrap();
    let b = lightmesh_metrics::read::read_image(b).unwrap();
    lightmesh_metrics::compare(&a, &b).unwrap().metrics.flip
}

/// `markers GEN I:X,Y ...` as the generation and the markers.
fn markers(line: &str) -> (u64, Vec<(usize, f32, f32)>) {
    let mut it = line.split_whitespace().skip(1);
    let generation = it.next().unwrap().parse().unwrap();
    let m = it
        .map(|m| {
            let (i, xy) = m.split_once(':').unwrap();
            let (x, y) = xy.split_once(',').unwrap();
            (i.parse().unwrap(), x.parse().unwrap(), y.parse().unwrap())
        })
        .collect();
    (generation, m)
}

struct X {
    display: String,
    xauthority: String,
}

impl X {
    /// The X server of a session from [`spawn_view`], from its first line.
    fn of(rx: &Receiver<String>) -> Self {
        let env = next_line(rx, "env ", 30).expect("xvfb-run started no shell");
        let mut env = env.split_whitespace().skip(1);
        Self {
            display: env.next().unwrap().to_string(),
            xauthority: env.next().unwrap_or("").to_string(),
        }
    }

    /// The id of the view's window.
    fn window(&self) -> String {
        let found = self.tool(&["search", "--sync", "--name", "lightmesh view"]);
        found.lines().next().unwrap().to_string()
    }

    fn tool(&self, args: &[&str]) -> String {
        let o = Command::new("xdotool")
            .args(args)
            .env("DISPLAY", &self.display)
            .env("XAUTHORITY", &self.xauthority)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "xdotool {args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).trim().to_string()
    }
}

#[test]
fn a_dragged_light_is_saved_and_renders_as_the_window_showed_it() {
    if !tools() {
        return;
    }
    let t0 = Instant::now();
    let dir = TempDir::new("view");
    let common = [
        "base", "--size", SIZE, "--width", WIDTH, "--height", HEIGHT, "--spp", "1", "--method",
        "lmm1",
    ];

    // 1. The window as it opens.
    let mut args = common.to_vec();
    args.extend(["--screenshot", "before.png", "--after-frames", "2"]);
    let (child, _rx) = spawn_view(&dir, &args);
    let (ok, err) = finish(child, 60);
    assert!(
        ok && dir.path("before.png").is_file(),
        "the first run failed: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let o = dir.run(&[
        "render", "base", "--method", "lmm1", "--width", WIDTH, "--height", HEIGHT, "-o",
        "base.png",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f_open = flip(&dir.path("base.png"), &dir.path("before.png"));
    eprintln!("FLIP window as opened vs render base: {f_open:.5}");
    assert!(
        f_open < MAX_FLIP_SAVED,
        "the window's first image is not base's render: FLIP {f_open}"
    );

    // 2. Drag a light 40 px right, save with Ctrl+S, exit.
    let mut args = common.to_vec();
    args.extend([
        "--print-markers",
        "--exit-after-save",
        "--screenshot",
        "after.png",
        "--output-scene",
        "saved.toml",
    ]);
    let (child, rx) = spawn_view(&dir, &args);
    let x = X::of(&rx);
    let first = next_line(&rx, "markers ", 60);
    let Some(first) = first else {
        let (_, err) = finish(child, 1);
        panic!("no markers printed: {err}");
    };
    let (generation, marks) = markers(&first);
    let &(light, mx, my) = marks
        .first()
        .unwrap_or_else(|| panic!("no light in view: {first}"));
    let window = x.window();
    let (mx, my) = (mx.round() as i32, my.round() as i32);
    x.tool(&[
        "mousemove",
        "--window",
        &window,
        &mx.to_string(),
        &my.to_string(),
    ]);
    x.tool(&["mousedown", "1"]);
    for dx in [5, 10, 20, 30, 40] {
        std::thread::sleep(Duration::from_millis(30));
        x.tool(&[
            "mousemove",
            "--window",
            &window,
            &(mx + dx).to_string(),
            &my.to_string(),
        ]);
    }
    x.tool(&["mouseup", "1"]);
    // The finished render of the moved light, then the save.
    let mut moved = false;
    while let Some(l) = next_line(&rx, "markers ", 60) {
        let (g, m) = markers(&l);
        if g > generation
            && m.iter()
                .any(|&(i, px, _)| i == light && (px - mx as f32 - 40.0).abs() < 2.0)
        {
            moved = true;
            break;
        }
    }
    assert!(moved, "the marker did not follow the drag");
    // No window manager gives the window the keyboard: focus it first.
    x.tool(&["windowfocus", "--sync", &window]);
    x.tool(&["key", "ctrl+s"]);
    let (ok, err) = finish(child, 60);
    assert!(ok, "the second run failed: {err}");
    assert!(!err.contains("panicked"), "{err}");

    // (b) The saved light moved, and so did its shadow.
    let saved = lightmesh_view::Document::open(dir.path("saved.toml").to_str().unwrap()).unwrap();
    let base = lightmesh_view::Document::open("base").unwrap();
    let (p0, p1) = (
        base.lights()[light].position.unwrap(),
        saved.lights()[light].position.unwrap(),
    );
    assert!(
        p0.distance(p1) > 0.1,
        "light {light} did not move: {p0} -> {p1}"
    );
    let f_moved = flip(&dir.path("before.png"), &dir.path("after.png"));
    eprintln!("FLIP before vs after the drag: {f_moved:.5}");
    assert!(
        f_moved > MIN_FLIP_MOVED,
        "the image did not change: FLIP {f_moved}"
    );

    // (a) The saved scene renders to what the window showed.
    let o = dir.run(&[
        "render",
        "saved.toml",
        "--method",
        "lmm1",
        "-o",
        "saved.png",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f_saved = flip(&dir.path("saved.png"), &dir.path("after.png"));
    eprintln!("FLIP window after the drag vs render saved.toml: {f_saved:.5}");
    assert!(
        f_saved < MAX_FLIP_SAVED,
        "the saved scene renders otherwise than the window showed: FLIP {f_saved}"
    );
    eprintln!("view test: {:.1} s", t0.elapsed().as_secs_f64());
}

/// Ctrl+R ("Render final") writes the CPU renderer's image of the view at
/// the render size, method and --spp: the one `lightmesh render` gives for
/// the scene saved from the same view.
#[test]
fn render_final_writes_what_render_gives_for_the_saved_scene() {
    if !tools() {
        return;
    }
    let dir = TempDir::new("view-final");
    let args = [
        "base",
        "--size",
        SIZE,
        "--width",
        WIDTH,
        "--height",
        HEIGHT,
        "--spp",
        "4",
        "--method",
        "lmm1",
        "--print-markers",
        "--exit-after-save",
        "--final-output",
        "final.png",
        "--output-scene",
        "saved.toml",
    ];
    let (child, rx) = spawn_view(&dir, &args);
    let x = X::of(&rx);
    if next_line(&rx, "markers ", 60).is_none() {
        let (_, err) = finish(child, 1);
        panic!("the window showed no finished image: {err}");
    }
    let window = x.window();
    x.tool(&["windowfocus", "--sync", &window]);
    x.tool(&["key", "ctrl+r"]);
    let t0 = Instant::now();
    while !dir.path("final.png").is_file() && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(100));
    }
    x.tool(&["key", "ctrl+s"]);
    let (ok, err) = finish(child, 60);
    assert!(
        ok && dir.path("final.png").is_file(),
        "no final render: {err}"
    );
    assert!(err.contains("rendered final.png"), "{err}");
    let o = dir.run(&[
        "render",
        "saved.toml",
        "--method",
        "lmm1",
        "--spp",
        "4",
        "-o",
        "render.png",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f = flip(&dir.path("render.png"), &dir.path("final.png"));
    eprintln!("FLIP render final vs render saved.toml: {f:.5}");
    assert!(
        f < MAX_FLIP_SAVED,
        "render final differs from render of the saved scene: FLIP {f}"
    );
}

/// `--device gpu`: the GPU renderer draws the window's image, the one that
/// `lightmesh render --device gpu` writes for the same scene and size (on
/// lavapipe here: `--device auto` would pick the CPU renderer there, as the
/// test above has it).
#[test]
fn the_gpu_renderer_draws_the_window_as_render_on_the_gpu_does() {
    if !tools() {
        return;
    }
    let dir = TempDir::new("view-gpu");
    let (w, h) = ("64", "48");
    // Depth-map masks are filled each frame; masks by rays are kept from
    // the first frame to the ones the screenshot waits for.
    for masks in ["depth-maps", "rays"] {
        let shot = format!("window-{masks}.png");
        let args = [
            "base",
            "--size",
            SIZE,
            "--width",
            w,
            "--height",
            h,
            "--method",
            "lmm1",
            "--device",
            "gpu",
            "--gpu-masks",
            masks,
            "--screenshot",
            &shot,
            "--after-frames",
            "2",
        ];
        let (child, _rx) = spawn_view(&dir, &args);
        let (ok, err) = finish(child, 120);
        assert!(
            ok && dir.path(&shot).is_file(),
            "{masks}: the window failed: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        let render = format!("render-{masks}.png");
        let o = dir.run(&[
            "render",
            "base",
            "--device",
            "gpu",
            "--method",
            "lmm1",
            "--gpu-masks",
            masks,
            "--width",
            w,
            "--height",
            h,
            "-o",
            &render,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let f = flip(&dir.path(&render), &dir.path(&shot));
        eprintln!("FLIP window on the GPU ({masks}) vs render --device gpu: {f:.5}");
        assert!(
            f < MAX_FLIP_SAVED,
            "{masks}: the window's GPU image is not render --device gpu's: FLIP {f}"
        );
    }
}

/// Bad input to `view` is refused before any window opens, with exit code
/// 2 and the file named once (no display is needed).
#[test]
fn a_missing_scene_and_bad_flags_are_refused_before_any_window() {
    let out = Command::new(env!("CARGO_BIN_EXE_lightmesh"))
        .args(["view", "no-such-scene.toml"])
        .env_remove("DISPLAY")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("no-such-scene.toml").count(), 1, "{err}");
    assert!(err.contains("file not found"), "{err}");
    // Bad flags too, before any window: each names its flag.
    for (args, flag) in [
        (&["--final-output", "final.bmp"][..], "--final-output"),
        (&["--device", "tpu"], "--device"),
        (&["--gpu-masks", "stencil"], "--gpu-masks"),
        (&["--spp", "0"], "--spp"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_lightmesh"))
            .arg("view")
            .args(args)
            .env_remove("DISPLAY")
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(flag), "{args:?}: {err}");
    }
}
