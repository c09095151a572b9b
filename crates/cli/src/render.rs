//! `lightmesh render`: one image of a scene, on the CPU (every method) or
//! the GPU (LMM1), and its statistics (`--stats`, the summary).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use lightmesh_core::animation::Sequence;
use lightmesh_core::error::ValidationError;
use lightmesh_core::integrator::Region;
use lightmesh_core::lightmesh::Lattice;
use lightmesh_core::prelude::*;
use serde::Serialize;

use crate::args::{DevelopArgs, GpuArgs, LoadArgs, ShadeArgs, thread_pool};
use crate::terminal::{count, print_notes, printable};
use crate::{CliError, input, output};

#[derive(Args)]
pub(crate) struct RenderArgs {
    /// A scene file (.toml native format, .json reference layout, .gltf/.glb glTF 2.0,
    /// .obj Wavefront) or the name of a built-in scene.
    #[arg(default_value = "base")]
    pub(crate) scene: String,
    #[command(flatten)]
    pub(crate) load: LoadArgs,
    /// Output image: .png (8-bit sRGB) or .exr (linear float). Written atomically.
    #[arg(short, long, default_value = "lightmesh.png")]
    pub(crate) output: PathBuf,
    #[command(flatten)]
    pub(crate) shade: ShadeArgs,
    #[command(flatten)]
    pub(crate) develop: DevelopArgs,
    #[command(flatten)]
    pub(crate) gpu: GpuArgs,
    /// Worker threads (default: all cores). The image is the same for any count.
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    /// Write timings and ray counts as JSON to this file.
    #[arg(long)]
    pub(crate) stats: Option<PathBuf>,
    /// For an animated scene: render frame N (at N / fps seconds, as `animate` numbers
    /// frames; Blender's frame N for a clip Blender exported), as Blender's `-f N` does.
    #[arg(long, value_name = "N")]
    pub(crate) frame: Option<u32>,
    /// Render only the pixels x0..x1, y0..y1 of the image (as POV-Ray and Blender can):
    /// the output is that region, each pixel as in the whole render.
    #[arg(long, value_name = "X0,Y0,X1,Y1")]
    pub(crate) crop: Option<String>,
    /// EXR only: also write the first surface's albedo (albedo.R/G/B), shading normal
    /// (N.X/Y/Z, world space) and distance along the camera ray (Z) per pixel, for
    /// compositing and denoisers.
    #[arg(long)]
    pub(crate) layers: bool,
    /// With --frame: the animation's frame rate (default: the scene's; 24 for glTF).
    #[arg(long, requires = "frame")]
    pub(crate) fps: Option<f32>,
    /// Print nothing but warnings and errors.
    #[arg(short, long)]
    pub(crate) quiet: bool,
}

/// `render --device gpu`: LMM1 or RRTA through `lightmesh-gpu`.
pub(crate) fn render_gpu(
    args: &RenderArgs,
    scene: &Scene,
    settings: &RenderSettings,
    t_start: Instant,
) -> Result<(), CliError> {
    let mut renderer = args.gpu.renderer(scene, settings, &args.scene)?;
    let method = renderer.settings().method;
    let (mut film, t) = renderer
        .render(scene)
        .map_err(|e| CliError::Other(anyhow::anyhow!("{e}")))?;
    args.develop
        .write(&mut film, &args.output, scene.background)?;
    let info = renderer.adapter();
    if !args.quiet && renderer.adapter_is_cpu() {
        eprintln!(
            "note: {} is a CPU emulating Vulkan (Mesa's lavapipe): --device cpu renders far faster here",
            info.name
        );
    }
    if !args.quiet {
        eprintln!(
            "{}: {}x{} px, {} on {} ({:?}), {}",
            printable(&scene.name),
            scene.camera.width,
            scene.camera.height,
            settings.method,
            info.name,
            info.device_type,
            count(scene.lights.len(), "light")
        );
        if method.rays_only() {
            eprintln!(
                "gpu ({}): rays {:.4} s, readback {:.4} s; frame {:.4} s",
                t.source, t.shade, t.readback, t.total
            );
        } else {
            eprintln!(
                "gpu ({}): g-buffer {:.4} s, cube maps {:.4} s, fill {:.4} s, shade {:.4} s, readback {:.4} s; frame {:.4} s; {} light points in {} bricks, {} fallback points",
                t.source,
                t.gbuffer,
                t.cube_maps,
                t.fill,
                t.shade,
                t.readback,
                t.total,
                t.stats.light_points,
                t.stats.bricks,
                t.stats.fallback_points
            );
        }
        eprintln!(
            "total {:.3} s; wrote {}",
            t_start.elapsed().as_secs_f64(),
            args.output.display()
        );
    }
    if let Some(path) = &args.stats {
        let json = serde_json::json!({
            "scene": scene.name,
            "device": "gpu",
            "adapter": info.name,
            "method": settings.method.name(),
            "width": scene.camera.width,
            "height": scene.camera.height,
            "lights": scene.lights.len(),
            "timing_source": t.source.to_string(),
            "seconds": {
                "gbuffer": t.gbuffer, "cube_maps": t.cube_maps, "fill": t.fill,
                "shade": t.shade, "readback": t.readback, "frame": t.total,
            },
            "light_points": t.stats.light_points,
            "bricks": t.stats.bricks,
            "fallback_points": t.stats.fallback_points,
        });
        output::write_text(
            path,
            &(serde_json::to_string_pretty(&json).map_err(|e| CliError::Other(e.into()))? + "\n"),
        )?;
    }
    Ok(())
}

