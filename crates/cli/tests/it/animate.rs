//! `lightmesh animate`: frames rendered in a sequence equal frames rendered
//! alone, bit for bit; shards and resumed runs give the same frames; the
//! statistics show the masks reused; bad keyframes exit 2.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common;
use common::{TempDir, no_gpu_adapter, ok, text};

/// A ball that moves over a floor, a second ball that stays, a light that
/// moves, a light that blinks, and a camera that moves: 13 frames (0.5 s at 24 fps, both ends).
const SCENE: &str = r#"
[camera]
position = [0, 4, 8]
look_at = [0, 0.5, 0]
width = 48
height = 36

[materials.white]
albedo = 0.7

[[objects]]
type = "quad"
material = "white"
size = [12, 12]

[[objects]]
type = "sphere"
name = "mover"
material = "white"
center = [0, 1, 0]
radius = 0.6

[[objects]]
type = "sphere"
name = "still"
material = "white"
center = [2.5, 0.5, -1]
radius = 0.5

[[lights]]
position = [2, 5, 2]
intensity = 40

[[lights]]
position = [-3, 4, 1]
intensity = 30

[animation]
fps = 4
duration = 3

[[animation.tracks]]
target = "objects.mover.translate"
times = [0, 3]
values = [[-2, 0, 0], [2, 0, 0]]

[[animation.tracks]]
target = "lights[0].position"
times = [0, 1.5, 3]
values = [[2, 5, 2], [0, 5, 3], [2, 5, 2]]
interpolation = "smooth"

[[animation.tracks]]
target = "lights[1].intensity"
times = [0, 1, 2]
values = [30, 5, 30]
interpolation = "step"

[[animation.tracks]]
target = "camera.position"
times = [0, 3]
values = [[0, 4, 8], [3, 4, 7]]
"#;

fn files(dir: &TempDir, sub: &str) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir.path(sub))
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn frames_in_a_sequence_equal_frames_rendered_alone_bit_for_bit() {
    let dir = TempDir::new("animate-alone");
    dir.write("anim.toml", SCENE);
    for method in ["lmm", "lmm1"] {
        let seq = format!("seq_{method}");
        let o = dir.run(&[
            "animate",
            "anim.toml",
            "-o",
            &format!("{seq}/f_##.exr"),
            "--method",
            method,
            "--stats",
            &format!("{seq}.json"),
            "-q",
        ]);
        ok(&o);
        let frames = files(&dir, &seq);
        // 0.5 s at 24 fps: frames 0..=12, the clip's end included.
        assert_eq!(frames.len(), 13, "{method}");
        for k in [0u32, 3, 7, 12] {
            let alone = format!("alone_{method}");
            let o = dir.run(&[
                "animate",
                "anim.toml",
                "-o",
                &format!("{alone}/f_##.exr"),
                "--method",
                method,
                "--frames",
                &k.to_string(),
                "-q",
            ]);
            ok(&o);
            let name = format!("f_{k:02}.exr");
            let a = std::fs::read(dir.path(&alone).join(&name)).unwrap();
            let s = &frames.iter().find(|(n, _)| *n == name).unwrap().1;
            assert!(
                a == *s,
                "{method}: frame {k} differs between the sequence and alone"
            );
        }
        // The moving objects and lights kept most masks; every frame after
        // the first reused some.
        let j = dir.json(&format!("{seq}.json"));
        let fr = j["frames"].as_array().unwrap();
        for f in &fr[1..] {
            assert!(f["masks_reused"].as_u64().unwrap() > 0, "{f}");
            assert!(f["lights_moved"].as_u64().unwrap() <= 1, "{f}");
        }
        // The moving ball changed bits: retraced on the masks kept, or
        // their masks dropped.
        let invalidated: u64 = fr
            .iter()
            .map(|f| {
                f["bits_retraced"].as_u64().unwrap() + f["masks_invalidated"].as_u64().unwrap()
            })
            .sum();
        assert!(invalidated > 0, "the moving ball invalidated nothing?");
    }
}

