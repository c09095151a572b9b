//! `lightmesh-bench`: benchmarks that print tables.
//!
//! ```text
//! cargo run --release -p lightmesh-bench --features embree -- trace --threads 2
//! cargo run --release -p lightmesh-bench -- segments
//! cargo run --release -p lightmesh-bench -- methods --scenes many,street
//! cargo run --release -p lightmesh-bench -- gpu
//! ```
//!
//! `trace` sends the same rays through lightmesh's BVH and (with the `embree`
//! feature) through Embree 3, and prints Mrays/s side by side. `segments`
//! measures criterion (*) of the paper: the cost of an occlusion test against
//! the segment's length. `methods` renders each scene with RRTA, LMM and LMM1
//! in turn on the same BVH and prints times, ratios, the light mesh's
//! statistics and where LMM's time goes. `gpu` renders LMM1 (the mesh
//! refilled every frame) and RRTA (rays through the BVH) on the GPU
//! (`lightmesh-gpu`) and prints each phase's time, frames per second and
//! RRTA's rays per second.

#[cfg(feature = "embree")]
mod embree;
mod gpu;
mod view;
mod workload;

use std::time::Instant;

use clap::{Parser, Subcommand};
use lightmesh_core::prelude::*;
use rayon::prelude::*;
use workload::{RaySet, Rng, Workload, camera_workload, random_workload};