#[derive(Serialize)]
pub(crate) struct Stats {
    scene: String,
    method: &'static str,
    width: u32,
    height: u32,
    spp: u32,
    threads: usize,
    objects: usize,
    triangles: usize,
    lights: usize,
    time_s: PhaseTimes,
    rays: RayStats,
    #[serde(skip_serializing_if = "Option::is_none")]
    light_mesh: Option<MeshStats>,
    output: String,
}

/// The paper's statistics of a light mesh render.
#[derive(Serialize)]
pub(crate) struct MeshStats {
    /// Outer level: step h, kI and radius r; then the regions.
    levels: Vec<LevelStats>,
    /// Npix: shading points that used the mesh.
    shading_points: u64,
    /// N_LM: light points whose masks were computed.
    computed_points: u64,
    /// Shadow segments from light points to lights.
    mask_segments: u64,
    /// All shadow segments that end at a light: the masks' and the formula (1)
    /// fallback's (compare with RRTA's `rays.shadow`).
    segments_to_lights: u64,
    /// Masks stored: each distinct mask once per brick.
    stored_masks: u64,
    storage_bytes: u64,
    /// Of which the stored masks' words.
    mask_bytes: u64,
    /// Storage blocks: bricks of 4x4x4 light points, tree nodes above them,
    /// and palette blocks of bricks holding more than four distinct masks.
    bricks: u64,
    tree_nodes: u64,
    palette_blocks: u64,
    /// `null` where no light point was computed.
    bytes_per_computed_point: Option<f64>,
    mean_candidates_step1: f64,
    mean_candidates_step2: f64,
    /// n(kI): mean step-3 segment tests per shading point (0 for lmm1).
    mean_step3_tests: f64,
    mean_used: f64,
    fallback_share: f64,
    outside_points: u64,
    /// Share of the shading points (LMM1) whose candidates were those of the
    /// previous point lit through the same neighbourhood, so that their
    /// masks' groups for formula (2) were reused.
    reused_share: f64,
    /// Share of the shading points (LMM1) whose candidates were a few apart
    /// from that previous point's, so that its groups were updated.
    updated_share: f64,
    /// CPU seconds summed over threads; masks exact, the rest sampled.
    cpu_time_s: MeshTimes,
    /// The adaptive mesh's decisions (absent for the paper's mesh).
    #[serde(skip_serializing_if = "Option::is_none")]
    adaptive: Option<AdaptiveSummary>,
}

/// What the adaptive mesh did, per (shading point, light) pair.
#[derive(Serialize)]
pub(crate) struct AdaptiveSummary {
    /// Lattices per level (steps h, 2h, ...) and the kernel weights.
    lattices_per_level: usize,
    weights: String,
    /// Light points computed on each lattice of the pyramids (0 = finest).
    computed_by_lattice: Vec<u64>,
    /// Bytes of blocker distances stored with the masks.
    distance_bytes: u64,
    /// The decisions: see `lightmesh_core::integrator::AdaptiveStats`.
    decisions: lightmesh_core::integrator::AdaptiveStats,
    /// Mean penumbra radius of the pairs near a shadow edge.
    mean_penumbra_radius: f64,
}

