//! Masks carried across frames (`GpuSettings::reuse_masks`, masks by rays):
//! after a camera move, a moved light and a moved object, every mask in the
//! pool (the kept bricks and the new) is the CPU's mask of that frame's
//! scene, bit for bit, and each image is a fresh renderer's; the retrace
//! touches only the bits that may have changed, and a moved object uploads
//! the BVH's top level alone.

use crate::common;

use common::*;
use glam::{Affine3A, Vec3};
use lightmesh_core::prelude::*;
use lightmesh_gpu::{GpuSettings, Masks};

fn carried() -> GpuSettings {
    GpuSettings {
        masks: Masks::Rays,
        ..small()
    }
}

/// Every mask in `gpu`'s pool against the CPU's (`LightMesh::evaluate` on
/// `scene`'s own BVH); returns how many points were compared.
fn pool_equals_cpu(gpu: &lightmesh_gpu::GpuRenderer, scene: &Scene, what: &str) -> usize {
    let points = gpu.mesh_masks().unwrap();
    let accel = SceneAccel::build(scene);
    let mesh = LightMesh::paper_for_scene(scene).unwrap();
    let levels = mesh.levels();
    for p in &points {
        let want = mesh.evaluate(levels[p.level].point(p.cell), &accel);
        for i in 0..scene.lights.len() {
            let cpu = want[i / 64] >> (i % 64) & 1 == 1;
            let got = p.mask[i / 32] >> (i % 32) & 1 == 1;
            assert_eq!(
                cpu, got,
                "{what}: light {i} at level {} cell {:?}",
                p.level, p.cell
            );
        }
    }
    points.len()
}

#[test]
fn carried_masks_are_a_fresh_meshs_bit_for_bit() {
    for name in ["base", "many"] {
        let mut scene = sized(&lightmesh_scene::builtin(name).unwrap(), 48, 36);
        // The last light a sun: its segments are rays without end.
        let sun = scene.lights.len() - 1;
        scene.lights[sun].kind = LightKind::Directional {
            direction: Vec3::new(-0.3, -1.0, -0.2).normalize(),
        };
        // Bounds that hold every pose below: one lattice for all frames.
        let b = scene.bounds();
        scene.light_mesh.bounds = Some(Aabb::new(b.min - Vec3::ONE, b.max + Vec3::ONE));
        let Some(mut gpu) = renderer(&scene, carried()) else {
            return;
        };
        let mut fresh = renderer(
            &scene,
            GpuSettings {
                reuse_masks: false,
                ..carried()
            },
        )
        .unwrap();
        let mut frames = vec![("first", scene.clone())];
        let mut s = scene.clone();
        s.camera.position += Vec3::new(0.7, 0.2, -0.3);
        frames.push(("camera moved", s.clone()));
        s.lights[0].position += Vec3::new(0.4, 0.1, 0.2);
        frames.push(("light moved", s.clone()));
        let o = s.objects.len() - 1;
        s.objects[o].world_from_object =
            Affine3A::from_translation(Vec3::new(0.3, 0.0, 0.2)) * s.objects[o].world_from_object;
        frames.push(("object moved", s.clone()));
        s.lights[sun].kind = LightKind::Directional {
            direction: Vec3::new(0.2, -1.0, -0.3).normalize(),
        };
        frames.push(("sun turned", s.clone()));
        frames.push(("nothing moved", s.clone()));
        let mut last_bricks = 0;
        let mut first_bvh = 0;
        let mut last_image = None;
        for (what, s) in &frames {
            let what = format!("{name}, {what}");
            let (image, t) = gpu.render(s).unwrap();
            let st = t.stats;
            assert_eq!(image, fresh.render(s).unwrap().0, "{what}: the image");
            assert_eq!(st.overflow, 0, "{what}");
            let points = pool_equals_cpu(&gpu, s, &what);
            eprintln!("{what}: {st:?}, {points} points");
            assert_eq!(st.bricks_carried, last_bricks, "{what}: all bricks kept");
            let lights = s.lights.len() as u32;
            // The BVH goes up whole once; a moved object rewrites the top
            // level alone.
            if what.ends_with("first") {
                assert!(st.bvh_bytes > 0);
                first_bvh = st.bvh_bytes;
            } else if what.ends_with("object moved") {
                assert!(st.bvh_bytes > 0 && st.bvh_bytes < first_bvh, "{what}");
            } else {
                assert_eq!(st.bvh_bytes, 0, "{what}");
            }
            match what.rsplit(", ").next().unwrap() {
                "first" => assert_eq!(st.bricks_carried, 0),
                "camera moved" | "nothing moved" => {
                    assert_eq!(
                        (st.lights_moved, st.swept_boxes, st.bits_retraced),
                        (0, 0, 0)
                    );
                }
                "light moved" | "sun turned" => {
                    // That light's bit at each kept point, nothing else.
                    assert_eq!((st.lights_moved, st.swept_boxes), (1, 0));
                    assert_eq!(st.bits_retraced, 64 * st.bricks_carried);
                    assert_ne!(Some(&image), last_image.as_ref(), "{what}: shadows moved");
                }
                "object moved" => {
                    assert_eq!((st.lights_moved, st.swept_boxes), (0, 1));
                    let all = 64 * st.bricks_carried * lights;
                    assert!(
                        st.bits_retraced > 0 && st.bits_retraced < all / 2,
                        "{what}: {} of {all} bits retraced",
                        st.bits_retraced
                    );
                }
                other => unreachable!("{other}"),
            }
            assert!(st.bricks >= last_bricks, "{what}");
            last_bricks = st.bricks;
            last_image = Some(image);
        }
    }
}