#[derive(Parser)]
#[command(
    name = "lightmesh-bench",
    about = "lightmesh ray-throughput benchmarks"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Closest-hit and occlusion throughput on random triangles, the built-in scenes and `street`.
    Trace {
        /// Worker threads for tracing.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Timed repetitions (each contender in turn); the fastest of each is reported.
        #[arg(long, default_value_t = 5)]
        repeat: usize,
        /// Only the workloads whose name contains this.
        #[arg(long)]
        only: Option<String>,
        /// Rays per random workload.
        #[arg(long, default_value_t = 1_000_000)]
        rays: usize,
        /// Triangle counts of the random workloads, comma-separated (5000 fits
        /// in a core's caches, 100000 does not).
        #[arg(long, value_delimiter = ',', default_value = "100000")]
        random_tris: Vec<usize>,
    },
    /// Occlusion cost against segment length, 1% to 100% of the scene diagonal (criterion *).
    Segments {
        /// Built-in scene to measure, or `sparse` (100k tiny random triangles).
        #[arg(long, default_value = "street")]
        scene: String,
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Segments per length.
        #[arg(long, default_value_t = 400_000)]
        segments: usize,
    },
    /// Whole renders with RRTA, LMM1 and LMM side by side, default mesh parameters.
    Methods {
        /// Built-in scenes, comma-separated; `street:N` is the street with N lamps.
        #[arg(long, default_value = "many,street,street:256")]
        scenes: String,
        #[arg(long, default_value_t = 1920)]
        width: u32,
        #[arg(long, default_value_t = 1080)]
        height: u32,
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Repetitions (methods interleaved); the fastest of each is reported.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// The paper's mesh (`--mesh-adaptive off`) instead of the adaptive one.
        #[arg(long)]
        paper_mesh: bool,
    },
    /// Animation: frames with the light mesh carried over against frames from scratch, side by side.
    Animate {
        /// A built-in animated scene.
        #[arg(long, default_value = "street")]
        scene: String,
        #[arg(long, default_value_t = 1280)]
        width: u32,
        #[arg(long, default_value_t = 720)]
        height: u32,
        /// Frames rendered from the start of the animation.
        #[arg(long, default_value_t = 8)]
        frames: u32,
        #[arg(long, default_value = "lmm")]
        method: Method,
        #[arg(long, default_value_t = 2)]
        threads: usize,
    },
    /// The window's CPU path (`lightmesh view`): seconds from an edit to its first coarse
    /// image and to the full resolution, the light mesh kept, carried or built again.
    View {
        /// Built-in scenes, comma-separated.
        #[arg(long, default_value = "base,many")]
        scenes: String,
        #[arg(long, default_value_t = 960)]
        width: u32,
        #[arg(long, default_value_t = 540)]
        height: u32,
        #[arg(long, default_value = "lmm1")]
        method: Method,
        /// Worker threads (the window leaves one core of the machine to itself).
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Runs per edit; the fastest is printed.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
    },
    /// A built-in animation's frames on the GPU with masks by rays: the light
    /// mesh kept from frame to frame against one filled from scratch, side
    /// by side in one run (and whether their pixels are the same).
    GpuAnimate {
        /// A built-in animated scene.
        #[arg(long, default_value = "street")]
        scene: String,
        #[arg(long, default_value_t = 640)]
        width: u32,
        #[arg(long, default_value_t = 480)]
        height: u32,
        /// Frames rendered from the start of the animation.
        #[arg(long, default_value_t = 8)]
        frames: u32,
        /// lmm1-rays or lmm-rays.
        #[arg(long, default_value = "lmm1-rays")]
        method: String,
    },
    /// A light dragged on the GPU: depth-map masks, masks by rays refilled, and masks by
    /// rays kept from frame to frame (the dragged light's bits retraced), side by side.
    GpuDrag {
        /// A built-in scene (`street` gets that many street lamps, others a ring).
        #[arg(long, default_value = "many")]
        scene: String,
        #[arg(long, default_value_t = 32)]
        lights: usize,
        #[arg(long, default_value_t = 1920)]
        width: u32,
        #[arg(long, default_value_t = 1080)]
        height: u32,
        #[arg(long, default_value_t = 6)]
        frames: u32,
    },
    /// LMM1 on the GPU: per-phase times and frames per second, the mesh refilled every frame.
    Gpu {
        /// Built-in scenes, comma-separated.
        #[arg(long, default_value = "base,many,street")]
        scenes: String,
        /// Methods, comma-separated: lmm1 (depth maps fill the light mesh), lmm1-rays
        /// (the masks by shadow segments through the BVH), lmm and lmm-rays (the same
        /// with step 3), rrta (rays through the BVH;
        /// its Mrays/s counts the rays the CPU's RRTA traces for the same image, over
        /// the GPU time).
        #[arg(long, default_value = "lmm1,lmm1-rays,rrta")]
        methods: String,
        /// Light counts: `street` gets that many street lamps, other scenes a ring of lights.
        #[arg(long, default_value = "1,8,32,128")]
        lights: String,
        /// Image sizes, comma-separated WIDTHxHEIGHT.
        #[arg(long, default_value = "1280x720,1920x1080")]
        sizes: String,
        /// Cube-map face resolution.
        #[arg(long, default_value_t = 1024)]
        cube: u32,
        /// Timed frames per configuration (after one warm-up frame).
        #[arg(long, default_value_t = 5)]
        frames: u32,
    },
}

fn main() {
    let cli = Cli::parse();
    match cli.command {
        Cmd::Methods {
            scenes,
            width,
            height,
            threads,
            repeat,
            paper_mesh,
        } => methods(&scenes, width, height, threads, repeat, paper_mesh),
        Cmd::Trace {
            threads,
            repeat,
            only,
            rays,
            random_tris,
        } => trace(threads, repeat, only.as_deref(), rays, &random_tris),
        Cmd::Segments {
            scene,
            threads,
            segments,
        } => segment_lengths(&scene, threads, segments),
        Cmd::Animate {
            scene,
            width,
            height,
            frames,
            method,
            threads,
        } => animate(&scene, width, height, frames, method, threads),
        Cmd::Gpu {
            scenes,
            methods,
            lights,
            sizes,
            cube,
            frames,
        } => gpu::run(&scenes, &methods, &lights, &sizes, cube, frames),
        Cmd::GpuDrag {
            scene,
            lights,
            width,
            height,
            frames,
        } => gpu::drag(&scene, lights, width, height, frames),
        Cmd::GpuAnimate {
            scene,
            width,
            height,
            frames,
            method,
        } => gpu::animate(&scene, width, height, frames, &method),
        Cmd::View {
            scenes,
            width,
            height,
            method,
            threads,
            repeat,
        } => view::run(&scenes, width, height, method, threads, repeat),
    }
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

/// Fastest of `repeat` runs of `f` over all rays: (seconds, hit count).
fn time_rays(
    pool: &rayon::ThreadPool,
    rays: &RaySet,
    repeat: usize,
    f: &(dyn Fn(&Ray, f32) -> bool + Sync),
) -> (f64, u64) {
    let mut best = f64::INFINITY;
    let mut hits = 0;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        hits = pool.install(|| {
            rays.rays
                .par_chunks(256)
                .map(|c| c.iter().filter(|(r, t)| f(r, *t)).count() as u64)
                .sum()
        });
        best = best.min(t.elapsed().as_secs_f64());
    }
    (best, hits)
}