#[test]
fn camera_only_frames_reuse_every_mask() {
    let dir = TempDir::new("animate-camera");
    dir.write("anim.toml", SCENE);
    let o = dir.run(&[
        "animate",
        "anim.toml",
        "-o",
        "f/f_##.png",
        "--method",
        "lmm1",
        "--tracks",
        "camera,lights",
        "--frames",
        "0..5",
        "--stats",
        "s.json",
        "-q",
    ]);
    ok(&o);
    let j = dir.json("s.json");
    let fr = j["frames"].as_array().unwrap();
    assert_eq!(fr.len(), 6);
    // Frame 1 on: nothing invalidated (no object moved), light 0 moved.
    for f in &fr[1..] {
        assert_eq!(f["masks_invalidated"], 0, "{f}");
        assert_eq!(f["bits_retraced"], 0, "{f}");
        assert_eq!(f["objects_moved"], 0, "{f}");
    }
    let o = dir.run(&[
        "animate",
        "anim.toml",
        "-o",
        "c/f_##.png",
        "--method",
        "lmm1",
        "--tracks",
        "camera",
        "--frames",
        "0..5",
        "--stats",
        "c.json",
        "-q",
    ]);
    ok(&o);
    let j = dir.json("c.json");
    for f in &j["frames"].as_array().unwrap()[1..] {
        // Nothing moved that shadows: every mask reused, no segment retraced.
        assert_eq!(f["masks_invalidated"], 0, "{f}");
        assert_eq!(f["bits_retraced"], 0, "{f}");
        assert_eq!(f["segments_moved_lights"], 0, "{f}");
        assert!(f["masks_reused"].as_u64().unwrap() > 0, "{f}");
    }
}

#[test]
fn shards_and_resumed_runs_give_the_same_frames() {
    let dir = TempDir::new("animate-shards");
    dir.write("anim.toml", SCENE);
    // Not quiet: the summary says what was skipped (-q prints nothing).
    let base = ["animate", "anim.toml", "--method", "lmm1"];
    let run = |extra: &[&str]| {
        let mut a: Vec<&str> = base.to_vec();
        a.extend_from_slice(extra);
        dir.run(&a)
    };
    ok(&run(&["-o", "all/f_##.png"]));
    ok(&run(&["-o", "sh/f_##.png", "--shard", "0/3"]));
    assert_eq!(files(&dir, "sh").len(), 5);
    ok(&run(&["-o", "sh/f_##.png", "--shard", "1/3"]));
    ok(&run(&["-o", "sh/f_##.png", "--shard", "2/3"]));
    assert_eq!(files(&dir, "all"), files(&dir, "sh"));
    // A rerun skips what is on disk; --overwrite renders again.
    let o = run(&["-o", "sh/f_##.png"]);
    ok(&o);
    assert!(
        text(&o.stderr).contains("0 frames rendered, 13 skipped"),
        "{}",
        text(&o.stderr)
    );
    // Other settings: the frames kept are named as made with the old ones.
    let o = run(&["-o", "sh/f_##.png", "--spp", "4"]);
    ok(&o);
    assert!(
        text(&o.stderr).contains(
            "warning: 13 frames kept on disk were rendered with other settings (spp 1 -> 4)"
        ),
        "{}",
        text(&o.stderr)
    );
    let o = run(&["-o", "sh/f_##.png", "--overwrite", "--frames", "3..4"]);
    ok(&o);
    assert!(
        text(&o.stderr).contains("2 frames rendered, 0 skipped"),
        "{}",
        text(&o.stderr)
    );
    let o = run(&["-o", "sh/f_##.png", "--frames", "3..3"]);
    assert!(
        text(&o.stderr).contains("0 frames rendered, 1 skipped")
            && text(&o.stderr).contains("render 0.00 s"),
        "{}",
        text(&o.stderr)
    );
    // Not a terminal (a job's log): every frame still has its line.
    let o = run(&["-o", "sh/f_##.png", "--overwrite", "--frames", "0..2"]);
    ok(&o);
    let lines = text(&o.stderr)
        .lines()
        .filter(|l| l.starts_with("frame "))
        .count();
    assert_eq!(lines, 3, "{}", text(&o.stderr));
    // -q: nothing but errors.
    let mut quiet = base.to_vec();
    quiet.extend_from_slice(&["-o", "sh/f_##.png", "-q"]);
    let o = dir.run(&quiet);
    ok(&o);
    assert!(text(&o.stderr).is_empty(), "{}", text(&o.stderr));
    assert_eq!(files(&dir, "all"), files(&dir, "sh"));
}

