//! Hostile and odd input at the CLI: files that are missing or declare
//! sizes it will not allocate, finite numbers whose products overflow,
//! outputs that would overwrite inputs, stale temporaries, names with
//! control characters, a closed pipe. Each gets a clear error or is handled;
//! none panics.

use std::fs;
use std::path::Path;

use crate::common;
use common::{SCENE_TOML, TempDir, assert_input_error, assert_success, stderr, stdout};

/// `diff` names a missing file as other commands do, and refuses an image
/// whose header declares a size it will not allocate, before allocating.
#[test]
fn diff_refuses_missing_files_and_declared_sizes_it_will_not_read() {
    let dir = TempDir::new("diff-bad");
    assert_success(&dir.run(&["render", "base", "--width", "4", "-o", "a.exr"]));
    let o = dir.run(&["diff", "missing.exr", "a.exr"]);
    assert_input_error(&o, &["missing.exr", "file not found"]);
    // The same EXR with its data window claiming 40000 x 40000 pixels.
    let mut bytes = std::fs::read(dir.path("a.exr")).unwrap();
    let key = b"dataWindow\0box2i\0";
    let at = bytes
        .windows(key.len())
        .position(|w| w == key)
        .expect("an EXR has a data window")
        + key.len()
        + 4;
    bytes[at + 8..at + 12].copy_from_slice(&39_999i32.to_le_bytes());
    bytes[at + 12..at + 16].copy_from_slice(&39_999i32.to_le_bytes());
    std::fs::write(dir.path("huge.exr"), bytes).unwrap();
    let o = dir.run(&["diff", "a.exr", "huge.exr"]);
    assert_input_error(
        &o,
        &["huge.exr", "40000x40000", "larger than lightmesh reads"],
    );
}

/// Output piped into a reader that stops early (`lightmesh scenes | head
/// -1`) ends the command without a panic.
#[cfg(unix)]
#[test]
fn a_closed_pipe_is_not_a_panic() {
    use std::process::{Command, Stdio};
    for args in [&["scenes"][..], &["info", "base"]] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_lightmesh"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("the lightmesh binary runs");
        // The reading end closes before the child has started to write.
        drop(child.stdout.take());
        let o = child.wait_with_output().unwrap();
        assert!(!stderr(&o).contains("panicked"), "{args:?}: {}", stderr(&o));
        assert_ne!(o.status.code(), Some(101), "{args:?}");
    }
}

/// Finite numbers whose derived quantities overflow 32-bit floats: a camera
/// 6e38 from its target renders (its view direction is computed in f64,
/// and a NaN ray would meet nothing rather than index out of bounds); an
/// object placed beyond f32's range is refused, naming it.
#[test]
fn finite_input_that_overflows_is_rendered_or_refused_never_a_panic() {
    let dir = TempDir::new("overflow");
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/base.toml"),
    )
    .unwrap();
    let far = base
        .replace("position = [0, 3.2, 9.5]", "position = [3e38, 2, 6]")
        .replace("look_at = [0, 0.9, 0]", "look_at = [-3e38, 0.8, 0]");
    dir.write("far.toml", &far);
    for method in ["rrta", "lmm", "reference"] {
        let o = dir.run(&["render", "far.toml", "--width", "16", "--method", method]);
        assert_success(&o);
    }
    let parallel = far.replace("up = [0, 1, 0]", "up = [1, 0, 0]");
    dir.write("parallel.toml", &parallel);
    let o = dir.run(&["render", "parallel.toml", "--width", "16"]);
    assert_input_error(&o, &["camera.up", "parallel"]);
    let placed = base.replace(
        "center = [0, 1, 0]\nradius = 1\n",
        "center = [3e38, 1, 0]\nradius = 1e38\n",
    );
    assert_ne!(placed, base);
    dir.write("placed.toml", &placed);
    // A light so bright that shading would overflow 32-bit floats.
    let bright = base.replace("intensity = 160", "intensity = 3.4e38");
    assert_ne!(bright, base);
    dir.write("bright.toml", &bright);
    let o = dir.run(&["render", "bright.toml", "--width", "16"]);
    assert_input_error(
        &o,
        &["bright.toml", "lights[0].intensity", "would overflow"],
    );
    let o = dir.run(&["render", "placed.toml", "--width", "16"]);
    assert_input_error(
        &o,
        &[
            "placed.toml",
            "mirror_sphere",
            "beyond the range of 32-bit floats",
        ],
    );
}

