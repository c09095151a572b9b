//! The probe: the candidates of steps 1-2 at the pixel's shading point,
//! each with its mask bit, checked against the definitions (radius, seen
//! side, a shadow segment of the test's own).

use lightmesh_core::accel::Accelerator;
use lightmesh_core::glam::Vec3;
use lightmesh_core::prelude::*;
use lightmesh_view::probe::probe;
use lightmesh_view::project;

fn base() -> (Scene, SceneAccel, LightMesh) {
    let scene = lightmesh_scene::builtin("base").unwrap();
    let accel = SceneAccel::build(&scene);
    let mesh = LightMesh::for_scene(&scene).unwrap();
    (scene, accel, mesh)
}

/// Whether light `i` is seen from `x`, by a segment of the test's own.
fn sees(scene: &Scene, accel: &SceneAccel, x: Vec3, i: usize) -> bool {
    let v = scene.lights[i].position - x;
    !accel.occluded(&Ray::new(x, v.normalize()), v.length())
}

#[test]
fn the_candidates_are_steps_1_and_2_and_their_bits_are_shadow_segments() {
    let (scene, accel, mesh) = base();
    // Ground points: in the open, and at the centre of the floating blue
    // sphere's shadow from light 0 (the sphere at (1.9, 1.3, 1.8), radius
    // 0.5; the light at (4, 7, 5)).
    let open = Vec3::new(-4.0, 0.0, 5.0);
    let shadowed = Vec3::new(1.42, 0.0, 1.07);
    let mut shares = Vec::new();
    for target in [open, shadowed] {
        let (x, y) = project(&scene.camera, target).unwrap();
        let p = probe(&scene, &scene.camera, &accel, &mesh, x, y, 0).expect("the ground is hit");
        assert!(
            (p.point - target).length() < 0.05,
            "{:?} for {target}",
            p.point
        );
        assert!((p.normal - Vec3::Y).length() < 1e-5, "{:?}", p.normal);
        assert!(!p.points.is_empty() && p.step > 0.0 && p.radius > 0.0);
        for c in &p.points {
            assert!((c.x - p.point).length() < p.radius, "step 1: within r");
            assert!(
                (c.x - p.point).dot(p.normal) >= 0.0,
                "step 2: the seen side"
            );
            assert_eq!(c.sees, sees(&scene, &accel, c.x, 0), "the bit of {:?}", c.x);
        }
        shares.push(p.share());
    }
    assert_eq!(shares[0], 1.0, "every candidate in the open sees the light");
    assert!(
        shares[1] < 0.5,
        "in the umbra most are blocked: {}",
        shares[1]
    );
}

#[test]
fn nothing_is_probed_off_the_scene_or_for_a_missing_light() {
    let (scene, accel, mesh) = base();
    // Above the horizon: the sky.
    assert!(probe(&scene, &scene.camera, &accel, &mesh, 320.0, 1.0, 0).is_none());
    let (x, y) = project(&scene.camera, Vec3::new(-4.0, 0.0, 5.0)).unwrap();
    assert!(
        probe(
            &scene,
            &scene.camera,
            &accel,
            &mesh,
            x,
            y,
            scene.lights.len()
        )
        .is_none()
    );
    assert!(probe(&scene, &scene.camera, &accel, &mesh, f32::NAN, y, 0).is_none());
}

#[test]
fn the_heat_maps_counts_are_the_lattice_points_within_r_on_the_seen_side() {
    let (scene, accel, mesh) = base();
    let mut out = Vec::new();
    let mut seen = 0;
    for (x, y) in [(100.5, 400.5), (320.5, 300.5), (500.5, 420.5), (320.5, 1.5)] {
        let m =
            lightmesh_view::probe::candidates(&scene, &scene.camera, &accel, &mesh, x, y, &mut out);
        let Some(p) = probe(&scene, &scene.camera, &accel, &mesh, x, y, 0) else {
            assert_eq!(m, None, "at ({x}, {y})");
            continue;
        };
        seen += 1;
        // Every lattice point of the level near P, counted here.
        let level = mesh.level_at(p.point).unwrap();
        let (h, dims) = (level.params.step, level.dims());
        let origin = level.point([0, 0, 0]);
        let cell = |v: f32, a: usize| ((v - origin[a]) / h).clamp(0.0, dims[a] as f32 - 1.0) as u32;
        let (lo, hi) = (
            p.point - Vec3::splat(p.radius + h),
            p.point + Vec3::splat(p.radius + h),
        );
        let mut count = 0;
        for i in cell(lo.x, 0)..=cell(hi.x, 0) {
            for j in cell(lo.y, 1)..=cell(hi.y, 1) {
                for k in cell(lo.z, 2)..=cell(hi.z, 2) {
                    let x = level.point([i, j, k]);
                    count += ((x - p.point).length() < p.radius
                        && (x - p.point).dot(p.normal) >= 0.0)
                        as usize;
                }
            }
        }
        assert_eq!(m, Some(count), "at ({x}, {y})");
        assert!(count > 0);
    }
    assert_eq!(seen, 3, "the sky has no shading point");
}