#[test]
fn a_killed_run_resumes_with_no_frame_lost_or_corrupt() {
    let dir = TempDir::new("animate-kill");
    dir.write("anim.toml", SCENE);
    ok(&dir.run(&[
        "animate",
        "anim.toml",
        "-o",
        "ref/f_##.png",
        "--method",
        "lmm",
        "-q",
        "--width",
        "160",
    ]));
    let mut child = Command::new(env!("CARGO_BIN_EXE_lightmesh"))
        .args([
            "animate",
            "anim.toml",
            "-o",
            "run/f_##.png",
            "--method",
            "lmm",
            "-q",
            "--width",
            "160",
        ])
        .current_dir(dir.path(""))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once it has written a frame or two (or give up waiting).
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(20) {
        let done = std::fs::read_dir(dir.path("run"))
            .map(|d| {
                d.filter(|e| {
                    !e.as_ref()
                        .unwrap()
                        .file_name()
                        .to_string_lossy()
                        .starts_with('.')
                })
                .count()
            })
            .unwrap_or(0);
        if done >= 2 {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = files(&dir, "run").len();
    assert!(
        (1..48).contains(&before),
        "killed after {before} of 48 frames"
    );
    // Every frame written so far is whole.
    let reference = files(&dir, "ref");
    for (name, bytes) in files(&dir, "run") {
        assert!(
            reference.contains(&(name.clone(), bytes)),
            "{name} is not the finished frame"
        );
    }
    let o = dir.run(&[
        "animate",
        "anim.toml",
        "-o",
        "run/f_##.png",
        "--method",
        "lmm",
        "--width",
        "160",
    ]);
    ok(&o);
    assert!(
        text(&o.stderr).contains(&format!("{} skipped", before)),
        "{}",
        text(&o.stderr)
    );
    assert_eq!(files(&dir, "run"), reference);
    // No partial file is left behind.
    let hidden: Vec<_> = std::fs::read_dir(dir.path("run"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".partial."))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");
}

#[test]
fn the_preview_is_a_gif_of_every_frame_and_built_ins_animate() {
    let dir = TempDir::new("animate-preview");
    let o = dir.run(&[
        "animate",
        "base",
        "-o",
        "b/f_###.png",
        "--frames",
        "0..3",
        "--width",
        "40",
        "--preview",
        "base.gif",
        "-q",
    ]);
    ok(&o);
    let file = std::fs::File::open(dir.path("base.gif")).unwrap();
    let decoder = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(file)).unwrap();
    use image::AnimationDecoder;
    let frames = decoder.into_frames().collect_frames().unwrap();
    assert_eq!(frames.len(), 4);
    // The camera orbits: the frames differ.
    assert_ne!(frames[0].buffer(), frames[3].buffer());
    // A shard of two shows every other frame, each held twice as long: the
    // preview plays at the animation's speed.
    let o = dir.run(&[
        "animate",
        "base",
        "-o",
        "s/f_###.png",
        "--frames",
        "0..3",
        "--width",
        "40",
        "--shard",
        "0/2",
        "--preview",
        "shard.gif",
        "-q",
    ]);
    ok(&o);
    let file = std::fs::File::open(dir.path("shard.gif")).unwrap();
    let decoder = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(file)).unwrap();
    let shard = decoder.into_frames().collect_frames().unwrap();
    assert_eq!(shard.len(), 2);
    let ms = |f: &image::Frame| {
        let (n, d) = f.delay().numer_denom_ms();
        n as f64 / d as f64
    };
    let (one, two) = (ms(&frames[0]), ms(&shard[0]));
    assert!(
        (two - 2.0 * one).abs() <= 10.0,
        "{one} ms a frame, {two} ms a shard's frame"
    );
}

