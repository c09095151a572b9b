//! The README's "Using it" commands, every one, run from a copy of the
//! repository with no folder beside it: the examples a newcomer types after
//! the two set-up commands work from a fresh clone. Sizes and sample counts
//! are made small (`shrink`), nothing else about a command changes.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common;
use common::{TempDir, text};

/// The width every rendering command is given instead of its own.
const WIDTH: u32 = 64;
/// The width the README's pixel coordinates (`--crop`) are written for.
const README_WIDTH: u32 = 640;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The lines of the first `sh` block under "## Using it".
fn using_it_commands(readme: &str) -> Vec<String> {
    let section = readme
        .split("\n## Using it\n")
        .nth(1)
        .expect("README has a \"## Using it\" section");
    let block = section
        .split("```sh\n")
        .nth(1)
        .expect("\"Using it\" has an sh block");
    let block = &block[..block.find("```").expect("the sh block is closed")];
    block
        .lines()
        .map(strip_comment)
        .filter(|l| !l.is_empty())
        .map(str::to_string)
        .collect()
}

/// The command without its trailing `# comment` (a `#` inside a word, as in
/// `frame_####.png`, is not one).
fn strip_comment(line: &str) -> &str {
    let bytes = line.as_bytes();
    let cut = (1..bytes.len())
        .find(|&i| bytes[i] == b'#' && bytes[i - 1].is_ascii_whitespace())
        .unwrap_or(bytes.len());
    line[..cut].trim()
}

/// Sets `flag` to `value`, replacing its value where the command gives one.
fn set(args: &mut Vec<String>, flag: &str, value: &str) {
    match args.iter().position(|a| a == flag) {
        Some(i) => args[i + 1] = value.to_string(),
        None => args.extend([flag.to_string(), value.to_string()]),
    }
}

/// The same command at a small size: a narrow image (the height follows),
/// crops scaled with it, few frames and few samples.
fn shrink(args: &mut Vec<String>) {
    let sub: Vec<String> = args.iter().take(2).cloned().collect();
    let sub: Vec<&str> = sub.iter().map(String::as_str).collect();
    let renders =
        matches!(sub[0], "render" | "animate" | "compare") || sub == ["experiment", "error-time"];
    if renders {
        if let Some(i) = args.iter().position(|a| a == "--height") {
            args.drain(i..i + 2);
        }
        set(args, "--width", &WIDTH.to_string());
    }
    if let Some(i) = args.iter().position(|a| a == "--crop") {
        let scaled: Vec<String> = args[i + 1]
            .split(',')
            .map(|v| (v.parse::<u32>().unwrap() * WIDTH / README_WIDTH).to_string())
            .collect();
        args[i + 1] = scaled.join(",");
    }
    let method = args
        .iter()
        .position(|a| a == "--method")
        .map(|i| args[i + 1].clone());
    match sub[0] {
        "render" if method.as_deref() == Some("reference") => set(args, "--light-samples", "4"),
        "compare" => set(args, "--light-samples", "4"),
        "animate" => set(args, "--frames", "0..2"),
        "experiment" if sub[1] == "error-time" => {
            set(args, "--light-samples", "1,2");
            set(args, "--spp", "1");
            set(args, "--truth-samples", "4");
            set(args, "--truth-spp", "1");
        }
        "experiment" if sub[1] == "cost-model" => {
            set(args, "--lights", "1,4");
            set(args, "--resolutions", "64x48");
        }
        _ => {}
    }
}

/// A line with every `lightmesh ...` segment shrunk (segments are joined by
/// `&&`; a segment's arguments end at a redirection).
fn shrink_line(line: &str) -> String {
    line.split("&&")
        .map(|segment| {
            let words: Vec<&str> = segment.split_whitespace().collect();
            if words.first() != Some(&"lightmesh") {
                return segment.trim().to_string();
            }
            let end = words
                .iter()
                .position(|w| w.starts_with('>'))
                .unwrap_or(words.len());
            let mut args: Vec<String> = words[1..end].iter().map(|w| w.to_string()).collect();
            shrink(&mut args);
            let mut out = vec!["lightmesh".to_string()];
            out.extend(args);
            out.extend(words[end..].iter().map(|w| w.to_string()));
            out.join(" ")
        })
        .collect::<Vec<_>>()
        .join(" && ")
}