fn workloads(
    only: Option<&str>,
    rays: usize,
    random_tris: &[usize],
) -> Vec<(Workload, SceneAccel, f64)> {
    let wanted = |name: &str| only.is_none_or(|o| name.contains(o));
    let mut out = Vec::new();
    for &n in random_tris {
        if !wanted(&workload::random_name(n)) {
            continue;
        }
        let w = random_workload(n, rays);
        let t = Instant::now();
        let accel = SceneAccel::build(&w.scene);
        out.push((w, accel, t.elapsed().as_secs_f64()));
    }
    for name in [
        "base",
        "many",
        "leaves",
        "street",
        "street flattened",
        "street static",
    ] {
        if !wanted(name) {
            continue;
        }
        let scene = match name {
            "street flattened" => {
                workload::flattened(&lightmesh_scene::builtin("street").expect("street"))
            }
            // Static objects (identity transforms) merged into one, the rest instanced.
            "street static" => workload::flattened_where(
                &lightmesh_scene::builtin("street").expect("street"),
                |o| o.world_from_object == Affine3A::IDENTITY,
            ),
            _ => lightmesh_scene::builtin(name).expect("built-in scene"),
        };
        let t = Instant::now();
        let accel = SceneAccel::build(&scene);
        let build = t.elapsed().as_secs_f64();
        let w = camera_workload(name, scene, &accel, 8);
        out.push((w, accel, build));
    }
    out
}