/// A glTF file with its buffer beside it: a square on an arm that swings
/// over a floor (translation and rotation of the arm, LINEAR), the camera
/// moving in (a second animation, as Blender writes one per action).
fn animated_gltf(dir: &TempDir) {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut add = |data: &[f32], ty: &str, count: usize| {
        views.push(
            serde_json::json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len() * 4}),
        );
        bin.extend(data.iter().flat_map(|x| x.to_le_bytes()));
        accessors.push(serde_json::json!({"bufferView": views.len() - 1, "componentType": 5126, "count": count, "type": ty}));
        accessors.len() - 1
    };
    #[rustfmt::skip]
    let square = add(&[-1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 1.0, 1.0, 0.0, -1.0, -1.0, 0.0, 1.0, 1.0, 0.0, -1.0, 1.0, 0.0], "VEC3", 6);
    let times = add(&[0.0, 1.0, 2.0], "SCALAR", 3);
    let arm_t = add(&[-3.0, 0.0, 0.0, 0.0, 2.0, 0.0, 3.0, 0.0, 0.0], "VEC3", 3);
    let h = std::f32::consts::FRAC_1_SQRT_2;
    #[rustfmt::skip]
    let arm_r = add(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, h, h, 0.0, 0.0, 1.0, 0.0], "VEC4", 3);
    let cam_t = add(&[0.0, 0.0, 12.0, 0.0, 0.0, 9.0, 0.0, 0.0, 12.0], "VEC3", 3);
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0, 2, 3]}],
        "nodes": [
            {"name": "Arm", "children": [1]},
            {"name": "Square", "mesh": 0, "translation": [1.5, 0, 0]},
            {"name": "Cam", "camera": 0, "translation": [0, 0, 12]},
            {"name": "Floor", "mesh": 0, "translation": [0, 0, -1], "scale": [8, 8, 1]}
        ],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.9, "aspectRatio": 1.333, "znear": 0.1}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": square}}]}],
        "animations": [
            {"name": "ArmAction",
             "samplers": [{"input": times, "output": arm_t}, {"input": times, "output": arm_r}],
             "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}},
                          {"sampler": 1, "target": {"node": 0, "path": "rotation"}}]},
            {"name": "CamAction",
             "samplers": [{"input": times, "output": cam_t}],
             "channels": [{"sampler": 0, "target": {"node": 2, "path": "translation"}}]}
        ],
        "buffers": [{"byteLength": bin.len(), "uri": "anim.bin"}],
        "bufferViews": views,
        "accessors": accessors
    });
    std::fs::write(dir.path("anim.bin"), &bin).unwrap();
    dir.write("anim.gltf", &doc.to_string());
}