#[derive(Serialize)]
pub(crate) struct LevelStats {
    name: String,
    step: f32,
    k: f32,
    radius: f32,
    dims: [u32; 3],
}

#[derive(Serialize)]
pub(crate) struct MeshTimes {
    gather: f64,
    step3: f64,
    masks: f64,
    shading: f64,
}

#[derive(Serialize)]
pub(crate) struct PhaseTimes {
    load: f64,
    build: f64,
    render: f64,
    write: f64,
    total: f64,
}

#[derive(Serialize)]
pub(crate) struct RayStats {
    camera: u64,
    shadow: u64,
    reflection: u64,
    total: u64,
    shading_points: u64,
    mask: u64,
    visibility: u64,
    rays_per_second: f64,
}

pub(crate) fn render(args: RenderArgs) -> Result<(), CliError> {
    let t_start = Instant::now();
    output::check_output_path(&args.output).map_err(input)?;
    args.develop.check()?;
    let layers = args.layers;
    if layers && output::Format::from_path(&args.output) != Some(output::Format::Exr) {
        return Err(input("--layers: write an .exr (PNG has no room for them)"));
    }
    if layers && args.gpu.on_gpu() {
        return Err(input("--layers: --device gpu writes colours only"));
    }
    if let Some(stats) = &args.stats {
        output::check_text_path(stats).map_err(|e| input(format!("--stats: {e}")))?;
    }
    let mut files = vec![
        ("the scene", Path::new(&args.scene), false),
        ("the output image (-o)", args.output.as_path(), true),
    ];
    files.extend(args.stats.as_deref().map(|s| ("--stats", s, true)));
    output::check_distinct(&files).map_err(input)?;
    // Temporaries of this output that killed renders left behind.
    output::remove_stale_partials_of(&args.output);
    let pool = thread_pool(args.threads)?;
    let threads = pool.current_num_threads();

    // Load.
    let loaded = args.load.load(&args.scene, args.quiet)?;
    let mut scene = loaded.scene;
    let frame = match args.frame {
        None => None,
        Some(f) => {
            let Some(mut animation) = loaded.animation else {
                return Err(input(format!(
                    "--frame {f}: {} has no animation",
                    args.scene
                )));
            };
            if let Some(fps) = args.fps {
                animation.fps = fps;
            }
            animation
                .validate(&scene)
                .map_err(|e| input(format!("{}: {e}", args.scene)))?;
            let n = animation.frames();
            if f >= n {
                return Err(input(format!(
                    "--frame {f} is past the end (the animation has frames 0..{})",
                    n - 1
                )));
            }
            Some((f, animation))
        }
    };
    let gpu = args.gpu.on_gpu();
    let (settings, notes) = args.shade.apply(&mut scene, &args.scene, gpu)?;
    // A frame is `animate`'s frame: the pose at its time on the lattice
    // every frame of the animation shares.
    if let Some((f, animation)) = &frame {
        let base = crate::animate::sequence_base(scene, gpu);
        let sequence = Sequence::new(&base, animation, settings.clone(), false)
            .map_err(|e| input(format!("{}: {e}", args.scene)))?;
        scene = sequence.scene(*f);
    }
    print_notes(&notes, args.quiet);
    args.gpu.warn_unused();
    // One rule for every format: an empty scene renders, with a warning.
    if scene.objects.is_empty() {
        eprintln!(
            "warning: {}: the scene is empty (no objects): the image is its background",
            args.scene
        );
    } else if scene.lights.is_empty() {
        eprintln!(
            "warning: {}: the scene has no lights: every object renders black",
            args.scene
        );
    }
    // The light mesh's settings, checked before any work (its masks are
    // filled while rendering); an error names the flag that set the value.
    let mesh_error = |e: ValidationError| match args.shade.mesh.flag_of(&e) {
        Some(f) => input(format!("{f}: {}: {}", args.scene, e.message)),
        None => input(format!("{}: {e}", args.scene)),
    };
    if gpu {
        Lattice::paper_for_scene(&scene).map_err(mesh_error)?;
    } else if settings.method.uses_mesh() {
        Lattice::for_scene_with(&scene, &scene.light_mesh).map_err(mesh_error)?;
    }
    let region = match &args.crop {
        None => Region {
            x0: 0,
            y0: 0,
            x1: scene.camera.width,
            y1: scene.camera.height,
        },
        Some(c) => parse_crop(c, scene.camera.width, scene.camera.height).map_err(input)?,
    };
    if args.crop.is_some() && gpu {
        return Err(input("--crop: --device gpu renders whole images only"));
    }
    let (width, height) = (region.x1 - region.x0, region.y1 - region.y0);
    let t_load = t_start.elapsed();
    if args.gpu.on_gpu() {
        return render_gpu(&args, &scene, &settings, t_start);
    }

    // Build the acceleration structure, and resolve the light mesh (its
    // masks are filled lazily while rendering).
    let t = Instant::now();
    let accel = pool.install(|| SceneAccel::build(&scene));
    let mesh = if settings.method.uses_mesh() {
        Some(LightMesh::for_scene(&scene).map_err(mesh_error)?)
    } else {
        None
    };
    let t_build = t.elapsed();

    // Render, with a progress bar once the render has taken a second.
    let t = Instant::now();
    let rows_done = AtomicUsize::new(0);
    let result = std::thread::scope(|s| {
        let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
        let (scene, accel, settings, rows_done, pool, mesh) =
            (&scene, &accel, &settings, &rows_done, &pool, mesh.as_ref());
        let job = s.spawn(move || {
            let r = pool.install(|| {
                let options = lightmesh_core::integrator::RenderOptions {
                    mesh,
                    progress: Some(rows_done),
                    region: Some(region),
                    aovs: layers,
                };
                lightmesh_core::integrator::render_with(scene, accel, settings, options)
                    .map(|out| (out.film, out.rays, out.lmm))
                    .map_err(|e| e.to_string())
            });
            let _ = done_tx.send(());
            r
        });
        let mut bar: Option<ProgressBar> = None;
        // Wake when the render ends (no polling delay for short renders) or
        // every 100 ms to move the bar.
        while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
            done_rx.recv_timeout(Duration::from_millis(100))
        {
            if args.quiet || t.elapsed() < Duration::from_secs(1) {
                continue;
            }
            let b = bar.get_or_insert_with(|| {
                let b = ProgressBar::new(height as u64);
                b.set_style(
                    ProgressStyle::with_template(
                        "{spinner} rendering [{bar:40}] {pos}/{len} rows, {eta} left",
                    )
                    .expect("valid template")
                    .progress_chars("=> "),
                );
                b
            });
            b.set_position(rows_done.load(Ordering::Relaxed) as u64);
        }
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        job.join().expect("render thread panicked")
    });
    let (mut film, counts, lmm) = result.map_err(input)?;
    let t_render = t.elapsed();

    // Write.
    let t = Instant::now();
    let overflowed = film.pixels.iter().filter(|p| !p.is_finite()).count();
    if overflowed > 0 {
        eprintln!(
            "warning: {overflowed} pixels overflowed 32-bit radiance (a light very close to a surface, or very bright)"
        );
    }
    args.develop
        .write(&mut film, &args.output, scene.background)?;
    let t_write = t.elapsed();
    let total = t_start.elapsed();

    let rays_per_second = counts.total() as f64 / t_render.as_secs_f64().max(1e-9);
    let stats = Stats {
        scene: scene.name.clone(),
        method: settings.method.name(),
        width,
        height,
        spp: args.shade.spp,
        threads,
        objects: scene.objects.len(),
        triangles: scene.triangle_count(),
        lights: scene.lights.len(),
        time_s: PhaseTimes {
            load: t_load.as_secs_f64(),
            build: t_build.as_secs_f64(),
            render: t_render.as_secs_f64(),
            write: t_write.as_secs_f64(),
            total: total.as_secs_f64(),
        },
        rays: RayStats {
            camera: counts.camera,
            shadow: counts.shadow,
            reflection: counts.reflection,
            total: counts.total(),
            shading_points: counts.shading_points,
            mask: counts.mask,
            visibility: counts.visibility,
            rays_per_second,
        },
        light_mesh: mesh.as_ref().map(|m| mesh_stats(m, &lmm, &counts)),
        output: args.output.display().to_string(),
    };
    if !args.quiet {
        print_summary(&stats);
    }
    if let Some(path) = &args.stats {
        let json = serde_json::to_string_pretty(&stats).map_err(|e| CliError::Other(e.into()))?;
        output::write_text(path, &json)?;
    }
    Ok(())
}

