//! The built-in reference scenes against `assets/reference/scenes/*.json` and the check
//! values of its README.

use crate::common;

use common::{assert_same_scene, reference_scene};
use lightmesh_core::glam::DVec3;
use lightmesh_core::scene::Shape;
use lightmesh_scene::builtins::leaf_corners;
use lightmesh_scene::{builtin, load_reference_json, parse_reference_json, to_reference_json};

fn reference(name: &str) -> lightmesh_core::scene::Scene {
    let path = reference_scene(&format!("{name}.json"));
    load_reference_json(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn builtin_base_equals_base_json() {
    assert_same_scene(&builtin("base").unwrap(), &reference("base"), 1e-5);
}

#[test]
fn builtin_many_equals_many_json() {
    let s = builtin("many").unwrap();
    assert_eq!(s.lights.len(), 32);
    assert_same_scene(&s, &reference("many"), 1e-5);
}

#[test]
fn builtin_leaves_equals_leaves_json() {
    let s = builtin("leaves").unwrap();
    assert_eq!(s.triangle_count(), 2 + 12 + 4000);
    assert_same_scene(&s, &reference("leaves"), 1e-5);
}

/// README section 5, "Check values (rounded to 1e-6)".
const LEAF_CHECKS: [(u32, [[f64; 3]; 4]); 4] = [
    (
        0,
        [
            [-1.453661, 3.556699, 0.05],
            [-1.403661, 3.643301, 0.05],
            [-1.403661, 3.643301, -0.05],
            [-1.453661, 3.556699, -0.05],
        ],
    ),
    (
        1,
        [
            [0.847892, 4.136843, 0.330199],
            [0.875848, 4.04083, 0.330199],
            [0.915294, 4.052316, 0.239028],
            [0.887338, 4.148329, 0.239028],
        ],
    ),
    (
        2,
        [
            [-0.590007, 3.161356, -0.365062],
            [-0.58848, 3.261344, -0.365062],
            [-0.51157, 3.26017, -0.428963],
            [-0.513096, 3.160182, -0.428963],
        ],
    ),
    (
        1999,
        [
            [-0.227524, 3.306023, 0.278886],
            [-0.167364, 3.385902, 0.278886],
            [-0.123034, 3.352516, 0.195698],
            [-0.183194, 3.272636, 0.195698],
        ],
    ),
];

#[test]
fn leaves_match_the_readme_check_values() {
    let scene = builtin("leaves").unwrap();
    let leaves = scene
        .objects
        .iter()
        .find(|o| o.name == "leaves")
        .expect("an object named leaves");
    let Shape::Mesh(mesh) = &leaves.shape else {
        panic!("leaves is not a mesh")
    };
    for (k, expect) in LEAF_CHECKS {
        let f64_corners = leaf_corners(k);
        for (j, e) in expect.iter().enumerate() {
            let e = DVec3::from_array(*e);
            // The f64 formula rounds to the printed values...
            let exact = f64_corners[j];
            assert!(
                (exact - e).abs().max_element() <= 5.0e-7 + 1e-12,
                "leaf {k} v{j}: {exact} vs {e}"
            );
            // ...and the scene's f32 vertices stay within 1e-6 of them.
            let v = mesh.positions[(4 * k) as usize + j].as_dvec3();
            assert!(
                (v - e).abs().max_element() <= 1e-6,
                "leaf {k} v{j}: {v} vs {e}"
            );
        }
        let t = 2 * k as usize;
        assert_eq!(mesh.indices[t], [4 * k, 4 * k + 1, 4 * k + 2]);
        assert_eq!(mesh.indices[t + 1], [4 * k, 4 * k + 2, 4 * k + 3]);
    }
}

#[test]
fn export_to_the_reference_layout_reads_back() {
    for name in ["base", "many", "leaves"] {
        let s = builtin(name).unwrap();
        let text = to_reference_json(&s).unwrap();
        let back =
            parse_reference_json(&text, &format!("{name}.json")).unwrap_or_else(|e| panic!("{e}"));
        assert_same_scene(&s, &back, 1e-6);
    }
    // Transforms are baked into world space.
    let s = lightmesh_scene::load(common::workspace_dir().join("scenes/base.toml")).unwrap();
    let back = parse_reference_json(&to_reference_json(&s).unwrap(), "base.json").unwrap();
    assert_same_scene(&s, &back, 1e-5);
}

#[test]
fn exported_numbers_are_short() {
    let text = to_reference_json(&builtin("base").unwrap()).unwrap();
    assert!(
        text.contains("\"albedo\":[0.8,0.12,0.1]"),
        "{}",
        &text[..300]
    );
}
