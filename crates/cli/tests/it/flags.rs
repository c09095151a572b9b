//! The CLI's flags: what they imply and warn about, --version, shell
//! completions and the manual page.

use crate::common;
use common::{TempDir, assert_success, stderr, stdout};

/// Flags of one method imply it when no --method is given, and are named
/// in a warning when the method given does not use them.
#[test]
fn flags_imply_their_method_or_warn_that_they_do_nothing() {
    let dir = TempDir::new("implied");
    let method = |args: &[&str]| -> (String, String) {
        let mut all = vec![
            "render", "base", "--width", "16", "-o", "a.png", "--stats", "s.json",
        ];
        all.extend_from_slice(args);
        let o = dir.run(&all);
        assert_success(&o);
        let m = dir.json("s.json")["method"].as_str().unwrap().to_string();
        (m, stderr(&o))
    };
    for (args, want, note) in [
        (
            &["--penumbra", "0.5"][..],
            "lmm",
            "note: --penumbra implies --method lmm",
        ),
        (
            &["--mesh-k", "3"],
            "lmm",
            "note: --mesh-k implies --method lmm",
        ),
        (
            &["--light-radius", "0.2"],
            "lmm",
            "note: --light-radius implies --method lmm",
        ),
        (
            &["--light-samples", "4"],
            "reference",
            "note: --light-samples implies --method reference",
        ),
        (
            &["--method", "rrta", "--mesh-step", "0.1"],
            "rrta",
            "warning: --mesh-step has no effect with --method rrta",
        ),
        (
            &["--method", "rrta", "--light-radius", "0.2"],
            "rrta",
            "warning: --light-radius has no effect with --method rrta",
        ),
        (
            &["--method", "lmm", "--light-samples", "4"],
            "lmm",
            "warning: --light-samples has no effect with --method lmm",
        ),
        (
            &["--cube-resolution", "64"],
            "rrta",
            "warning: --cube-resolution has no effect with --device cpu",
        ),
    ] {
        let (m, err) = method(args);
        assert_eq!(m, want, "{args:?}");
        assert!(err.contains(note), "{args:?}: {err}");
    }
    // Nothing to say without such flags, and nothing with -q.
    let (m, err) = method(&[]);
    assert_eq!(m, "rrta");
    assert!(!err.contains("note:") && !err.contains("warning:"), "{err}");
    let (_, err) = method(&["--penumbra", "0.5", "-q"]);
    assert!(!err.contains("note:"), "{err}");
}

/// `--version` names the commit it was built from, in a git checkout.
#[test]
fn version_names_the_commit() {
    let dir = TempDir::new("version");
    let o = dir.run(&["--version"]);
    assert_success(&o);
    let out = stdout(&o);
    assert!(
        out.starts_with(&format!("lightmesh {}", env!("CARGO_PKG_VERSION"))),
        "{out}"
    );
    let head = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output();
    if let Some(h) = head.ok().filter(|h| h.status.success()) {
        let commit = String::from_utf8_lossy(&h.stdout).trim().to_string();
        assert!(out.contains(&format!("(commit {commit})")), "{out}");
    }
}

/// Shell completions and the manual page come from the CLI's definition:
/// they name its commands and flags.
#[test]
fn completions_and_the_manual_page_name_the_commands() {
    let dir = TempDir::new("completions");
    for shell in ["bash", "zsh", "fish"] {
        let o = dir.run(&["completions", shell]);
        assert_success(&o);
        let out = stdout(&o);
        for word in ["render", "animate", "mesh-step", "light-radius"] {
            assert!(out.contains(word), "{shell}: no {word}");
        }
    }
    let o = dir.run(&["completions", "tcsh"]);
    assert_eq!(o.status.code(), Some(2));
    let o = dir.run(&["man"]);
    assert_success(&o);
    let man = stdout(&o);
    assert!(
        man.starts_with(".ie") || man.contains(".TH lightmesh"),
        "{}",
        &man[..man.len().min(200)]
    );
    assert!(man.contains("render"));
}

/// Counts in the summary take their plural only when not one.
#[test]
fn counts_read_as_english() {
    let dir = TempDir::new("plurals");
    let o = dir.run(&[
        "render",
        "leaves",
        "--width",
        "16",
        "--threads",
        "1",
        "-o",
        "l.png",
    ]);
    assert_success(&o);
    let err = stderr(&o);
    assert!(
        err.contains("1 light,") && err.contains("1 thread"),
        "{err}"
    );
    assert!(
        !err.contains("1 lights") && !err.contains("1 threads"),
        "{err}"
    );
}