/// No output overwrites an input or another output; a folder-like or long
/// output name is judged before rendering; a killed render's temporary is
/// cleaned, a live writer's is not.
#[test]
fn outputs_never_overwrite_inputs_and_stale_temporaries_go() {
    let dir = TempDir::new("outputs");
    dir.write("s.toml", SCENE_TOML);
    assert_success(&dir.run(&["render", "base", "--width", "8", "-o", "a.png"]));
    assert_success(&dir.run(&["render", "base", "--width", "8", "-o", "b.png"]));
    for (args, flag) in [
        (
            &[
                "render", "base", "--width", "8", "-o", "o.png", "--stats", "o.png",
            ][..],
            "--stats",
        ),
        (
            &[
                "render", "s.toml", "--width", "8", "-o", "o.png", "--stats", "s.toml",
            ],
            "--stats",
        ),
        (
            &[
                "render", "s.toml", "--width", "8", "-o", "./o.png", "--stats", "o.png",
            ],
            "--stats",
        ),
        (&["info", "s.toml", "--json", "s.toml"], "--json"),
        (
            &["diff", "a.png", "b.png", "--heatmap", "a.png"],
            "--heatmap",
        ),
        (&["diff", "a.png", "b.png", "--json", "b.png"], "--json"),
    ] {
        let o = dir.run(args);
        assert_input_error(&o, &[flag, "is also"]);
    }
    assert_eq!(fs::read_to_string(dir.path("s.toml")).unwrap(), SCENE_TOML);
    assert!(!dir.path("o.png").exists());
    // A name ending in a separator is a folder, refused up front.
    let o = dir.run(&["render", "base", "--width", "8", "-o", "x.png/"]);
    assert_input_error(&o, &["x.png/", "folder"]);
    // The longest name a file system takes (255 bytes) renders.
    let long = format!("{}.png", "n".repeat(251));
    assert_success(&dir.run(&["render", "base", "--width", "8", "-o", &long]));
    assert!(dir.path(&long).is_file());
    // A dead writer's temporary goes, a live one's stays.
    let dead = std::process::Command::new("true").spawn().unwrap();
    let dead_pid = dead.id();
    dead.wait_with_output().unwrap();
    let stale = format!(".c.png.{dead_pid}.partial.png");
    let live = format!(".c.png.{}.partial.png", std::process::id());
    dir.write(&stale, "x");
    dir.write(&live, "x");
    assert_success(&dir.run(&["render", "base", "--width", "8", "-o", "c.png"]));
    assert!(
        !dir.path(&stale).exists(),
        "the dead writer's temporary is left"
    );
    assert!(
        dir.path(&live).exists(),
        "a live writer's temporary was removed"
    );
}

/// A scene's name never reaches the terminal with control characters or
/// bidirectional overrides in it.
#[test]
fn names_with_control_characters_are_escaped_in_summaries() {
    let dir = TempDir::new("names");
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/base.toml"),
    )
    .unwrap();
    let named = base.replace("name = \"base\"", "name = \"bad\\u001b[31mred\\u202eevil\"");
    assert_ne!(named, base);
    dir.write("n.toml", &named);
    for args in [
        &["render", "n.toml", "--width", "8"][..],
        &["info", "n.toml"],
    ] {
        let o = dir.run(args);
        assert_success(&o);
        // render's summary is on stderr, info's text (its data) on stdout.
        let out = format!("{}{}", stdout(&o), stderr(&o));
        assert!(
            !out.contains('\u{1b}') && !out.contains('\u{202e}'),
            "{args:?}: {out:?}"
        );
        assert!(
            out.contains("bad\\u{1b}[31mred\\u{202e}evil"),
            "{args:?}: {out:?}"
        );
    }
}

/// `diff`'s image loading on mutated files (a bounded, deterministic fuzz
/// that runs on every `cargo test`; docs/FUZZING.md): bytes of a small EXR
/// and PNG overwritten or the file cut short, each compared with the
/// original. Every run ends with metrics or a clear error naming the file,
/// never a panic or an abort.
#[test]
fn mutated_images_never_panic_diff() {
    let dir = TempDir::new("diff-mutated");
    for f in ["a.exr", "a.png"] {
        assert_success(&dir.run(&["render", "base", "--width", "8", "-o", f]));
    }
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        // xorshift64*: enough to spread the mutations.
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        state.wrapping_mul(0x2545_f491_4f6c_dd1d)
    };
    let (mut read, mut refused) = (0, 0);
    for ext in ["exr", "png"] {
        let original = fs::read(dir.path(&format!("a.{ext}"))).unwrap();
        for m in 0..120 {
            let mut b = original.clone();
            if m % 10 == 9 {
                b.truncate(next() as usize % b.len());
            } else {
                // The headers hold what a loader trusts: two in three there.
                let span = if m % 3 == 0 {
                    b.len()
                } else {
                    b.len().min(400)
                };
                for _ in 0..1 + m % 4 {
                    let at = next() as usize % span;
                    b[at] = match next() % 3 {
                        0 => b[at] ^ (1 << (next() % 8)),
                        1 => 0xff,
                        _ => next() as u8,
                    };
                }
            }
            let name = format!("m.{ext}");
            fs::write(dir.path(&name), &b).unwrap();
            let o = dir.run(&["diff", &format!("a.{ext}"), &name]);
            let err = stderr(&o);
            assert!(!err.contains("panicked"), "{ext} mutation {m}: {err}");
            match o.status.code() {
                Some(0) => read += 1,
                Some(2) if err.contains(&name) => refused += 1,
                c => panic!("{ext} mutation {m}: exit {c:?}: {err}"),
            }
        }
    }
    eprintln!("{read} mutated images read, {refused} refused");
    // Both outcomes happen: the mutations reach past the checks.
    assert!(read > 0 && refused > 0, "{read} read, {refused} refused");
}
