//! `lightmesh-bench gpu`: LMM1 (the mesh refilled every frame) and RRTA (rays
//! through the BVH) on the GPU (`lightmesh-gpu`), per phase, in frames per
//! second and, for RRTA, in rays per second. `lightmesh-bench gpu-animate`:
//! an animation's frames with the masks carried from frame to frame against
//! a mesh filled from scratch.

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

/// The value, or the error after `what` on stderr and exit code 1.
fn or_exit<T>(r: Result<T, lightmesh_gpu::GpuError>, what: &str) -> T {
    r.unwrap_or_else(|e| {
        eprintln!("{what}: {e}");
        std::process::exit(1);
    })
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
                // Each frame fills its mesh (a kept mesh would make every
                // frame after the first a static one: see `gpu-animate`).
                let settings = GpuSettings {
                    method,
                    masks,
                    cube_resolution: cube,
                    reuse_masks: false,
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

/// `lightmesh-bench gpu-animate`: frames `0..frames` of `name`'s built-in
/// animation at `width x height` on the GPU with masks by rays, by two
/// renderers in one run, frame by frame: one keeps the light mesh from
/// frame to frame (`GpuSettings::reuse_masks`), one fills it from scratch.
/// Both draw each frame on the lattice the whole animation shares.
pub fn animate(name: &str, width: u32, height: u32, frames: u32, method: &str) {
    use lightmesh_core::animation::Sequence;
    let (method, masks) = parse_method(method);
    assert!(
        masks == Masks::Rays,
        "gpu-animate carries masks by rays: use lmm1-rays or lmm-rays"
    );
    let mut base = lightmesh_scene::builtin(name).unwrap_or_else(|| panic!("no built-in {name}"));
    base.camera.width = width;
    base.camera.height = height;
    // The GPU's mesh is the paper's.
    base.light_mesh.adaptive = Some(false);
    let animation = lightmesh_scene::animations::builtin_animation(name, &base)
        .unwrap_or_else(|| panic!("{name} has no built-in animation"));
    let sequence = Sequence::new(
        &base,
        &animation,
        RenderSettings::new(Method::Lmm1, 1),
        false,
    )
    .expect("valid");
    let settings = GpuSettings {
        method,
        masks,
        // Phases by the CPU clock (see `drag`).
        timestamps: false,
        ..Default::default()
    };
    let open = |s: GpuSettings| or_exit(GpuRenderer::new(&base, s), "lightmesh-bench gpu-animate");
    let mut reused = open(settings.clone());
    let mut scratch = open(GpuSettings {
        reuse_masks: false,
        ..settings
    });
    let a = reused.adapter();
    println!(
        "{name} animated, {width}x{height}, {} lights, {method:?} with masks by rays, frames 0..{}; \
         adapter {} ({:?}); reused = the light mesh kept from frame to frame, scratch = filled \
         each frame (same frames, interleaved); ms = the whole frame (upload, passes, readback); \
         phases by {} (each submitted alone)\n",
        base.lights.len(),
        frames.max(1) - 1,
        a.name,
        a.device_type,
        reused.timing_source()
    );
    println!(
        "| frame | reused ms | scratch ms | scratch / reused | reused fill ms | scratch fill ms | bricks | kept | lights moved | swept boxes | bits retraced (share) | BVH KiB | same pixels |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let (mut sum_r, mut sum_s) = (0.0, 0.0);
    for f in 0..frames.max(1) {
        let scene = sequence.scene(f);
        let render = |gpu: &mut GpuRenderer| {
            or_exit(
                gpu.render(&scene),
                &format!("lightmesh-bench gpu-animate: frame {f}"),
            )
        };
        let (film_r, tr) = render(&mut reused);
        let (film_s, ts) = render(&mut scratch);
        if f > 0 {
            sum_r += tr.total;
            sum_s += ts.total;
        }
        let st = tr.stats;
        let bits = st.bricks_carried as f64 * 64.0 * scene.lights.len().max(1) as f64;
        println!(
            "| {f} | {:.1} | {:.1} | {:.2} | {:.1} | {:.1} | {} | {} | {} | {} | {} ({:.1} %) | {:.1} | {} |",
            tr.total * 1e3,
            ts.total * 1e3,
            ts.total / tr.total,
            tr.fill * 1e3,
            ts.fill * 1e3,
            st.bricks,
            st.bricks_carried,
            st.lights_moved,
            st.swept_boxes,
            st.bits_retraced,
            if bits > 0.0 {
                100.0 * st.bits_retraced as f64 / bits
            } else {
                0.0
            },
            st.bvh_bytes as f64 / 1024.0,
            if film_r == film_s { "yes" } else { "**NO**" }
        );
    }
    if frames > 1 {
        println!(
            "\nframes 1..{}: reused {:.1} ms, scratch {:.1} ms a frame: {:.2}x",
            frames - 1,
            sum_r / (frames - 1) as f64 * 1e3,
            sum_s / (frames - 1) as f64 * 1e3,
            sum_s / sum_r
        );
    }
}

/// `lightmesh-bench gpu-drag`: light 0 of `name` (with `lights` lights, as
/// `gpu` places them) moved a little each frame, as a designer drags it,
/// by three renderers side by side: depth-map masks (refilled each frame),
/// masks by rays refilled, and masks by rays kept (only the dragged light's
/// bits retraced).
pub fn drag(name: &str, lights: usize, width: u32, height: u32, frames: u32) {
    let mut scene = with_lights(name, lights);
    scene.camera.width = width;
    scene.camera.height = height;
    let kinds = [
        ("depth maps", Masks::DepthMaps, false),
        ("rays, refilled", Masks::Rays, false),
        ("rays, kept", Masks::Rays, true),
    ];
    let mut gpus: Vec<GpuRenderer> = kinds
        .iter()
        .map(|&(_, masks, reuse_masks)| {
            let settings = GpuSettings {
                masks,
                reuse_masks,
                // Phases by the CPU clock, each submitted alone: lavapipe's
                // timestamps put most of a kept frame's work in no phase.
                timestamps: false,
                ..Default::default()
            };
            or_exit(
                GpuRenderer::new(&scene, settings),
                "lightmesh-bench gpu-drag",
            )
        })
        .collect();
    let a = gpus[0].adapter();
    println!(
        "{name}, {} lights, {width}x{height}, LMM1, light 0 dragged 1 cm a frame, frames 0..{}; \
         adapter {} ({:?}); ms = the whole frame, fill = depth maps or segments and touch, by the \
         CPU clock (each phase submitted alone); frame 0 compiles the pipelines\n",
        scene.lights.len(),
        frames.max(1) - 1,
        a.name,
        a.device_type
    );
    println!(
        "| frame | {} | bits retraced (kept) | same pixels (rays) |",
        {
            let names: Vec<String> = kinds
                .iter()
                .map(|(k, _, _)| format!("{k} ms | {k} fill ms"))
                .collect();
            names.join(" | ")
        }
    );
    println!("|---|{}---|---|", "---|---|".repeat(kinds.len()));
    let mut sums = vec![0.0; kinds.len()];
    for f in 0..frames.max(1) {
        scene.lights[0].position.x += 0.01;
        let mut cells = Vec::new();
        let mut films = Vec::new();
        let mut retraced = 0;
        for (k, gpu) in gpus.iter_mut().enumerate() {
            let (film, t) = or_exit(
                gpu.render(&scene),
                &format!("lightmesh-bench gpu-drag: frame {f}"),
            );
            if f > 0 {
                sums[k] += t.total;
            }
            cells.push(format!(
                "{:.1} | {:.1}",
                t.total * 1e3,
                (t.fill + t.cube_maps) * 1e3
            ));
            retraced = t.stats.bits_retraced;
            films.push(film);
        }
        println!(
            "| {f} | {} | {retraced} | {} |",
            cells.join(" | "),
            if films[1] == films[2] {
                "yes"
            } else {
                "**NO**"
            }
        );
    }
    if frames > 1 {
        let n = (frames - 1) as f64;
        let means: Vec<String> = kinds
            .iter()
            .zip(&sums)
            .map(|((k, _, _), s)| format!("{k} {:.1} ms", s / n * 1e3))
            .collect();
        println!("\nframes 1..{}: {}", frames - 1, means.join(", "));
    }
}
