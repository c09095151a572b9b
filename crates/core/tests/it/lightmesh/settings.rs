//! Region overrides and bad light-mesh parameters (refused with a path, before the lattice is
//! allocated).

use super::*;

fn region(name: &str, min: Vec3, max: Vec3) -> MeshRegion {
    MeshRegion {
        name: name.into(),
        bounds: Aabb::new(min, max),
        step: None,
        k: None,
        penumbra: None,
    }
}

#[test]
fn region_overrides_pick_the_smallest_containing_region() {
    let scene_box = Aabb::new(Vec3::splat(-10.0), Vec3::splat(10.0));
    let big = MeshRegion {
        step: Some(0.05),
        k: Some(3.0),
        ..region("big", Vec3::splat(-4.0), Vec3::splat(4.0))
    };
    // Nested in `big`; a penumbra, and kI from the outer level (not from `big`).
    let inner = MeshRegion {
        penumbra: Some(0.2),
        ..region("inner", Vec3::splat(-1.0), Vec3::splat(1.0))
    };
    // Overlaps `big`'s +x face; only kI given, so h is the outer level's.
    let side = MeshRegion {
        k: Some(1.5),
        ..region("side", Vec3::new(3.0, -1.0, -1.0), Vec3::new(6.0, 1.0, 1.0))
    };
    // Two boxes of equal volume overlapping: the later one wins.
    let first = MeshRegion {
        step: Some(0.3),
        ..region(
            "first",
            Vec3::new(-8.0, -8.0, -8.0),
            Vec3::new(-6.0, -6.0, -6.0),
        )
    };
    let second = MeshRegion {
        step: Some(0.4),
        ..region(
            "second",
            Vec3::new(-7.0, -7.0, -7.0),
            Vec3::new(-5.0, -5.0, -5.0),
        )
    };
    let ms = LightMeshSettings {
        step: Some(0.1),
        k: Some(2.0),
        // Not in size order: the mesh sorts them (the nested box before its
        // parent, the later of two equal boxes before the earlier).
        regions: vec![first, second, inner, side, big],
        ..Default::default()
    };
    let mesh = LightMesh::new(&ms, scene_box, &[]).unwrap();
    let p = |step: f32, k: f32| LevelParams {
        step,
        k,
        radius: step * k,
    };
    assert_eq!(mesh.outer(), Some(p(0.1, 2.0)));
    let cases = [
        (Vec3::ZERO, "inner", p(0.05, 2.0)),
        (Vec3::new(0.9, -0.9, 0.5), "inner", p(0.05, 2.0)),
        (Vec3::new(2.0, 0.0, 0.0), "big", p(0.05, 3.0)),
        (Vec3::new(0.0, 3.9, -3.9), "big", p(0.05, 3.0)),
        (Vec3::new(3.5, 0.0, 0.0), "side", p(0.1, 1.5)),
        (Vec3::new(5.0, 0.5, 0.0), "side", p(0.1, 1.5)),
        (Vec3::new(3.5, 2.0, 0.0), "big", p(0.05, 3.0)),
        (Vec3::splat(-7.5), "first", p(0.3, 2.0)),
        (Vec3::splat(-6.5), "second", p(0.4, 2.0)),
        (Vec3::splat(-5.5), "second", p(0.4, 2.0)),
        (Vec3::new(7.0, 0.0, 0.0), "outer", p(0.1, 2.0)),
        (Vec3::new(0.0, -9.0, 9.0), "outer", p(0.1, 2.0)),
    ];
    for (point, name, params) in cases {
        let level = mesh.level_at(point).expect("inside the mesh");
        assert_eq!(level.name, name, "level at {point}");
        assert_eq!(level.params, params, "parameters at {point} ({name})");
    }

    // A user-given outer box: points outside every level have none (and
    // LMM falls back to formula (1) there).
    let boxed = LightMeshSettings {
        bounds: Some(Aabb::new(Vec3::splat(-2.0), Vec3::splat(2.0))),
        ..mesh_settings(0.1, 2.0)
    };
    let mesh = LightMesh::new(&boxed, scene_box, &[]).unwrap();
    assert_eq!(mesh.level_at(Vec3::splat(1.5)).unwrap().name, "outer");
    assert!(mesh.level_at(Vec3::new(3.0, 0.0, 0.0)).is_none());
}

// ---------------------------------------------------------------------------
// 7. Bad parameters.

