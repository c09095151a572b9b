//! Golden images of the reference scenes of `assets/reference/scenes/README.md`
//! (`base`, `many`, `leaves`, 640x480, 1 spp), rendered through the library,
//! plus an analytic check of the base scene that needs no golden.
//!
//! The goldens are `tests/golden/<scene>.png` (8-bit sRGB). A render passes if
//! every channel is within 2 codes of the golden on all but 0.1 % of the pixels
//! and the mean absolute difference is below 0.05 codes. On failure the actual
//! image and an amplified difference image are written to
//! `target/golden-failures/`. To regenerate the goldens after an intended
//! change, run with `LIGHTMESH_BLESS=1`:
//!
//! ```text
//! LIGHTMESH_BLESS=1 cargo test -p lightmesh --test it golden::
//! ```

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use lightmesh_core::accel::SceneAccel;
use lightmesh_core::film::Film;
use lightmesh_core::integrator::{RenderSettings, render};

/// Largest per-channel difference, in 8-bit codes, that a pixel may have ...
const MAX_CHANNEL_DIFF: u8 = 2;
/// ... except for this fraction of the pixels.
const MAX_OUTLIER_FRACTION: f64 = 0.001;
/// Largest mean absolute difference over all channels, in 8-bit codes.
const MAX_MEAN_DIFF: f64 = 0.05;
/// Gain of the difference image written on failure.
const DIFF_GAIN: u8 = 16;

/// `scene` rendered at its own resolution, 1 spp.
fn render_builtin(scene: &str) -> Film {
    let scene = lightmesh_scene::builtin(scene).expect("a built-in scene");
    let accel = SceneAccel::build(&scene);
    let settings = RenderSettings::default();
    render(&scene, &accel, &settings)
        .expect("the reference scene renders")
        .film
}

fn golden_path(scene: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(format!("{scene}.png"))
}

/// `target/golden-failures/` (the parent of Cargo's `target/tmp`).
fn failure_dir() -> PathBuf {
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
    tmp.parent().unwrap_or(tmp).join("golden-failures")
}

fn save_png(path: &Path, rgb: &[u8], width: u32, height: u32) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    image::save_buffer(path, rgb, width, height, image::ExtendedColorType::Rgb8)
        .unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
}

/// How far an image is from its golden.
struct Diff {
    outliers: usize,
    mean: f64,
    max: u8,
}

fn diff(actual: &[u8], golden: &[u8]) -> Diff {
    let mut outliers = 0;
    let mut sum = 0u64;
    let mut max = 0;
    for (a, g) in actual.chunks_exact(3).zip(golden.chunks_exact(3)) {
        let d = (0..3).map(|c| a[c].abs_diff(g[c])).max().unwrap();
        outliers += usize::from(d > MAX_CHANNEL_DIFF);
        max = max.max(d);
        sum += (0..3).map(|c| u64::from(a[c].abs_diff(g[c]))).sum::<u64>();
    }
    Diff {
        outliers,
        mean: sum as f64 / actual.len() as f64,
        max,
    }
}

/// Renders `scene` and compares it with its golden, or writes the golden
/// when `LIGHTMESH_BLESS=1`.
fn check_golden(scene: &str) {
    let film = render_builtin(scene);
    let (w, h) = (film.width, film.height);
    assert_eq!((w, h), (640, 480), "{scene}: reference resolution");
    let actual = film.to_srgb8();
    let golden_file = golden_path(scene);

    if std::env::var("LIGHTMESH_BLESS").as_deref() == Ok("1") {
        save_png(&golden_file, &actual, w, h);
        println!("blessed {}", golden_file.display());
        return;
    }

    let failures = failure_dir();
    let actual_file = failures.join(format!("{scene}-actual.png"));
    let golden = match image::open(&golden_file) {
        Ok(img) => img.to_rgb8(),
        Err(e) => {
            save_png(&actual_file, &actual, w, h);
            panic!(
                "{scene}: cannot read the golden {}: {e}\nactual image: {}\n\
                 run with LIGHTMESH_BLESS=1 to create it",
                golden_file.display(),
                actual_file.display()
            );
        }
    };
    assert_eq!(
        golden.dimensions(),
        (w, h),
        "{scene}: golden size differs from the render"
    );
    let golden = golden.into_raw();
    let d = diff(&actual, &golden);
    let pixels = (w * h) as usize;
    let max_outliers = (pixels as f64 * MAX_OUTLIER_FRACTION) as usize;
    if d.outliers > max_outliers || d.mean >= MAX_MEAN_DIFF {
        let amplified: Vec<u8> = actual
            .iter()
            .zip(&golden)
            .map(|(a, g)| a.abs_diff(*g).saturating_mul(DIFF_GAIN))
            .collect();
        let diff_file = failures.join(format!("{scene}-diff.png"));
        save_png(&actual_file, &actual, w, h);
        save_png(&diff_file, &amplified, w, h);
        panic!(
            "{scene}: differs from {}: {} pixels (allowed {max_outliers}) have a channel off by \
             more than {MAX_CHANNEL_DIFF} (largest {}), mean difference {:.4} (allowed < \
             {MAX_MEAN_DIFF})\nactual image: {}\ndifference x{DIFF_GAIN}: {}\n\
             if the change is intended, run with LIGHTMESH_BLESS=1",
            golden_file.display(),
            d.outliers,
            d.max,
            d.mean,
            actual_file.display(),
            diff_file.display()
        );
    }
}

