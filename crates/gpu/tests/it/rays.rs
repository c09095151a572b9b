//! RRTA on the GPU (`GpuMethod::Rrta`: camera rays, shadow segments and
//! mirrors through the BVH) against the CPU's RRTA, on the built-in scenes
//! with their mirrors: the target is an 8-bit sRGB RMSE of at most
//! 0.5 (at 640x480; here 80x60 to keep CI short), with the mirror sphere of
//! `base` showing its reflection as the CPU's does.

use crate::common;

use common::*;
use lightmesh_core::prelude::*;
use lightmesh_gpu::{GpuMethod, GpuSettings, Masks};

const W: u32 = 80;
const H: u32 = 60;

fn rrta() -> GpuSettings {
    GpuSettings {
        method: GpuMethod::Rrta,
        ..small()
    }
}

/// The GPU's and the CPU's RRTA of built-in `name`: (8-bit sRGB RMSE,
/// FLIP), or `None` without an adapter.
fn rrta_against_cpu(name: &str, scene: &Scene) -> Option<(Film, Film, f64, f64)> {
    let mut gpu = renderer(scene, rrta())?;
    let (film, t) = gpu.render(&sized(scene, W, H)).unwrap();
    let cpu = cpu_image(scene, W, H, Method::Rrta);
    let m = lightmesh_metrics::compare_films(&cpu, &film)
        .unwrap()
        .metrics;
    eprintln!(
        "{name}: RRTA on {}: RMSE {:.4} (8-bit sRGB), FLIP {:.5}, {:.1} ms",
        gpu.adapter().name,
        m.rmse_srgb8,
        m.flip,
        1e3 * t.total
    );
    Some((cpu, film, m.rmse_srgb8, m.flip))
}

#[test]
fn rrta_matches_the_cpu_on_every_builtin_scene() {
    for name in ["base", "many", "leaves", "street"] {
        let scene = lightmesh_scene::builtin(name).unwrap();
        if let Some((_, _, rmse, flip)) = rrta_against_cpu(name, &scene) {
            assert!(rmse <= 0.5, "{name}: RMSE {rmse}");
            assert!(flip <= 0.01, "{name}: FLIP {flip}");
        }
    }
}

/// The mirror sphere of `base` reflects: with its mirror turned off the
/// GPU's image changes there as the CPU's does.
#[test]
fn mirrors_reflect_as_on_the_cpu() {
    let scene = lightmesh_scene::builtin("base").unwrap();
    assert!(scene.materials.iter().any(|m| m.kr > 0.0));
    let Some((cpu, gpu, _, _)) = rrta_against_cpu("base", &scene) else {
        return;
    };
    let flat = without_mirrors("base");
    let Some((cpu_flat, gpu_flat, _, _)) = rrta_against_cpu("base without mirrors", &flat) else {
        return;
    };
    // Pixels that the reflection changes on the CPU change the same way on
    // the GPU.
    let mut changed = 0;
    for k in 0..cpu.pixels.len() {
        let want = cpu.pixels[k] - cpu_flat.pixels[k];
        let got = gpu.pixels[k] - gpu_flat.pixels[k];
        if want.abs().max_element() > 0.02 {
            changed += 1;
            assert!(
                (want - got).abs().max_element() <= 0.02 + 0.05 * want.abs().max_element(),
                "pixel {k}: the reflection adds {want} on the CPU, {got} on the GPU"
            );
        }
    }
    assert!(changed > 20, "only {changed} pixels show a reflection");
}

