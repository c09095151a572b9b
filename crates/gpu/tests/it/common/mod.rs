//! What the GPU tests share: an adapter or a visible skip, the reference
//! scenes without mirrors, and the CPU oracle.

#![allow(dead_code)]

use lightmesh_core::prelude::*;
use lightmesh_gpu::{GpuError, GpuRenderer, GpuSettings};

/// A renderer for `scene`, or `None` (with a message) where no adapter
/// exists; with `LIGHTMESH_REQUIRE_GPU=1` a missing adapter fails the test.
pub fn renderer(scene: &Scene, settings: GpuSettings) -> Option<GpuRenderer> {
    match GpuRenderer::new(scene, settings) {
        Ok(r) => Some(r),
        Err(GpuError::NoAdapter(why)) => {
            no_adapter(&why);
            None
        }
        Err(e) => panic!("GpuRenderer::new: {e}"),
    }
}

/// Says that a test is skipped for want of an adapter; with
/// `LIGHTMESH_REQUIRE_GPU=1` fails it instead.
pub fn no_adapter(why: &str) {
    if std::env::var("LIGHTMESH_REQUIRE_GPU").is_ok_and(|v| v == "1") {
        panic!("LIGHTMESH_REQUIRE_GPU=1 but no GPU adapter: {why}");
    }
    eprintln!(
        "skipped: no GPU adapter ({why}); install mesa-vulkan-drivers for lavapipe, \
         or set LIGHTMESH_REQUIRE_GPU=1 to make this a failure"
    );
}

/// Built-in scene `name` with every mirror turned off (kr = 0).
pub fn without_mirrors(name: &str) -> Scene {
    let mut s = lightmesh_scene::builtin(name).unwrap_or_else(|| panic!("no built-in {name}"));
    for m in &mut s.materials {
        m.kr = 0.0;
    }
    s
}

/// The CPU's image of `scene` at `width x height` with `method` (over a
/// fresh mesh for the light mesh methods).
pub fn cpu_image(scene: &Scene, width: u32, height: u32, method: Method) -> Film {
    let scene = &sized(scene, width, height);
    let accel = SceneAccel::build(scene);
    let mesh = method
        .uses_mesh()
        .then(|| LightMesh::paper_for_scene(scene).unwrap());
    let settings = RenderSettings::new(method, 1);
    let options = RenderOptions::with_mesh(mesh.as_ref());
    render_with(scene, &accel, &settings, options).unwrap().film
}

/// The CPU's LMM1 image of `scene` at `width x height` over a fresh mesh.
pub fn cpu_lmm1(scene: &Scene, width: u32, height: u32) -> Film {
    cpu_image(scene, width, height, Method::Lmm1)
}

/// Small settings for lavapipe.
pub fn small() -> GpuSettings {
    GpuSettings {
        cube_resolution: 256,
        ..Default::default()
    }
}

/// `scene` with its camera at `width x height`: the GPU renders at the
/// camera's resolution.
pub fn sized(scene: &Scene, width: u32, height: u32) -> Scene {
    let mut s = scene.clone();
    s.camera.width = width;
    s.camera.height = height;
    s
}