fn trace(threads: usize, repeat: usize, only: Option<&str>, rays: usize, random_tris: &[usize]) {
    let pool = pool(threads);
    println!("threads: {threads}, best of {repeat} runs; Mrays/s = rays / wall-clock seconds");
    println!(
        "(range: the lowest and highest ours / em-flat ratio of single repetitions, \
         both timed back to back: how far this machine's noise moves the ratio)"
    );
    println!(
        "{:<18} {:>9} {:>7} {:>9} {:>8} {:>8} {:>6} {:>8} {:>6} {:>8} {:>10}",
        "workload",
        "tris",
        "query",
        "rays",
        "ours",
        "em-flat",
        "ratio",
        "em-2lvl",
        "ratio",
        "agree",
        "range"
    );
    for (w, accel, _build) in workloads(only, rays, random_tris) {
        #[cfg(feature = "embree")]
        let em = embree::Embree::build(&w.scene);
        #[cfg(feature = "embree")]
        let em2 = embree::Embree::build_instanced(&w.scene);
        let tris = w.scene.triangle_count();
        for (query, set) in [("closest", &w.closest), ("occlude", &w.occlusion)] {
            let closest = query == "closest";
            // The contenders, timed in turn within each repetition so that
            // machine noise reaches all of them alike.
            type Tracer<'a> = Box<dyn Fn(&Ray, f32) -> bool + Sync + 'a>;
            let mut tracers: Vec<Tracer> = Vec::new();
            if closest {
                tracers.push(Box::new(|r: &Ray, t| accel.intersect(r, t).is_some()));
            } else {
                tracers.push(Box::new(|r: &Ray, t| accel.occluded(r, t)));
            }
            #[cfg(feature = "embree")]
            for e in [&em, &em2] {
                if closest {
                    tracers.push(Box::new(move |r: &Ray, t| e.intersect(r, t).is_some()));
                } else {
                    tracers.push(Box::new(move |r: &Ray, t| e.occluded(r, t)));
                }
            }
            let mut best = vec![f64::INFINITY; tracers.len()];
            let mut hits = vec![0u64; tracers.len()];
            let (mut lo, mut hi) = (f64::INFINITY, 0f64);
            for _ in 0..repeat.max(1) {
                let mut times = vec![0.0; tracers.len()];
                for (k, f) in tracers.iter().enumerate() {
                    let (t, h) = time_rays(&pool, set, 1, f.as_ref());
                    best[k] = best[k].min(t);
                    hits[k] = h;
                    times[k] = t;
                }
                if let [ours, flat, ..] = times[..] {
                    lo = lo.min(flat / ours);
                    hi = hi.max(flat / ours);
                }
            }
            let n = set.rays.len() as f64;
            let mrays: Vec<f64> = best.iter().map(|t| n / t / 1e6).collect();
            let mut cols = vec!["-".to_string(); 6];
            if mrays.len() == 3 {
                cols[0] = format!("{:.2}", mrays[1]);
                cols[1] = format!("{:.2}x", mrays[0] / mrays[1]);
                cols[2] = format!("{:.2}", mrays[2]);
                cols[3] = format!("{:.2}x", mrays[0] / mrays[2]);
                let disagree = hits[1..]
                    .iter()
                    .map(|&h| (h as f64 - hits[0] as f64).abs())
                    .fold(0.0, f64::max);
                cols[4] = format!("{:.3}%", 100.0 * (1.0 - disagree / n));
                cols[5] = format!("{lo:.2}-{hi:.2}");
            }
            println!(
                "{:<18} {:>9} {:>7} {:>9} {:>8.2} {:>8} {:>6} {:>8} {:>6} {:>8} {:>10}",
                w.name,
                tris,
                query,
                set.rays.len(),
                mrays[0],
                cols[0],
                cols[1],
                cols[2],
                cols[3],
                cols[4],
                cols[5]
            );
        }
    }
    #[cfg(not(feature = "embree"))]
    println!(
        "(built without the `embree` feature: add `--features embree` for the Embree columns)"
    );
}

/// Criterion (*): segments from surface points seen by the camera, in random
/// directions above the surface, of lengths from 1% to 100% of the scene diagonal.
/// A ray and its `t_max`.
type Segment = (Ray, f32);

fn segment_lengths(name: &str, threads: usize, count: usize) {
    let pool = pool(threads);
    let sparse = name == "sparse";
    let scene = if sparse {
        // 100k triangles of 2 mm in a unit cube: uniform density and a mean free
        // path of several metres, so segments are mostly clear at every length.
        workload::random_triangles(100_000, 0.002, 5)
    } else {
        lightmesh_scene::builtin(name).expect("a built-in scene or `sparse`")
    };
    let accel = pool.install(|| SceneAccel::build(&scene));
    let diag = accel.bounds().diagonal();
    // Segment end points: random points in the cube (sparse), or surface points
    // seen by the camera (built-in scenes).
    let starts: Vec<(Vec3, Vec3)> = if sparse {
        let mut rng = Rng::new(9);
        (0..4096).map(|_| (rng.vec3(), Vec3::Y)).collect()
    } else {
        let w = camera_workload(name, scene, &accel, 1);
        w.occlusion
            .rays
            .iter()
            .map(|(r, t)| (r.o, (r.at(*t) - r.o).normalize()))
            .collect()
    };
    println!(
        "scene {name}: diagonal {diag:.1} m, {} threads, {count} segments per length",
        threads
    );
    println!(
        "{:>8} {:>10} {:>10} {:>13} {:>13} {:>13}",
        "length", "metres", "occluded", "ns/seg (all)", "ns/seg clear", "ns/seg occl."
    );
    let mut rng = Rng::new(3);
    for frac in [0.01f32, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0] {
        let len = frac * diag;
        // From one surface point seen by the camera towards another at least
        // `len` away, cut to `len`: segments that run through the scene rather
        // than leave it at once.
        let mut all: Vec<(Ray, f32)> = Vec::with_capacity(count);
        let mut tries = 0usize;
        while all.len() < count && tries < count * 64 {
            tries += 1;
            let (p, _) = starts[(rng.next_u64() % starts.len() as u64) as usize];
            let (q, _) = starts[(rng.next_u64() % starts.len() as u64) as usize];
            let d = q - p;
            if d.length() >= len {
                all.push((Ray::new(p, d.normalize()), len));
            }
        }
        if all.len() < count / 10 {
            println!(
                "{:>7.0}% {:>10.2}  (too few point pairs this far apart)",
                frac * 100.0,
                len
            );
            continue;
        }
        // Split by outcome: a clear segment is traversed over its whole length,
        // which is where criterion (*) shows.
        let (occluded, clear): (Vec<Segment>, Vec<Segment>) =
            all.iter().partition(|(r, t)| accel.occluded(r, *t));
        let time = |rays: Vec<(Ray, f32)>| {
            if rays.is_empty() {
                return f64::NAN;
            }
            let n = rays.len();
            let (t, _) = time_rays(&pool, &RaySet { rays }, 3, &|r, t| accel.occluded(r, t));
            t * 1e9 * threads as f64 / n as f64
        };
        let share = occluded.len() as f64 * 100.0 / all.len() as f64;
        println!(
            "{:>7.0}% {:>10.2} {:>9.1}% {:>13.1} {:>13.1} {:>13.1}",
            frac * 100.0,
            len,
            share,
            time(all),
            time(clear),
            time(occluded),
        );
    }
}

