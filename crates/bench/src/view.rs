//! `lightmesh-bench view`: the window's CPU path, as its worker runs it
//! (`crates/cli/src/view/worker.rs`), timed after each kind of edit. The
//! acceleration structure is kept; the light mesh is kept (the camera
//! moved), carried by `LightMesh::next_frame` (a light moved) or built
//! again (a light added); then the progressive stages render band by band
//! (`lightmesh_view::progressive`). Printed: seconds from the edit to the
//! end of each stage, so the first coarse image and the full resolution at
//! one sample per pixel can be read against issue 17's targets (100 ms and
//! 1 s at 960x540 on two cores).

use std::time::Instant;

use lightmesh_core::glam::Vec3;
use lightmesh_core::integrator::{Region, RenderOptions};
use lightmesh_core::lightmesh::FrameChange;
use lightmesh_core::prelude::*;
use lightmesh_view::progressive::{Stage, bands, schedule};

/// The edits measured, in this order on one kept structure and mesh.
const EDITS: [&str; 3] = ["camera moved", "light moved", "light added"];

/// Runs the table for `scenes` (comma-separated built-ins) at
/// `width x height` with `method`, on `threads` worker threads; each edit
/// is timed `repeat` times and the fastest run is printed.
pub fn run(scenes: &str, width: u32, height: u32, method: Method, threads: usize, repeat: usize) {
    let pool = super::pool(threads);
    println!(
        "lightmesh view's CPU path: {width}x{height}, {method}, {threads} worker thread(s), fastest of {repeat}"
    );
    println!(
        "{:<8} {:<13} {:>9} {:>9} {:>9} {:>9}  mesh",
        "scene", "edit", "prep ms", "1/8 ms", "1/4 ms", "full ms"
    );
    assert!(
        width >= 32 && height >= 8,
        "lightmesh-bench view: {width}x{height} is too small for the coarse stages (at least 32x8)"
    );
    for name in scenes.split(',').map(str::trim) {
        let mut scene = super::bench_scene(name);
        assert!(
            !scene.lights.is_empty(),
            "lightmesh-bench view: {name} has no light to move"
        );
        scene.camera.width = width;
        scene.camera.height = height;
        let accel = pool.install(|| SceneAccel::build(&scene));
        for edit in EDITS {
            let mut best: Option<Row> = None;
            for _ in 0..repeat.max(1) {
                let row = pool.install(|| time_edit(&scene, &accel, method, edit));
                if best.as_ref().is_none_or(|b| row.stages[2] < b.stages[2]) {
                    best = Some(row);
                }
            }
            let b = best.expect("one run");
            println!(
                "{:<8} {:<13} {:>9.1} {:>9.1} {:>9.1} {:>9.1}  {}",
                name,
                edit,
                b.prep * 1e3,
                b.stages[0] * 1e3,
                b.stages[1] * 1e3,
                b.stages[2] * 1e3,
                b.mesh
            );
        }
    }
}

/// Seconds from the edit: preparing the mesh, and the end of each stage
/// (1/8, 1/4, full at 1 spp).
struct Row {
    prep: f64,
    stages: [f64; 3],
    mesh: &'static str,
}

/// The scene before the edit, its mesh filled by a full render (as the
/// window has it when the user starts an edit), then the edit timed.
fn time_edit(scene: &Scene, accel: &SceneAccel, method: Method, edit: &str) -> Row {
    let uses_mesh = method.uses_mesh();
    let mesh = uses_mesh.then(|| LightMesh::for_scene(scene).expect("a valid mesh"));
    let full = schedule(scene.camera.width, scene.camera.height, 1, false);
    render_stage(scene, accel, method, mesh.as_ref(), full[full.len() - 1]);

    let mut edited = scene.clone();
    let diagonal = scene.bounds().diagonal();
    match edit {
        "camera moved" => {
            let c = &mut edited.camera;
            let right = (c.look_at - c.position).cross(c.up).normalize_or_zero();
            c.position += right * 0.02 * diagonal;
        }
        "light moved" => edited.lights[0].position += Vec3::new(0.03, 0.0, 0.02) * diagonal,
        _ => {
            let mut l = edited.lights[0].clone();
            l.position += Vec3::new(-0.05, 0.0, 0.04) * diagonal;
            edited.lights.push(l);
        }
    }

    let t0 = Instant::now();
    let (mesh, how) = match (mesh, edit) {
        (None, _) => (None, "none"),
        (Some(m), "camera moved") => (Some(m), "kept"),
        (Some(m), "light moved") => {
            let change = FrameChange {
                lights: &edited.lights,
                swept: &[],
            };
            let (next, _) = m.next_frame(&change, accel).expect("a carried mesh");
            (Some(next), "next frame")
        }
        (Some(_), _) => (
            Some(LightMesh::for_scene(&edited).expect("a valid mesh")),
            "built",
        ),
    };
    let prep = t0.elapsed().as_secs_f64();
    let mut stages = [0.0; 3];
    for (k, stage) in schedule(edited.camera.width, edited.camera.height, 1, false)
        .into_iter()
        .take(3)
        .enumerate()
    {
        render_stage(&edited, accel, method, mesh.as_ref(), stage);
        stages[k] = t0.elapsed().as_secs_f64();
    }
    Row {
        prep,
        stages,
        mesh: how,
    }
}

/// One stage rendered band by band, as the worker renders it.
fn render_stage(
    scene: &Scene,
    accel: &SceneAccel,
    method: Method,
    mesh: Option<&LightMesh>,
    stage: Stage,
) {
    let mut s = scene.clone();
    s.camera.width = stage.width;
    s.camera.height = stage.height;
    let settings = RenderSettings::new(method, stage.spp);
    for (y0, y1) in bands(stage.height) {
        let options = RenderOptions {
            mesh,
            progress: None,
            region: Some(Region {
                x0: 0,
                y0,
                x1: stage.width,
                y1,
            }),
            aovs: false,
        };
        render_with(&s, accel, &settings, options).expect("the stage renders");
    }
}
