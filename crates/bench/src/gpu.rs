//! `lightmesh-bench gpu`: LMM1 (the mesh refilled every frame) and RRTA (rays
//! through the BVH) on the GPU (`lightmesh-gpu`), per phase, in frames per
//! second and, for RRTA, in rays per second.

use lightmesh_core::prelude::*;
use lightmesh_gpu::{GpuMethod, GpuRenderer, GpuSettings, GpuTimings, Masks};

/// `scene` with `n` lights: `street` with `n` street lamps; other scenes
/// with their lights replaced by `n` white ones on a ring of radius 6 at
/// height 5 (`many`'s ring), 256 W/sr shared among them.
pub fn with_lights(name: &str, n: usize) -> Scene {
    if name == "street" {
        return lightmesh_scene::street::street(n);
    }
    let mut s =
        lightmesh_scene::builtin(name).unwrap_or_else(|| panic!("no built-in scene {name}"));
    s.lights = (0..n)
        .map(|k| {
            let a = std::f32::consts::TAU * (k as f32 + 0.5) / n as f32;
            Light::point(
                Vec3::new(6.0 * a.cos(), 5.0, 6.0 * a.sin()),
                Vec3::ONE,
                256.0 / n as f32,
            )
        })
        .collect();
    s
}

fn parse_list<T: std::str::FromStr>(s: &str, what: &str) -> Vec<T> {
    s.split(',')
        .map(|v| {
            v.trim()
                .parse()
                .unwrap_or_else(|_| panic!("bad {what} '{v}' in '{s}'"))
        })
        .collect()
}

fn parse_size(s: &str) -> (u32, u32) {
    let (w, h) = s
        .split_once('x')
        .unwrap_or_else(|| panic!("bad size '{s}' (WIDTHxHEIGHT)"));
    (w.parse().expect("width"), h.parse().expect("height"))
}

/// Mean of each phase over `frames` frames.
fn mean(ts: &[GpuTimings]) -> [f64; 7] {
    let n = ts.len().max(1) as f64;
    let mut m = [0.0; 7];
    for t in ts {
        let gpu = t.gbuffer + t.cube_maps + t.fill + t.shade;
        for (k, v) in [
            t.gbuffer,
            t.cube_maps,
            t.fill,
            t.shade,
            t.readback,
            gpu,
            t.total,
        ]
        .into_iter()
        .enumerate()
        {
            m[k] += v / n;
        }
    }
    m
}

/// The rays RRTA traces for `scene` at `w x h`: camera rays, shadow
/// segments and reflections, counted by the CPU's RRTA of the same image
/// (the GPU's traces the same rays).
fn rrta_rays(scene: &Scene, w: u32, h: u32) -> u64 {
    let accel = SceneAccel::build(scene);
    let settings = RenderSettings::new(Method::Rrta, 1);
    let mut scene = scene.clone();
    scene.camera.width = w;
    scene.camera.height = h;
    let out = render(&scene, &accel, &settings).expect("the CPU's RRTA");
    out.rays.camera + out.rays.shadow + out.rays.reflection
}

fn parse_method(m: &str) -> (GpuMethod, Masks) {
    match m {
        "lmm1" => (GpuMethod::Lmm1, Masks::DepthMaps),
        "lmm1-rays" => (GpuMethod::Lmm1, Masks::Rays),
        "lmm" => (GpuMethod::Lmm, Masks::DepthMaps),
        "lmm-rays" => (GpuMethod::Lmm, Masks::Rays),
        "rrta" => (GpuMethod::Rrta, Masks::DepthMaps),
        _ => panic!("bad method '{m}' (lmm1, lmm1-rays, lmm, lmm-rays or rrta)"),
    }
}

pub fn run(scenes: &str, methods: &str, lights: &str, sizes: &str, cube: u32, frames: u32) {
    let lights: Vec<usize> = parse_list(lights, "light count");
    let sizes: Vec<(u32, u32)> = sizes.split(',').map(parse_size).collect();
    let methods: Vec<&str> = methods.split(',').map(str::trim).collect();
    let mut printed_header = false;
    for name in scenes.split(',').map(str::trim) {
        for &n in &lights {
            for &method_name in &methods {
                let (method, masks) = parse_method(method_name);
                let settings = GpuSettings {
                    method,
                    masks,
                    cube_resolution: cube,
                    ..Default::default()
                };
                let mut scene = with_lights(name, n);
                let mut gpu = match GpuRenderer::new(&scene, settings.clone()) {
                    Ok(g) => g,
                    Err(e) => {
                        eprintln!("lightmesh-bench gpu: {e}");
                        std::process::exit(1);
                    }
                };
                if !printed_header {
                    let a = gpu.adapter();
                    println!(
                        "adapter: {} ({:?}, {:?}, driver {} {}); cube maps {cube}^2 x 6 per light; \
                     mean of {frames} frames after one warm-up; phases by {}",
                        a.name,
                        a.device_type,
                        a.backend,
                        a.driver,
                        a.driver_info,
                        gpu.timing_source()
                    );
                    println!(
                        "{:<7} {:<9} {:>9} {:>6} {:>4} {:>8} {:>9} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9} {:>7} {:>8}",
                        "scene",
                        "method",
                        "size",
                        "lights",
                        "btch",
                        "bricks",
                        "map tris",
                        "gbuf ms",
                        "maps ms",
                        "fill ms",
                        "shade ms",
                        "read ms",
                        "gpu ms",
                        "frame ms",
                        "fps",
                        "Mrays/s"
                    );
                    printed_header = true;
                }
                for &(w, h) in &sizes {
                    scene.camera.width = w;
                    scene.camera.height = h;
                    let mut ts = Vec::new();
                    for k in 0..=frames {
                        match gpu.render(&scene) {
                            // The first frame grows the pool: not timed.
                            Ok((_, t)) if k > 0 => ts.push(t),
                            Ok(_) => {}
                            Err(e) => {
                                eprintln!("lightmesh-bench gpu: {name} {w}x{h} {n} lights: {e}");
                                std::process::exit(1);
                            }
                        }
                    }
                    let m = mean(&ts);
                    let last = ts.last().map(|t| t.stats).unwrap_or_default();
                    // RRTA's rays per second of GPU time (its one pass).
                    let mrays = if method == GpuMethod::Rrta {
                        format!("{:.1}", rrta_rays(&scene, w, h) as f64 / m[5] / 1e6)
                    } else {
                        "-".into()
                    };
                    println!(
                        "{:<7} {:<9} {:>9} {:>6} {:>4} {:>8} {:>9} {:>9.2} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>9.2} {:>7.2} {:>8}",
                        name,
                        method_name,
                        format!("{w}x{h}"),
                        n,
                        last.batches,
                        last.bricks,
                        format!("{:.1}M", last.map_triangles as f64 / 1e6),
                        m[0] * 1e3,
                        m[1] * 1e3,
                        m[2] * 1e3,
                        m[3] * 1e3,
                        m[4] * 1e3,
                        m[5] * 1e3,
                        m[6] * 1e3,
                        1.0 / m[6],
                        mrays
                    );
                }
            }
        }
    }
}