pub(crate) fn mesh_stats(mesh: &LightMesh, s: &LmmStats, counts: &RayCounts) -> MeshStats {
    // The outer level first (absent when the scene has no geometry), then
    // the regions.
    let levels: Vec<LevelStats> = mesh
        .outer_level()
        .into_iter()
        .chain(mesh.regions())
        .map(|l| LevelStats {
            name: l.name.clone(),
            step: l.params.step,
            k: l.params.k,
            radius: l.params.radius,
            dims: l.dims(),
        })
        .collect();
    MeshStats {
        levels,
        shading_points: s.shading_points,
        computed_points: s.mesh.computed,
        mask_segments: s.mesh.segments,
        segments_to_lights: counts.to_lights(),
        stored_masks: s.mesh.stored_masks,
        storage_bytes: s.mesh.bytes,
        mask_bytes: s.mesh.mask_bytes,
        bricks: s.mesh.bricks,
        tree_nodes: s.mesh.nodes,
        palette_blocks: s.mesh.blocks,
        bytes_per_computed_point: (s.mesh.computed > 0)
            .then(|| s.mesh.bytes as f64 / s.mesh.computed as f64),
        mean_candidates_step1: s.mean_step1(),
        mean_candidates_step2: s.mean_step2(),
        mean_step3_tests: s.mean_step3(),
        mean_used: s.mean_used(),
        fallback_share: s.fallback_share(),
        outside_points: s.outside,
        reused_share: s.reused as f64 / s.shading_points.max(1) as f64,
        updated_share: s.updated as f64 / s.shading_points.max(1) as f64,
        cpu_time_s: MeshTimes {
            gather: s.time.gather,
            step3: s.time.visibility,
            masks: s.time.masks,
            shading: s.time.shading,
        },
        adaptive: mesh.is_adaptive().then(|| {
            let depth = mesh.levels().first().map_or(1, |l| mesh.pyramid(l).len());
            let mut by = vec![0u64; depth];
            let lattice_of: Vec<usize> = {
                let mut v = vec![0; mesh.lattices().len()];
                for l in mesh.levels() {
                    for (j, &li) in mesh.pyramid(l).iter().enumerate() {
                        v[li] = j;
                    }
                }
                v
            };
            for (li, _, _) in mesh.computed_points() {
                let j = lattice_of[li];
                if j >= by.len() {
                    by.resize(j + 1, 0);
                }
                by[j] += 1;
            }
            AdaptiveSummary {
                lattices_per_level: depth,
                weights: mesh.weights().to_string(),
                computed_by_lattice: by,
                distance_bytes: s.mesh.distance_bytes,
                decisions: s.adaptive,
                mean_penumbra_radius: s.adaptive.mean_radius(),
            }
        }),
    }
}

