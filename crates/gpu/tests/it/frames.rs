//! Frames: the mesh is refilled every frame, so a frame depends only on the
//! scene it is given; timings come from timestamps or the CPU clock.

use crate::common;

use common::*;
use lightmesh_gpu::{GpuError, GpuSettings, TimingSource};

#[test]
fn frames_repeat_bit_for_bit_and_follow_the_scene() {
    let base = without_mirrors("base");
    let many = without_mirrors("many");
    let Some(mut gpu) = renderer(&base, small()) else {
        return;
    };
    let (a, _) = gpu.render(&sized(&base, 64, 48)).unwrap();
    let (b, _) = gpu.render(&sized(&base, 64, 48)).unwrap();
    assert_eq!(a, b, "the same frame twice");
    // Other lights, another size, then back: as a fresh renderer draws them.
    let (m, _) = gpu.render(&sized(&many, 80, 40)).unwrap();
    let (c, _) = gpu.render(&sized(&base, 64, 48)).unwrap();
    assert_eq!(a, c);
    let mut fresh = renderer(&many, small()).unwrap();
    assert_eq!(m, fresh.render(&sized(&many, 80, 40)).unwrap().0);
    // Moved lights and geometry.
    let mut moved = base.clone();
    moved.lights[0].position.x += 1.0;
    moved.objects.swap(1, 2);
    let (d, _) = gpu.render(&sized(&moved, 64, 48)).unwrap();
    let mut fresh = renderer(&moved, small()).unwrap();
    assert_eq!(d, fresh.render(&sized(&moved, 64, 48)).unwrap().0);
    assert_ne!(a, d);
}

#[test]
fn timings_come_from_timestamps_or_the_cpu_clock() {
    let scene = without_mirrors("base");
    for timestamps in [true, false] {
        let settings = GpuSettings {
            timestamps,
            ..small()
        };
        let Some(mut gpu) = renderer(&scene, settings) else {
            return;
        };
        let (_, t) = gpu.render(&sized(&scene, 64, 48)).unwrap();
        eprintln!("{t:?}");
        if !timestamps {
            assert_eq!(t.source, TimingSource::CpuClock);
        }
        assert_eq!(t.source, gpu.timing_source());
        for (phase, s) in [
            ("gbuffer", t.gbuffer),
            ("cube maps", t.cube_maps),
            ("fill", t.fill),
            ("shade", t.shade),
            ("readback", t.readback),
        ] {
            assert!(s > 0.0 && s < t.total, "{phase}: {s} s of {} s", t.total);
        }
        assert!(t.stats.bricks > 0 && t.stats.batches == 1);
    }
}

#[test]
fn limits_are_errors_not_panics() {
    let scene = without_mirrors("base");
    let Some(mut gpu) = renderer(&scene, small()) else {
        return;
    };
    assert!(matches!(
        gpu.render(&sized(&scene, 0, 10)),
        Err(GpuError::Scene(_))
    ));
    // A pool too small for the frame's bricks.
    let settings = GpuSettings {
        max_pool_bytes: 4096,
        ..small()
    };
    let mut tiny = renderer(&scene, settings).unwrap();
    let e = tiny.render(&sized(&scene, 64, 48)).unwrap_err();
    assert!(matches!(e, GpuError::TooLarge(_)), "{e}");
    assert!(e.to_string().contains("larger mesh step"), "{e}");
    let bad = GpuSettings {
        cube_resolution: 0,
        ..small()
    };
    assert!(matches!(
        lightmesh_gpu::GpuRenderer::new(&scene, bad),
        Err(GpuError::Unsupported(_))
    ));
}

#[test]
fn the_no_adapter_error_says_how_to_get_one() {
    let e = GpuError::NoAdapter("none".into()).to_string();
    assert!(
        e.contains("mesa-vulkan-drivers") && e.contains("lavapipe"),
        "{e}"
    );
}

#[test]
fn the_papers_mesh_is_noted() {
    use lightmesh_gpu::GpuMethod::{Lmm1, Rrta};
    let base = lightmesh_scene::builtin("base").unwrap();
    let notes = lightmesh_gpu::notes(&base, Lmm1);
    assert_eq!(notes.len(), 1, "{notes:?}");
    assert!(notes[0].contains("paper's LMM1"));
    // RRTA has no mesh.
    assert!(lightmesh_gpu::notes(&base, Rrta).is_empty());
    let mut plain = base.clone();
    plain.light_mesh.adaptive = Some(false);
    assert!(lightmesh_gpu::notes(&plain, Lmm1).is_empty());
}