fn bench_scene(name: &str) -> Scene {
    match name.strip_prefix("street:") {
        Some(n) => lightmesh_scene::street(n.parse().expect("street:N takes a lamp count")),
        None => {
            lightmesh_scene::builtin(name).unwrap_or_else(|| panic!("no built-in scene {name}"))
        }
    }
}

/// One timed render: (seconds, counts, statistics).
fn timed_render(
    pool: &rayon::ThreadPool,
    scene: &Scene,
    accel: &SceneAccel,
    settings: &RenderSettings,
    paper_mesh: bool,
) -> (f64, RayCounts, LmmStats) {
    pool.install(|| {
        let t = Instant::now();
        let mesh = settings
            .method
            .uses_mesh()
            .then(|| bench_mesh(scene, paper_mesh));
        let options = RenderOptions::with_mesh(mesh.as_ref());
        let out = render_with(scene, accel, settings, options).expect("valid render");
        (t.elapsed().as_secs_f64(), out.rays, out.lmm)
    })
}

/// The scene's default mesh, or the paper's.
fn bench_mesh(scene: &Scene, paper: bool) -> LightMesh {
    if paper {
        LightMesh::paper_for_scene(scene).expect("valid mesh")
    } else {
        LightMesh::for_scene(scene).expect("valid mesh")
    }
}