/// Another lattice (the scene's bounds grew), or depth-map masks: nothing
/// is carried.
#[test]
fn masks_are_not_carried_across_lattices_or_from_depth_maps() {
    let scene = sized(&without_mirrors("base"), 40, 30);
    let Some(mut gpu) = renderer(&scene, carried()) else {
        return;
    };
    gpu.render(&scene).unwrap();
    let (_, t) = gpu.render(&scene).unwrap();
    assert!(t.stats.bricks_carried > 0);
    let mut wider = scene.clone();
    wider.light_mesh.step = Some(scene_step(&scene) * 1.5);
    let (_, t) = gpu.render(&wider).unwrap();
    assert_eq!(t.stats.bricks_carried, 0, "another step");
    let mut maps = renderer(&scene, small()).unwrap();
    maps.render(&scene).unwrap();
    let (_, t) = maps.render(&scene).unwrap();
    assert_eq!(t.stats.bricks_carried, 0, "depth maps");
}

fn scene_step(scene: &Scene) -> f32 {
    LightMesh::paper_for_scene(scene).unwrap().levels()[0]
        .params
        .step
}

/// A pool too small for the kept bricks and the new: the frame starts from
/// an empty mesh instead of failing, and is still a fresh renderer's.
#[test]
fn a_pool_too_small_to_keep_starts_from_scratch() {
    let scene = sized(&without_mirrors("base"), 48, 36);
    let Some(probe) = renderer(&scene, carried())
        .as_mut()
        .map(|g| g.render(&scene).unwrap().1)
    else {
        return;
    };
    // Room for one frame's bricks and a few more, not for two views'.
    let bricks = probe.stats.bricks as u64;
    let settings = GpuSettings {
        max_pool_bytes: (bricks + bricks / 4) * 64 * 4,
        ..carried()
    };
    let mut gpu = renderer(&scene, settings.clone()).unwrap();
    gpu.render(&scene).unwrap();
    let mut turned = scene.clone();
    turned.camera.position = Vec3::new(-scene.camera.position.x - 6.0, 3.0, -4.0);
    turned.camera.look_at = Vec3::new(2.0, 0.5, 0.0);
    let (image, t) = gpu.render(&turned).unwrap();
    assert_eq!(t.stats.bricks_carried, 0, "{:?}", t.stats);
    let mut fresh = renderer(
        &turned,
        GpuSettings {
            reuse_masks: false,
            ..settings
        },
    )
    .unwrap();
    assert_eq!(image, fresh.render(&turned).unwrap().0);
}
