//! What the CLI's integration tests share: a scratch folder that runs the
//! binary, and where the reference data is.
#![allow(dead_code)] // each test module uses its own part

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

#[path = "../../../../scene/tests/it/common/reference.rs"]
mod reference;
#[allow(unused_imports)] // each test module uses its own part
pub use reference::{reference_dir, reference_model, reference_scene};

/// A fresh, empty folder, removed again when the test is done.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(test: &str) -> Self {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let path = Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("{test}-{}-{n}", std::process::id()));
        let _ = fs::remove_dir_all(&path);
        fs::create_dir_all(&path).unwrap();
        TempDir(path)
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// The JSON file `name` in this folder (stats, metrics).
    pub fn json(&self, name: &str) -> serde_json::Value {
        let text = fs::read_to_string(self.path(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{name} is not JSON: {e}"))
    }

    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.path(name);
        fs::write(&p, text).unwrap();
        p
    }

    /// Names of the files in the folder, sorted (hidden ones included).
    pub fn files(&self) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(&self.0)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    /// Runs `lightmesh args...` in this folder.
    pub fn run(&self, args: &[&str]) -> Output {
        Command::new(env!("CARGO_BIN_EXE_lightmesh"))
            .args(args)
            .current_dir(&self.0)
            .output()
            .expect("the lightmesh binary runs")
    }

    /// Like [`TempDir::run`], on Linux under a 1 GiB address-space limit: a
    /// render that allocated in proportion to an absurd resolution would
    /// abort (or, for one merely too large, not start to render for hours)
    /// instead of exiting 2. Pass `--threads 1` so that thread stacks and
    /// malloc arenas stay well under the limit.
    pub fn run_limited(&self, args: &[&str]) -> Output {
        if !cfg!(target_os = "linux") {
            return self.run(args);
        }
        Command::new("sh")
            .arg("-c")
            .arg(r#"ulimit -v 1048576 && exec "$0" "$@""#)
            .arg(env!("CARGO_BIN_EXE_lightmesh"))
            .args(args)
            .current_dir(&self.0)
            .output()
            .expect("sh runs")
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

/// Output bytes as text.
pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Whether a `--device gpu` command failed for want of a Vulkan adapter
/// (then it says how to get one, and the caller skips with a message);
/// with `LIGHTMESH_REQUIRE_GPU` set, such a failure fails the test. Any
/// other outcome is for the caller to check.
pub fn no_gpu_adapter(o: &Output) -> bool {
    let err = text(&o.stderr);
    if o.status.success() || !err.contains("mesa-vulkan-drivers") {
        return false;
    }
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        std::env::var_os("LIGHTMESH_REQUIRE_GPU").is_none(),
        "LIGHTMESH_REQUIRE_GPU is set but: {err}"
    );
    eprintln!("skipped: no GPU adapter ({err})");
    true
}

/// Fails with the command's exit code, stdout and stderr unless it succeeded.
pub fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        text(&o.stdout),
        text(&o.stderr)
    );
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn assert_success(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        stdout(o),
        stderr(o)
    );
}

/// Exit code 2, one `error:` line on stderr mentioning every one of `parts`, no panic.
pub fn assert_input_error(o: &Output, parts: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr:\n{err}");
    assert!(!err.contains("panicked"), "panicked:\n{err}");
    assert!(err.starts_with("error: "), "no `error:` prefix:\n{err}");
    for p in parts {
        assert!(err.contains(p), "{err:?} does not mention {p:?}");
    }
}

/// A small native scene: ground quad, a mirror sphere, a box, two lights.
pub const SCENE_TOML: &str = r#"
[camera]
position = [0, 3.2, 9.5]
look_at = [0, 0.9, 0]
width = 40
height = 30

[materials.ground]
albedo = [0.75, 0.75, 0.75]

[materials.mirror]
albedo = [0.1, 0.1, 0.1]
ks = 0.6
n = 100
kr = 0.8

[materials.red]
albedo = [0.8, 0.12, 0.1]
ks = 0.4
n = 40

[[objects]]
type = "quad"
material = "ground"
size = [40, 40]

[[objects]]
type = "sphere"
material = "mirror"
center = [0, 1, 0]
radius = 1

[[objects]]
type = "box"
material = "red"
half_extents = [0.5, 0.5, 0.5]
transform = { rotate_y_deg = 30, translate = [-2, 0.5, 1] }

[[lights]]
position = [4, 7, 5]
intensity = 160

[[lights]]
position = [-6, 5, 3]
color = [0.55, 0.65, 1.0]
intensity = 70
"#;

pub fn read_png(path: &Path) -> image::RgbImage {
    image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8()
}

/// Width, height and interleaved linear RGB of an EXR file.
pub fn read_exr(path: &Path) -> (usize, usize, Vec<f32>) {
    let img = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |size, _| (size.width(), vec![0.0f32; 3 * size.area()]),
        |(w, px): &mut (usize, Vec<f32>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            let i = 3 * (pos.y() * *w + pos.x());
            px[i..i + 3].copy_from_slice(&[r, g, b]);
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let size = img.layer_data.size;
    (
        size.width(),
        size.height(),
        img.layer_data.channel_data.pixels.1,
    )
}