fn methods(scenes: &str, width: u32, height: u32, threads: usize, repeat: usize, paper: bool) {
    let pool = pool(threads);
    let mesh = if paper { "the paper's" } else { "the adaptive" };
    println!(
        "Whole renders at {width}x{height}, {threads} threads, fastest of {repeat} (methods interleaved); \
         {mesh} light mesh, default parameters; time includes filling the mesh.\n"
    );
    println!(
        "| scene | lights | method | time s | vs RRTA | segments to lights | step-3 segments | Npix | N_LM | N_LM/Npix | bytes/point | h | kI |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut phases = Vec::new();
    for name in scenes.split(',') {
        let mut scene = bench_scene(name);
        scene.camera.width = width;
        scene.camera.height = height;
        let accel = pool.install(|| SceneAccel::build(&scene));
        let mut best = [f64::INFINITY; 3];
        let mut stats = [(RayCounts::default(), LmmStats::default()); 3];
        for _ in 0..repeat {
            for (k, method) in Method::ALL.into_iter().enumerate() {
                let settings = RenderSettings::new(method, 1);
                let (t, c, s) = timed_render(&pool, &scene, &accel, &settings, paper);
                if t < best[k] {
                    best[k] = t;
                    stats[k] = (c, s);
                }
            }
        }
        let params = bench_mesh(&scene, paper).outer();
        for (k, method) in Method::ALL.into_iter().enumerate() {
            let (c, s) = &stats[k];
            let mesh_cols = if method.uses_mesh() {
                let p = params.expect("a mesh level");
                format!(
                    "{} | {} | {:.3} | {:.1} | {:.3} | {} |",
                    s.shading_points,
                    s.mesh.computed,
                    s.mesh.computed as f64 / s.shading_points.max(1) as f64,
                    s.mesh.bytes as f64 / s.mesh.computed.max(1) as f64,
                    p.step,
                    p.k
                )
            } else {
                format!("{} | | | | | |", c.shading_points)
            };
            println!(
                "| {name} | {} | {method} | {:.3} | {:.2}x | {} | {} | {mesh_cols}",
                scene.lights.len(),
                best[k],
                best[0] / best[k],
                c.to_lights(),
                c.visibility,
            );
            if method.uses_mesh() {
                phases.push((name.to_string(), method, best[k], s.time));
            }
        }
    }
    println!(
        "\nWhere LMM's time goes (CPU seconds summed over threads; masks timed exactly, the rest on every 16th shading point; \
         'other' is camera and mirror rays, shading points outside the mesh, building the mesh and scheduling; \
         formula (1) at points left without light points counts in 'lookups + formula'):\n"
    );
    println!(
        "| scene | method | masks | gather (steps 1-2) | step 3 | lookups + formula (2) | other |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (name, method, wall, t) in phases {
        let cpu = wall * threads as f64;
        let other = cpu - t.masks - t.gather - t.visibility - t.shading;
        println!(
            "| {name} | {method} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
            t.masks, t.gather, t.visibility, t.shading, other
        );
    }
}

/// CPU seconds this process has used so far, all threads together (user
/// and system time from `/proc/self/stat`, in its 1/100 s ticks); `None`
/// where there is no such file. On a machine shared with other work, a
/// frame's CPU seconds vary far less than its wall-clock seconds.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The fields after the command name (in parentheses, maybe with
    // spaces): the state is field 3, utime and stime fields 14 and 15.
    let rest: Vec<&str> = stat[stat.rfind(')')? + 1..].split_whitespace().collect();
    let ticks = |field: usize| rest.get(field - 3)?.parse::<f64>().ok();
    Some((ticks(14)? + ticks(15)?) / 100.0)
}