#[test]
fn gltf_animations_play() {
    let dir = TempDir::new("animate-gltf");
    animated_gltf(&dir);
    let o = dir.run(&[
        "animate",
        "anim.gltf",
        "-o",
        "g/f_#.png",
        "--fps",
        "2",
        "--width",
        "48",
        "--height",
        "36",
        "--stats",
        "g.json",
    ]);
    ok(&o);
    let log = text(&o.stderr);
    assert!(
        log.contains("animations played together (they animate different nodes): \"ArmAction\" (animations[0]), \"CamAction\" (animations[1])"),
        "{log}"
    );
    // 2 s at 2 fps: five frames (t = 0 .. 2 s inclusive); the square moves
    // in every frame after the first, and so does the camera.
    let frames = files(&dir, "g");
    assert_eq!(frames.len(), 5);
    let j = dir.json("g.json");
    let fr = j["frames"].as_array().unwrap();
    for f in &fr[1..] {
        assert_eq!(f["objects_moved"].as_u64(), Some(1), "{f}");
    }
    assert!(frames.windows(2).all(|w| w[0].1 != w[1].1));
    // --tracks camera: the nodes move the camera only.
    let o = dir.run(&[
        "animate",
        "anim.gltf",
        "-o",
        "c/f_#.png",
        "--fps",
        "2",
        "--width",
        "48",
        "--height",
        "36",
        "--stats",
        "c.json",
        "--tracks",
        "camera",
        "-q",
    ]);
    ok(&o);
    let j = dir.json("c.json");
    let fr = j["frames"].as_array().unwrap();
    assert!(
        fr.iter().all(|f| f["objects_moved"].as_u64() == Some(0)),
        "{j}"
    );
    assert_ne!(files(&dir, "c")[0].1, files(&dir, "c")[2].1);
    // At 24 fps the clip's keys (0 to 2 s) span frames 0..=48, as Blender
    // numbers them: its last pose is frame 48 (the same image as the 2 fps
    // run's frame 4, t = 2 s), and 49 is past the end.
    let last = |frames: &str, out: &str| {
        dir.run(&[
            "animate",
            "anim.gltf",
            "-o",
            out,
            "--fps",
            "24",
            "--frames",
            frames,
            "--width",
            "48",
            "--height",
            "36",
            "-q",
        ])
    };
    ok(&last("48..48", "b/f_##.png"));
    assert_eq!(
        std::fs::read(dir.path("b/f_48.png")).unwrap(),
        std::fs::read(dir.path("g/f_4.png")).unwrap()
    );
    let o = last("49..49", "b/f_##.png");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("frames 0..48"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn bad_animation_input_exits_2() {
    let dir = TempDir::new("animate-bad");
    let err = |args: &[&str], want: &str| {
        let o = dir.run(args);
        let e = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert!(!e.contains("panicked"), "{e}");
        assert!(e.contains(want), "{e:?} lacks {want:?}");
    };
    err(
        &["animate", "many", "-o", "x/f_#.png"],
        "many: the scene has no animation",
    );
    dir.write("anim.toml", SCENE);
    err(
        &["animate", "anim.toml", "--frames", "0..99"],
        "--frames: frame 99 is past the end",
    );
    err(
        &["animate", "anim.toml", "--shard", "3/3"],
        "--shard: \"3/3\" is not I/N",
    );
    err(
        &["animate", "anim.toml", "--tracks", "sky"],
        "--tracks: unknown kind \"sky\"",
    );
    err(
        &["animate", "anim.toml", "--device", "gpu", "--spp", "4"],
        "--device gpu traces one ray per pixel centre",
    );
    err(
        &["animate", "anim.toml", "-o", "f_#.jpg"],
        "unsupported output format",
    );
    let bad = |from: &str, to: &str| SCENE.replacen(from, to, 1);
    dir.write("unsorted.toml", &bad("times = [0, 3]", "times = [3, 0]"));
    err(
        &["animate", "unsorted.toml"],
        "animation.tracks[0].times[1]: 0 does not come after 3",
    );
    dir.write(
        "nan.toml",
        &bad("values = [30, 5, 30]", "values = [30, nan, 30]"),
    );
    err(
        &["animate", "nan.toml"],
        "animation.tracks[2].values[1]: [NaN, NaN, NaN] is not finite",
    );
    dir.write(
        "target.toml",
        &bad("objects.mover.translate", "objects.nobody.translate"),
    );
    err(
        &["animate", "target.toml"],
        "animation.tracks[0].target: no object named \"nobody\"",
    );
    dir.write(
        "count.toml",
        &bad("values = [[-2, 0, 0], [2, 0, 0]]", "values = [[-2, 0, 0]]"),
    );
    err(
        &["animate", "count.toml"],
        "animation.tracks[0].keys: 2 times for 1 values",
    );
}

/// `render --frame N` renders what `animate` writes as frame N, and says
/// so when there is no such frame or no animation.
#[test]
fn render_frame_is_animates_frame() {
    let dir = TempDir::new("render-frame");
    ok(&dir.run(&[
        "animate",
        "base",
        "-o",
        "a/f_##.png",
        "--frames",
        "7..7",
        "--width",
        "40",
        "-q",
    ]));
    ok(&dir.run(&[
        "render", "base", "--frame", "7", "--width", "40", "-o", "r7.png", "-q",
    ]));
    assert_eq!(
        std::fs::read(dir.path("a/f_07.png")).unwrap(),
        std::fs::read(dir.path("r7.png")).unwrap()
    );
    let o = dir.run(&[
        "render", "base", "--frame", "0", "--width", "40", "-o", "r0.png",
    ]);
    ok(&o);
    assert_ne!(
        std::fs::read(dir.path("r0.png")).unwrap(),
        std::fs::read(dir.path("r7.png")).unwrap(),
        "the scene moves between frames 0 and 7"
    );
    let o = dir.run(&["render", "base", "--frame", "100000", "-o", "x.png"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("past the end"),
        "{}",
        text(&o.stderr)
    );
    let o = dir.run(&["render", "many", "--frame", "1", "-o", "x.png"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("has no animation"),
        "{}",
        text(&o.stderr)
    );
}

/// A ball that rolls off the floor's edge: the scene's bounds grow from
/// frame to frame, while the light mesh covers the whole animation's.
const LEAVING: &str = r#"
[camera]
position = [0, 6, 10]
look_at = [-2, 0.5, 0]
width = 40
height = 30

[materials.white]
albedo = 0.7

[[objects]]
type = "quad"
material = "white"
size = [8, 8]

[[objects]]
type = "sphere"
name = "mover"
material = "white"
center = [0, 1, 0]
radius = 0.6

[[lights]]
position = [2, 5, 2]
intensity = 40

[animation]
fps = 2
duration = 1

[[animation.tracks]]
target = "objects.mover.translate"
times = [0, 1]
values = [[0, 0, 0], [-7, 0, 0]]
"#;

/// `render --frame N` draws `animate`'s frame N on the lattice the whole
/// animation shares, not on one of the frame's own bounds: the same file,
/// on the CPU and on the GPU, where a moving object widens the bounds.
#[test]
fn render_frame_uses_the_animations_lattice() {
    let dir = TempDir::new("render-frame-lattice");
    dir.write("leaving.toml", LEAVING);
    for (name, args) in [
        ("cpu", &["--method", "lmm1"][..]),
        ("gpu", &["--device", "gpu", "--gpu-masks", "rays"][..]),
    ] {
        let mut all = vec!["animate", "leaving.toml", "-o"];
        let pattern = format!("{name}/f_#.exr");
        all.extend([pattern.as_str(), "-q"]);
        all.extend(args);
        let o = dir.run(&all);
        if name == "gpu" && no_gpu_adapter(&o) {
            return;
        }
        ok(&o);
        for f in ["0", "1"] {
            let alone = format!("{name}-{f}.exr");
            let mut all = vec!["render", "leaving.toml", "--frame", f, "-o", &alone, "-q"];
            all.extend(args);
            ok(&dir.run(&all));
            assert!(
                std::fs::read(dir.path(&format!("{name}/f_{f}.exr"))).unwrap()
                    == std::fs::read(dir.path(&alone)).unwrap(),
                "{name}: frame {f} differs between animate and render --frame"
            );
        }
    }
}

/// `animate --device gpu`: frames 0 to 3 of the test scene (a ball, a light
/// and the camera move), with RRTA and with LMM1 by rays; the first and last are the
/// images `render --frame N --device gpu` writes, though LMM1's frames
/// after the first keep the last frame's masks.
#[test]
fn animate_on_the_gpu_renders_each_frame_as_render_does() {
    let dir = TempDir::new("animate-gpu");
    dir.write("anim.toml", SCENE);
    for (name, args) in [
        ("rrta", &["--method", "rrta"][..]),
        ("lmm1", &["--method", "lmm1", "--gpu-masks", "rays"][..]),
    ] {
        let pattern = format!("{name}/f_#.png");
        let stats = format!("{name}.json");
        let mut all = vec![
            "animate",
            "anim.toml",
            "--device",
            "gpu",
            "--frames",
            "0..3",
        ];
        all.extend(["-o", &pattern, "-q", "--stats", &stats]);
        all.extend(args);
        let o = dir.run(&all);
        if no_gpu_adapter(&o) {
            return;
        }
        ok(&o);
        let j = dir.json(&stats);
        let frames = j["frames"].as_array().unwrap();
        for (k, f) in frames.iter().enumerate() {
            let reused = f["masks_reused"].as_u64().unwrap();
            assert_eq!(reused > 0, name == "lmm1" && k > 0, "{name}: {f}");
        }
        // The ball and the light moved: some kept bits were traced again.
        let retraced: u64 = frames
            .iter()
            .map(|f| f["bits_retraced"].as_u64().unwrap())
            .sum();
        assert_eq!(retraced > 0, name == "lmm1", "{name}");
        for f in [0, 3] {
            let alone = format!("{name}-{f}.png");
            let mut all = vec!["render", "anim.toml", "--device", "gpu", "--frame"];
            let frame = f.to_string();
            all.extend([frame.as_str(), "-o", &alone, "-q"]);
            all.extend(args);
            ok(&dir.run(&all));
            let seq = std::fs::read(dir.path(&format!("{name}/f_{f}.png"))).unwrap();
            assert!(
                seq == std::fs::read(dir.path(&alone)).unwrap(),
                "{name}: frame {f} differs between animate and render"
            );
        }
        assert_ne!(
            std::fs::read(dir.path(&format!("{name}/f_0.png"))).unwrap(),
            std::fs::read(dir.path(&format!("{name}/f_3.png"))).unwrap(),
            "{name}: the scene moves between frames 0 and 3"
        );
    }
}