#[test]
fn bad_parameters_are_refused_with_a_path_and_without_allocating() {
    // A 100 m scene.
    let scene_box = Aabb::new(Vec3::splat(-50.0), Vec3::splat(50.0));
    let lights = [light(Vec3::new(0.0, 40.0, 0.0), 100.0)];
    let with_region = |r: MeshRegion| LightMeshSettings {
        regions: vec![region("fine", Vec3::splat(-2.0), Vec3::splat(2.0)), r],
        ..Default::default()
    };
    let step = |h: f32| LightMeshSettings {
        step: Some(h),
        ..Default::default()
    };
    let k = |k: f32| LightMeshSettings {
        k: Some(k),
        ..Default::default()
    };
    let penumbra = |w: f32| LightMeshSettings {
        penumbra: Some(w),
        ..Default::default()
    };
    let cases: Vec<(&str, LightMeshSettings, &str, &str)> = vec![
        ("h = 0", step(0.0), "light_mesh.step", "positive finite"),
        ("h < 0", step(-0.5), "light_mesh.step", "not -0.5"),
        ("h NaN", step(f32::NAN), "light_mesh.step", "not NaN"),
        ("h inf", step(f32::INFINITY), "light_mesh.step", "not inf"),
        ("kI = 0", k(0.0), "light_mesh.k", "positive finite"),
        ("kI < 0", k(-2.0), "light_mesh.k", "positive finite"),
        ("kI NaN", k(f32::NAN), "light_mesh.k", "not NaN"),
        ("kI inf", k(f32::INFINITY), "light_mesh.k", "not inf"),
        (
            "kI too large",
            k(MAX_K * 1.5),
            "light_mesh.k",
            "above the largest",
        ),
        (
            "penumbra 0",
            penumbra(0.0),
            "light_mesh.penumbra",
            "positive",
        ),
        (
            "step and penumbra",
            LightMeshSettings {
                step: Some(0.1),
                penumbra: Some(0.4),
                ..Default::default()
            },
            "light_mesh.penumbra",
            "not both",
        ),
        (
            "empty outer box",
            LightMeshSettings {
                bounds: Some(Aabb::new(Vec3::ONE, Vec3::new(2.0, 0.0, 2.0))),
                ..Default::default()
            },
            "light_mesh.bounds",
            "empty",
        ),
        (
            "NaN outer box",
            LightMeshSettings {
                bounds: Some(Aabb::new(Vec3::splat(f32::NAN), Vec3::ONE)),
                ..Default::default()
            },
            "light_mesh.bounds",
            "not finite",
        ),
        (
            "empty region box",
            with_region(region("flat", Vec3::ONE, Vec3::new(2.0, 2.0, 0.5))),
            "light_mesh.regions[1].bounds",
            "empty",
        ),
        (
            "region h = 0",
            with_region(MeshRegion {
                step: Some(0.0),
                ..region("zero", -Vec3::ONE, Vec3::ONE)
            }),
            "light_mesh.regions[1].step",
            "positive finite",
        ),
        (
            "region kI too large",
            with_region(MeshRegion {
                k: Some(100.0),
                ..region("wide", -Vec3::ONE, Vec3::ONE)
            }),
            "light_mesh.regions[1].k",
            "above the largest",
        ),
        (
            "region step and penumbra",
            with_region(MeshRegion {
                step: Some(0.1),
                penumbra: Some(0.1),
                ..region("both", -Vec3::ONE, Vec3::ONE)
            }),
            "light_mesh.regions[1].penumbra",
            "not both",
        ),
        (
            "h = 1e-9 over 100 m",
            step(1e-9),
            "light_mesh.step",
            "light points",
        ),
        (
            "region h = 1e-9 over 2 m",
            with_region(MeshRegion {
                step: Some(1e-9),
                ..region("tiny", -Vec3::ONE, Vec3::ONE)
            }),
            "light_mesh.regions[1].step",
            "light points",
        ),
        (
            "h = 1e-30 (1e32 points per axis)",
            step(1e-30),
            "light_mesh.step",
            "light points",
        ),
    ];
    // The counter counts.
    let (v, bytes) = allocated_by(|| vec![1u8; 1 << 20]);
    assert!(bytes >= v.len());
    for (what, settings, path, fragment) in cases {
        let (result, bytes) = allocated_by(|| LightMesh::new(&settings, scene_box, &lights));
        let e: ValidationError = match result {
            Ok(_) => panic!("{what}: accepted"),
            Err(e) => e,
        };
        assert_eq!(e.path, path, "{what}: {e}");
        assert!(
            e.message.contains(fragment),
            "{what}: message {:?} lacks {fragment:?}",
            e.message
        );
        assert_eq!(e.to_string(), format!("{path}: {}", e.message));
        assert!(bytes < 16 << 10, "{what}: {bytes} bytes allocated");
    }

    // The largest legal lattice (2 million points per axis, 8e18 in all) is
    // sparse: building it allocates almost nothing.
    let (mesh, bytes) = allocated_by(|| LightMesh::new(&step(5e-5), scene_box, &lights));
    let mesh = mesh.expect("2e6 points per axis is legal");
    assert!(mesh.levels()[0].dims()[0] > 1_900_000);
    assert!(bytes < 64 << 10, "{bytes} bytes for an empty mesh");
    assert_eq!(mesh.counters().computed, 0);
}