#[test]
fn golden_base() {
    check_golden("base");
}

#[test]
fn golden_many() {
    check_golden("many");
}

#[test]
fn golden_leaves() {
    check_golden("leaves");
}

// The analytic check: the base scene of the README, in f64, independent of
// the renderer's camera and intersection code.

type V = [f64; 3];

fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn add(a: V, b: V) -> V {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn scale(a: V, s: f64) -> V {
    [a[0] * s, a[1] * s, a[2] * s]
}

fn dot(a: V, b: V) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: V, b: V) -> V {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn normalize(a: V) -> V {
    scale(a, 1.0 / dot(a, a).sqrt())
}

/// Distance from `c` to the segment `p`-`q`.
fn segment_distance(p: V, q: V, c: V) -> f64 {
    let d = sub(q, p);
    let s = (dot(sub(c, p), d) / dot(d, d)).clamp(0.0, 1.0);
    let x = sub(add(p, scale(d, s)), c);
    dot(x, x).sqrt()
}

/// Base scene lights (README section 3): position, colour, intensity.
const LIGHTS: [(V, V, f64); 3] = [
    ([4.0, 7.0, 5.0], [1.0, 0.95, 0.85], 160.0),
    ([-6.0, 5.0, 3.0], [0.55, 0.65, 1.0], 70.0),
    ([2.0, 6.0, -6.0], [1.0, 0.75, 0.5], 70.0),
];

/// Bounding spheres of the base scene's objects other than the ground:
/// the three spheres, and the boxes' centres with their half-diagonals.
fn occluder_bounds() -> [(V, f64); 5] {
    [
        ([0.0, 1.0, 0.0], 1.0),
        ([-2.4, 0.7, 1.3], 0.7),
        ([1.9, 1.3, 1.8], 0.5),
        ([2.15, 0.75, -1.65], 0.75 * 3f64.sqrt()),
        ([-1.3, 1.2, -2.2], (0.4f64 * 0.4 * 2.0 + 1.2 * 1.2).sqrt()),
    ]
}

/// Formula (1) on the ground (albedo 0.75, ks = 0, kr = 0) of the base scene:
/// `sum_lights albedo I c cos / (pi d^2)` at the point where the centre ray of
/// pixel `(i, j)` meets `y = 0`, after checking that every shadow segment
/// passes at least 0.3 m from every object's bounding sphere.
fn ground_radiance(i: u32, j: u32) -> V {
    let (w, h) = (640.0, 480.0);
    let position = [0.0, 3.2, 9.5];
    let look_at = [0.0, 0.9, 0.0];
    let f = normalize(sub(look_at, position));
    let r = normalize(cross(f, [0.0, 1.0, 0.0]));
    let u = cross(r, f);
    let t = (30f64).to_radians().tan();
    let tv = t * h / w;
    let x = 2.0 * (i as f64 + 0.5) / w - 1.0;
    let y = 1.0 - 2.0 * (j as f64 + 0.5) / h;
    let d = normalize(add(f, add(scale(r, x * t), scale(u, y * tv))));
    assert!(d[1] < 0.0, "pixel ({i}, {j}) looks above the horizon");
    let p = add(position, scale(d, -position[1] / d[1]));
    assert!(
        p[0].abs() < 50.0 && p[2].abs() < 50.0,
        "off the ground: {p:?}"
    );
    // Nothing between the camera and the ground point, nothing near a shadow ray.
    for (c, radius) in occluder_bounds() {
        let clearance = segment_distance(position, p, c) - radius;
        assert!(
            clearance > 0.3,
            "camera ray of ({i}, {j}) passes near {c:?}"
        );
    }
    let albedo = 0.75;
    let mut l = [0.0; 3];
    for (q, color, intensity) in LIGHTS {
        for (c, radius) in occluder_bounds() {
            let clearance = segment_distance(p, q, c) - radius;
            assert!(clearance > 0.3, "({i}, {j}) is near the shadow of {c:?}");
        }
        let to_light = sub(q, p);
        let d2 = dot(to_light, to_light);
        let cos = to_light[1] / d2.sqrt();
        l = add(l, scale(color, albedo * intensity * cos / (PI * d2)));
    }
    l
}

#[test]
fn base_ground_matches_formula_1() {
    let film = render_builtin("base");
    for (i, j) in [(320, 470), (320, 440), (40, 460), (100, 400)] {
        let expected = ground_radiance(i, j);
        let got = film.get(i, j);
        for (c, (g, e)) in [got.x, got.y, got.z].into_iter().zip(expected).enumerate() {
            assert!(
                (g as f64 - e).abs() < 1e-4,
                "pixel ({i}, {j}) channel {c}: rendered {g}, formula (1) gives {e}"
            );
        }
    }
}