/// The files the repository holds (`git ls-files`, untracked files that git
/// does not ignore included), else every file outside `target/` and `.git/`.
fn repository_files(root: &Path) -> Vec<PathBuf> {
    let listed = Command::new("git")
        .args([
            "ls-files",
            "-z",
            "--cached",
            "--others",
            "--exclude-standard",
        ])
        .current_dir(root)
        .output();
    if let Ok(o) = listed
        && o.status.success()
    {
        return o
            .stdout
            .split(|&b| b == 0)
            .filter(|p| !p.is_empty())
            .map(|p| PathBuf::from(String::from_utf8_lossy(p).into_owned()))
            .filter(|p| root.join(p).is_file())
            .collect();
    }
    fn walk(root: &Path, rel: &Path, out: &mut Vec<PathBuf>) {
        for e in fs::read_dir(root.join(rel)).unwrap() {
            let e = e.unwrap();
            let rel = rel.join(e.file_name());
            let name = e.file_name();
            if e.file_type().unwrap().is_dir() {
                if name != "target" && name != ".git" {
                    walk(root, &rel, out);
                }
            } else {
                out.push(rel);
            }
        }
    }
    let mut out = Vec::new();
    walk(root, Path::new(""), &mut out);
    out
}

/// The output a command names (`-o X`, `> X`), to check that it was written.
fn named_output(line: &str) -> Option<String> {
    let words: Vec<&str> = line.split_whitespace().collect();
    words
        .windows(2)
        .rev()
        .find(|w| w[0] == "-o" || w[0] == ">")
        .map(|w| w[1].to_string())
}

#[test]
fn the_readme_commands_work_from_a_fresh_copy_of_the_repository() {
    let root = workspace();
    let readme = fs::read_to_string(root.join("README.md")).unwrap();
    let commands = using_it_commands(&readme);
    assert!(commands.len() >= 20, "too few commands found: {commands:?}");

    let dir = TempDir::new("readme");
    let clone = dir.path("lightmesh");
    for f in repository_files(&root) {
        let to = clone.join(&f);
        fs::create_dir_all(to.parent().unwrap()).unwrap();
        fs::copy(root.join(&f), &to).unwrap_or_else(|e| panic!("copying {}: {e}", f.display()));
    }
    assert!(clone.join("assets/reference/models/bunny.obj").is_file());
    assert!(
        !dir.path("shared").exists(),
        "nothing may sit beside the copy"
    );
    let home = dir.path("home");
    fs::create_dir_all(&home).unwrap();
    let bin = Path::new(env!("CARGO_BIN_EXE_lightmesh"))
        .parent()
        .unwrap()
        .to_path_buf();
    let path = std::env::join_paths(std::iter::once(bin).chain(std::env::split_paths(
        &std::env::var_os("PATH").unwrap_or_default(),
    )))
    .unwrap();

    for line in &commands {
        let run = shrink_line(line);
        let o = Command::new("sh")
            .args(["-c", &run])
            .current_dir(&clone)
            .env("PATH", &path)
            .env("HOME", &home)
            .env_remove("LIGHTMESH_REFERENCE")
            .output()
            .unwrap();
        let err = text(&o.stderr);
        assert!(
            !err.contains("panicked"),
            "`{run}` (README: `{line}`) panicked:\n{err}"
        );
        if !o.status.success()
            && line.contains("--device gpu")
            && err.contains("mesa-vulkan-drivers")
        {
            assert!(
                std::env::var_os("LIGHTMESH_REQUIRE_GPU").is_none(),
                "LIGHTMESH_REQUIRE_GPU is set but `{run}` found no adapter:\n{err}"
            );
            eprintln!("skipped `{run}`: no GPU adapter");
            continue;
        }
        assert!(
            o.status.success(),
            "`{run}` (README: `{line}`) failed ({}):\n{err}",
            o.status
        );
        if let Some(out) = named_output(&run) {
            let out = clone.join(out.replace("####", "0000"));
            assert!(out.exists(), "`{run}` did not write {}", out.display());
        }
        eprintln!("ok: {run}");
    }
}

#[test]
fn shrinking_changes_only_sizes_and_sample_counts() {
    assert_eq!(
        shrink_line("lightmesh render leaves --width 1920 --spp 4"),
        "lightmesh render leaves --width 64 --spp 4"
    );
    assert_eq!(
        shrink_line("lightmesh render street --crop 200,120,440,360"),
        "lightmesh render street --crop 20,12,44,36 --width 64"
    );
    assert_eq!(
        shrink_line("lightmesh man > lightmesh.1 && man ./lightmesh.1"),
        "lightmesh man > lightmesh.1 && man ./lightmesh.1"
    );
    assert_eq!(
        shrink_line("lightmesh render base --method reference -o ref.exr"),
        "lightmesh render base --method reference -o ref.exr --width 64 --light-samples 4"
    );
    assert_eq!(
        strip_comment("lightmesh animate x -o f/frame_####.png   # a # b"),
        "lightmesh animate x -o f/frame_####.png"
    );
    assert_eq!(named_output("lightmesh scenes"), None);
    assert_eq!(
        named_output("lightmesh man > lightmesh.1").as_deref(),
        Some("lightmesh.1")
    );
}