/// Renders `frames` frames of `name`'s animation, with only the camera
/// moving and with everything moving, each with the light mesh carried over
/// and from scratch, interleaved frame by frame in one run.
fn animate(name: &str, width: u32, height: u32, frames: u32, method: Method, threads: usize) {
    use lightmesh_core::animation::{Sequence, Target};
    let pool = pool(threads);
    let mut base = bench_scene(name);
    base.camera.width = width;
    base.camera.height = height;
    let full = lightmesh_scene::animations::builtin_animation(name, &base)
        .unwrap_or_else(|| panic!("{name} has no built-in animation"));
    let mut camera_only = full.clone();
    camera_only.tracks.retain(|t| {
        matches!(
            t.target,
            Target::CameraPosition | Target::CameraLookAt | Target::CameraHfov
        )
    });
    let frames = frames.clamp(2, full.frames());
    let settings = RenderSettings::new(method, 1);
    println!(
        "{name} animated, {width}x{height}, {method}, {threads} threads, frames 0..{}; \
         reused = one mesh carried across frames, scratch = a fresh mesh each frame \
         (same structure, same frames, interleaved); s = wall-clock seconds of the mesh update \
         and the render, CPU s = the same in CPU seconds over all threads.\n",
        frames - 1
    );
    println!(
        "| animation | frame | reused s | scratch s | scratch / reused | reused CPU s | scratch CPU s | CPU scratch / reused | masks reused | masks retraced (share) | bits retraced (share) | dropped (share) | traced | mesh update s | top level s | same pixels |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut split = Vec::new();
    for (label, animation) in [("camera only", &camera_only), ("everything", &full)] {
        let mut reused = Sequence::new(&base, animation, settings.clone(), false).expect("valid");
        let mut scratch = Sequence::new(&base, animation, settings.clone(), true).expect("valid");
        let (mut first, mut sum_r, mut sum_s) = (0.0, 0.0, 0.0);
        let (mut cpu_r, mut cpu_s) = (0.0, 0.0);
        let mut phases = [[0.0f64; 5]; 2];
        for f in 0..frames {
            let rows = std::sync::atomic::AtomicUsize::new(0);
            let c0 = cpu_seconds();
            let (film_r, r) = pool.install(|| reused.render(f, &rows)).expect("renders");
            let c1 = cpu_seconds();
            let (film_s, s) = pool.install(|| scratch.render(f, &rows)).expect("renders");
            let c2 = cpu_seconds();
            // Reuse must not change a pixel: the two films, bit for bit.
            let bits = |film: &lightmesh_core::film::Film| {
                film.pixels
                    .iter()
                    .map(|p| p.to_array().map(f32::to_bits))
                    .collect::<Vec<_>>()
            };
            let same = if bits(&film_r) == bits(&film_s) {
                "yes"
            } else {
                "**NO**"
            };
            let (cr, cs) = match (c0, c1, c2) {
                (Some(a), Some(b), Some(c)) => (b - a, c - b),
                _ => (f64::NAN, f64::NAN),
            };
            let (tr, ts) = (
                r.render_seconds + r.mesh_update_seconds,
                s.render_seconds + s.mesh_update_seconds,
            );
            if f == 0 {
                first = tr;
            } else {
                sum_r += tr;
                sum_s += ts;
                cpu_r += cr;
                cpu_s += cs;
                for (sum, st) in phases.iter_mut().zip([&r, &s]) {
                    let t = st.lmm_cpu;
                    let update = st.mesh_update_seconds * threads as f64;
                    for (x, v) in
                        sum.iter_mut()
                            .zip([t.masks, t.gather, t.visibility, t.shading, update])
                    {
                        *x += v;
                    }
                }
            }
            println!(
                "| {label} | {f} | {tr:.3} | {ts:.3} | {:.2}x | {cr:.2} | {cs:.2} | {:.2}x | {} | {} ({:.2}%) | {} ({:.3}%) | {} ({:.2}%) | {} | {:.4} | {:.4} | {same} |",
                ts / tr,
                cs / cr,
                r.masks_reused,
                r.masks_retraced,
                100.0 * r.retraced_share,
                r.bits_retraced,
                100.0 * r.bits_retraced_share,
                r.masks_invalidated,
                100.0 * r.invalidated_share,
                r.masks_computed,
                r.mesh_update_seconds,
                r.accel_seconds
            );
        }
        let n = (frames - 1) as f64;
        println!(
            "| **{label}** | 1..{} mean | {:.3} | {:.3} | **{:.2}x** vs scratch, **{:.2}x** vs frame 0 ({first:.3} s) | {:.2} | {:.2} | **{:.2}x** | | | | | | | | |",
            frames - 1,
            sum_r / n,
            sum_s / n,
            sum_s / sum_r,
            first / (sum_r / n),
            cpu_r / n,
            cpu_s / n,
            cpu_s / cpu_r,
        );
        split.push((label, phases.map(|p| p.map(|x| x / n))));
    }
    println!(
        "\nWhere a frame's thread-seconds go, frames 1..{} mean (LMM's phases, summed over threads: \
         masks timed exactly, the rest on every 16th shading point; mesh update = its wall-clock \
         seconds times the threads). Each is the wall-clock time of the phase inside its thread, so \
         on a machine shared with other work they count time spent waiting for a core: compare \
         shares, not sums.\n",
        frames - 1
    );
    println!(
        "| animation | mesh | masks | gather (steps 1-2) | step 3 | lookups + formula (2) | mesh update |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (label, phases) in split {
        for (mesh, p) in ["reused", "scratch"].iter().zip(phases) {
            println!(
                "| {label} | {mesh} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
                p[0], p[1], p[2], p[3], p[4]
            );
        }
    }
}