/// Moving an object between frames moves its shadow: the BVH's top level
/// follows the scene's transforms.
#[test]
fn moved_objects_are_traced_where_they_are() {
    let mut scene = without_mirrors("base");
    let Some(mut gpu) = renderer(&scene, rrta()) else {
        return;
    };
    let (before, _) = gpu.render(&sized(&scene, W, H)).unwrap();
    let moved = scene
        .objects
        .iter()
        .position(|o| matches!(o.shape, Shape::Sphere(_)))
        .expect("base has a sphere");
    scene.objects[moved].world_from_object = Affine3A::from_translation(Vec3::new(0.7, 0.0, 0.4))
        * scene.objects[moved].world_from_object;
    let (after, _) = gpu.render(&sized(&scene, W, H)).unwrap();
    let cpu = cpu_image(&scene, W, H, Method::Rrta);
    let m = lightmesh_metrics::compare_films(&cpu, &after)
        .unwrap()
        .metrics;
    assert!(m.rmse_srgb8 <= 0.5, "after the move: RMSE {}", m.rmse_srgb8);
    let d = lightmesh_metrics::compare_films(&before, &after)
        .unwrap()
        .metrics;
    assert!(d.flip > 0.01, "the image did not change: FLIP {}", d.flip);
}

fn ray_masks() -> GpuSettings {
    GpuSettings {
        masks: Masks::Rays,
        ..small()
    }
}

/// LMM1 with masks by rays fills every light point with the CPU's mask, bit
/// for bit (`LightMesh::evaluate`: the same segments through the same BVH).
#[test]
fn ray_traced_masks_equal_the_cpus_bit_for_bit() {
    for name in ["base", "many", "leaves"] {
        let scene = lightmesh_scene::builtin(name).unwrap();
        let Some(mut gpu) = renderer(&scene, ray_masks()) else {
            return;
        };
        let (_, t) = gpu.render(&sized(&scene, W, H)).unwrap();
        assert_eq!(t.stats.overflow, 0);
        assert_eq!(t.stats.map_triangles, 0, "{name}: no depth map is drawn");
        let points = gpu.mesh_masks().unwrap();
        assert!(points.len() > 1000, "{name}: {} points", points.len());
        let accel = SceneAccel::build(&scene);
        let mesh = LightMesh::paper_for_scene(&scene).unwrap();
        let levels = mesh.levels();
        let mut differ = Vec::new();
        for p in &points {
            let want = mesh.evaluate(levels[p.level].point(p.cell), &accel);
            for i in 0..scene.lights.len() {
                let cpu = want[i / 64] >> (i % 64) & 1 == 1;
                let gpu = p.mask[i / 32] >> (i % 32) & 1 == 1;
                if cpu != gpu {
                    differ.push((p.level, p.cell, i, cpu));
                }
            }
        }
        eprintln!(
            "{name}: {} light points by rays, {} bits differ from the CPU's",
            points.len(),
            differ.len()
        );
        assert!(
            differ.is_empty(),
            "{name}: bits that differ (level, cell, light, cpu): {:?}",
            &differ[..differ.len().min(10)]
        );
    }
}

/// LMM1 with masks by rays renders the CPU's LMM1 image, mirrors included
/// (RMSE <= 0.5 in 8-bit sRGB, the target), where depth maps only
/// come within 2.
#[test]
fn lmm1_with_ray_masks_matches_the_cpu() {
    // Not `street` (64 lamps): every light point of its bricks traces 64
    // segments, which took lavapipe 70 s even at 40x30 (RMSE 0.029 there).
    for (name, w, h) in [("base", W, H), ("many", W, H), ("leaves", W, H)] {
        let scene = lightmesh_scene::builtin(name).unwrap();
        let Some(mut gpu) = renderer(&scene, ray_masks()) else {
            return;
        };
        let (film, _) = gpu.render(&sized(&scene, w, h)).unwrap();
        let cpu = cpu_lmm1(&scene, w, h);
        let m = lightmesh_metrics::compare_films(&cpu, &film)
            .unwrap()
            .metrics;
        eprintln!(
            "{name}: LMM1 with masks by rays: RMSE {:.4} (8-bit sRGB), FLIP {:.5}",
            m.rmse_srgb8, m.flip
        );
        assert!(m.rmse_srgb8 <= 0.5, "{name}: RMSE {}", m.rmse_srgb8);
    }
}