pub(crate) fn print_summary(s: &Stats) {
    let t = &s.time_s;
    let r = &s.rays;
    eprintln!(
        "{}: {}x{} px, {} spp, {}, {}, {}, {}",
        printable(&s.scene),
        s.width,
        s.height,
        s.spp,
        count(s.objects, "object"),
        count(s.triangles, "triangle"),
        count(s.lights, "light"),
        count(s.threads, "thread")
    );
    eprintln!(
        "time: load {:.3} s, build {:.3} s, render {:.3} s, write {:.3} s, total {:.3} s",
        t.load, t.build, t.render, t.write, t.total
    );
    eprintln!(
        "rays: {} camera, {} shadow, {} reflection, {} mask, {} step-3, {} total, {:.2} Mrays/s",
        r.camera,
        r.shadow,
        r.reflection,
        r.mask,
        r.visibility,
        r.total,
        r.rays_per_second / 1e6
    );
    if let Some(m) = &s.light_mesh {
        let regions = m.levels.iter().filter(|l| l.name != "outer").count();
        let outer = match m.levels.iter().find(|l| l.name == "outer") {
            Some(o) => format!("h {:.4}, kI {}, r {:.4}", o.step, o.k, o.radius),
            None => "no geometry".into(),
        };
        eprintln!(
            "light mesh ({}): {outer}, {} region(s); Npix {}, N_LM {} ({:.1}% of Npix), {} masks stored, {} bytes ({} per point)",
            s.method,
            regions,
            m.shading_points,
            m.computed_points,
            100.0 * m.computed_points as f64 / m.shading_points.max(1) as f64,
            m.stored_masks,
            m.storage_bytes,
            m.bytes_per_computed_point
                .map_or("n/a".into(), |b| format!("{b:.2}"))
        );
        eprintln!(
            "  shadow segments to lights: {} ({} from light points, {} from fallback points)",
            m.segments_to_lights,
            m.mask_segments,
            m.segments_to_lights - m.mask_segments
        );
        eprintln!(
            "  candidates per point: {:.2} after step 1, {:.2} after step 2, {:.2} step-3 tests, {:.2} used; {:.3}% fell back to formula (1); {:.1}% reused the last point's groups, {:.1}% updated them",
            m.mean_candidates_step1,
            m.mean_candidates_step2,
            m.mean_step3_tests,
            m.mean_used,
            100.0 * m.fallback_share,
            100.0 * m.reused_share,
            100.0 * m.updated_share
        );
        let c = &m.cpu_time_s;
        eprintln!(
            "  cpu time: masks {:.3} s, gather {:.3} s, step 3 {:.3} s, shading {:.3} s (summed over threads; all but masks sampled)",
            c.masks, c.gather, c.step3, c.shading
        );
        if let Some(a) = &m.adaptive {
            let d = &a.decisions;
            let pairs = (d.hard + d.agreed + d.near_geometry + d.partial).max(1) as f64;
            let pct = |x: u64| 100.0 * x as f64 / pairs;
            let kernels: Vec<String> = d.kernels[..a.lattices_per_level]
                .iter()
                .map(|k| k.to_string())
                .collect();
            let points: Vec<String> = a
                .computed_by_lattice
                .iter()
                .map(|k| k.to_string())
                .collect();
            eprintln!(
                "  adaptive: {} lattice(s) per level, {} weights; light points by lattice [{}], {} bytes of blocker distances",
                a.lattices_per_level,
                a.weights,
                points.join(", "),
                a.distance_bytes
            );
            eprintln!(
                "  (point, light) pairs: {:.1}% agreed, {:.1}% hard (formula 1), {:.1}% traced near geometry (step 3), {:.1}% near an edge (mean penumbra radius {:.4}); of these: {} unblocked, {} blockers out of the cone, {} narrow and decided by the finest lattice, {} narrow and traced ({} segments), kernels by lattice [{}] ({} empty); {} estimates from every blocked candidate",
                pct(d.agreed),
                pct(d.hard),
                pct(d.near_geometry),
                pct(d.partial),
                a.mean_penumbra_radius,
                d.unblocked,
                d.out_of_cone,
                d.narrow_agreed,
                d.narrow_traced,
                d.narrow_segments,
                kernels.join(", "),
                d.kernel_empty,
                d.estimated_from_all
            );
        }
    }
    eprintln!("wrote {}", s.output);
}

/// `--crop X0,Y0,X1,Y1` of a `width x height` image: a non-empty region
/// inside it.
fn parse_crop(s: &str, width: u32, height: u32) -> Result<Region, String> {
    let v: Vec<u32> = s
        .split(',')
        .map(|t| t.trim().parse::<u32>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("--crop: {s:?} is not X0,Y0,X1,Y1 (four pixel coordinates)"))?;
    let [x0, y0, x1, y1] = v[..] else {
        return Err(format!(
            "--crop: {s:?} is not X0,Y0,X1,Y1 (four pixel coordinates)"
        ));
    };
    if !(x0 < x1 && y0 < y1 && x1 <= width && y1 <= height) {
        return Err(format!(
            "--crop: {x0},{y0},{x1},{y1} is not a non-empty region of the {width}x{height} image (x0 < x1 <= {width}, y0 < y1 <= {height})"
        ));
    }
    Ok(Region { x0, y0, x1, y1 })
}