/// LMM on the GPU (step 3 by segments through the BVH) with masks by rays
/// renders the CPU's LMM image (RMSE <= 0.5, the target); with
/// depth maps it stays within LMM1's tolerance of it.
#[test]
fn lmm_with_step_3_matches_the_cpu() {
    for name in ["base", "many", "leaves"] {
        let scene = lightmesh_scene::builtin(name).unwrap();
        let settings = GpuSettings {
            method: GpuMethod::Lmm,
            ..ray_masks()
        };
        let Some(mut gpu) = renderer(&scene, settings) else {
            return;
        };
        let (film, _) = gpu.render(&sized(&scene, W, H)).unwrap();
        let cpu = cpu_image(&scene, W, H, Method::Lmm);
        let m = lightmesh_metrics::compare_films(&cpu, &film)
            .unwrap()
            .metrics;
        let lmm1 = cpu_lmm1(&scene, W, H);
        let step3 = lightmesh_metrics::compare_films(&lmm1, &cpu)
            .unwrap()
            .metrics;
        eprintln!(
            "{name}: LMM with masks by rays: RMSE {:.4} (8-bit sRGB), FLIP {:.5}; the CPU's \
             LMM and LMM1 differ by {:.4}",
            m.rmse_srgb8, m.flip, step3.rmse_srgb8
        );
        assert!(m.rmse_srgb8 <= 0.5, "{name}: RMSE {}", m.rmse_srgb8);
        // Step 3 was taken: the image is not LMM1's.
        assert!(step3.rmse_srgb8 > 0.5, "{name}: LMM is LMM1 here");
        // With depth maps: within the FLIP tolerance of tests/it/images.rs.
        let maps = GpuSettings {
            method: GpuMethod::Lmm,
            ..small()
        };
        let mut gpu = renderer(&scene, maps).unwrap();
        let (film, _) = gpu.render(&sized(&scene, W, H)).unwrap();
        let d = lightmesh_metrics::compare_films(&cpu, &film)
            .unwrap()
            .metrics;
        eprintln!(
            "{name}: LMM with depth maps: RMSE {:.4}, FLIP {:.5}",
            d.rmse_srgb8, d.flip
        );
        assert!(d.flip <= 0.03, "{name}: FLIP {}", d.flip);
    }
}

/// The reference method on the GPU (sphere lights, 16 stratified samples per
/// light, seeded as the CPU seeds them) against the CPU's: the same image but
/// for samples that float differences (the GPU's sin and cos) flip.
#[test]
fn the_reference_method_matches_the_cpu() {
    for name in ["base", "many", "leaves"] {
        let scene = lightmesh_scene::builtin(name).unwrap();
        let settings = GpuSettings {
            method: GpuMethod::Reference { samples: 16 },
            ..small()
        };
        let Some(mut gpu) = renderer(&scene, settings) else {
            return;
        };
        let (film, _) = gpu.render(&sized(&scene, W, H)).unwrap();
        let cpu = cpu_image(&scene, W, H, Method::Reference { samples: 16 });
        let m = lightmesh_metrics::compare_films(&cpu, &film)
            .unwrap()
            .metrics;
        let hard = cpu_image(&scene, W, H, Method::Rrta);
        let soft = lightmesh_metrics::compare_films(&hard, &cpu)
            .unwrap()
            .metrics;
        eprintln!(
            "{name}: the reference on the GPU: RMSE {:.4} (8-bit sRGB), FLIP {:.5}; the CPU's \
             reference and RRTA differ by {:.4}",
            m.rmse_srgb8, m.flip, soft.rmse_srgb8
        );
        assert!(m.rmse_srgb8 <= 0.5, "{name}: RMSE {}", m.rmse_srgb8);
        assert!(soft.rmse_srgb8 > 0.5, "{name}: no soft shadow to compare");
    }
}
