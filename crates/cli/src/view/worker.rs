//! The render worker of `lightmesh view`: a renderer on a thread of its
//! own, so that the window never waits.
//!
//! On the CPU each job runs the progressive schedule
//! (`lightmesh_view::progressive`) band by band; a newer job cancels it
//! between two bands. The acceleration structure is kept while the geometry
//! stays, the light mesh while its lights stay put (a moved light goes
//! through `LightMesh::next_frame`, which retraces its bits only).
//!
//! On the GPU (`Job::gpu`) each job is one frame of the GPU renderer at full
//! resolution, one sample per pixel, as `lightmesh render --device gpu` draws
//! it; the renderer (its device and pipelines) is kept per method.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use lightmesh_core::glam::Vec3;
use lightmesh_core::integrator::{Region, RenderOptions, RenderOutput};
use lightmesh_core::lightmesh::FrameChange;
use lightmesh_core::prelude::*;
use lightmesh_view::progressive::{Stage, bands, blit_band, schedule};

/// What to render.
#[derive(Clone)]
pub(crate) struct Job {
    /// Bumped by the window for every job; the newest cancels the others.
    pub generation: u64,
    /// The scene, its camera the one to render through.
    pub scene: Arc<Scene>,
    /// Bumped by the window whenever objects may have changed (a scene
    /// reloaded, the time scrubbed): the acceleration structure is rebuilt.
    pub geometry: u64,
    pub method: Method,
    pub width: u32,
    pub height: u32,
    /// Samples per pixel of the last stage.
    pub spp: u32,
    /// Coarse stages only (a light being dragged).
    pub coarse_only: bool,
    /// Render with the GPU renderer instead of the CPU's.
    pub gpu: bool,
    /// Where the GPU renderer cannot be made, render on the CPU instead
    /// (`--device auto`) rather than show the error.
    pub gpu_fallback: bool,
    /// The GPU renderer's masks (`--gpu-masks`): by rays they are kept from
    /// frame to frame.
    pub gpu_masks: lightmesh_gpu::Masks,
}

/// Statistics of the image shown.
#[derive(Clone, Debug, Default)]
pub(crate) struct RenderStats {
    /// Seconds since the job started, at the last finished band.
    pub seconds: f64,
    /// Seconds the last finished stage took.
    pub stage_seconds: f64,
    /// Rays traced by the job so far.
    pub rays: u64,
    /// Shading points that used the light mesh (Npix), this job.
    pub npix: u64,
    /// Light points with computed masks in the mesh (N_LM).
    pub n_lm: u64,
    /// How the light mesh came: "kept", "next frame", "built", "refilled"
    /// (the GPU's by depth maps, every frame) or "none".
    pub mesh: &'static str,
    /// The GPU's kept masks: bits traced again this frame (a moved light's,
    /// and those a moved object may have changed).
    pub bits_retraced: u64,
    /// Who rendered the image: "CPU renderer", or the GPU renderer and its
    /// adapter.
    pub renderer: String,
    /// The GPU frame's phases and their seconds (empty on the CPU).
    pub phases: Vec<(&'static str, f64)>,
}

/// The image the window shows: always at full resolution (coarse stages
/// upscaled into it), RGBA8 sRGB as `lightmesh render` writes PNGs.
#[derive(Clone)]
pub(crate) struct Shown {
    pub generation: u64,
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
    /// The stage being rendered or finished last.
    pub stage: Stage,
    /// Whether `stage` is complete.
    pub stage_done: bool,
    /// Whether the job's last stage is complete (the image asked for).
    pub done: bool,
    pub stats: RenderStats,
    /// Why the render stopped, if it failed.
    pub error: Option<String>,
}

/// The handle the window keeps.
pub(crate) struct Worker {
    tx: Sender<Job>,
    latest: Arc<AtomicU64>,
    shown: Arc<Mutex<Option<Shown>>>,
    /// Bumped on every publication, so the window can tell a new image.
    published: Arc<AtomicU64>,
}

/// What the thread keeps between jobs.
struct Cache {
    geometry: Option<u64>,
    accel: Option<SceneAccel>,
    mesh: Option<(MeshKey, LightMesh)>,
    rgba: Vec<u8>,
    size: (u32, u32),
    /// GPU renderers by method, made on first use.
    gpu: Vec<(Method, lightmesh_gpu::GpuRenderer)>,
    /// Why the GPU renderer could not be made, once it could not
    /// (`--device auto` then renders on the CPU).
    gpu_failed: Option<String>,
}

/// What a light mesh depends on: the geometry, the lights' places, kinds
/// and radii, and the mesh settings (colours and intensities are not in
/// the masks).
#[derive(Clone, PartialEq)]
struct MeshKey {
    geometry: u64,
    lights: Vec<(Vec3, LightKind, Option<f32>)>,
    settings: LightMeshSettings,
    soft_light_radius: Option<f32>,
}

impl MeshKey {
    fn of(job: &Job) -> Self {
        let s = &job.scene;
        Self {
            geometry: job.geometry,
            lights: s
                .lights
                .iter()
                .map(|l| (l.position, l.kind, l.radius))
                .collect(),
            settings: s.light_mesh.clone(),
            soft_light_radius: s.soft_light_radius,
        }
    }

    /// Whether `self` differs from `old` only in where lights are.
    fn only_moved(&self, old: &MeshKey) -> bool {
        self.geometry == old.geometry
            && self.settings == old.settings
            && self.soft_light_radius == old.soft_light_radius
            && self.lights.len() == old.lights.len()
            && self.lights.iter().zip(&old.lights).all(|(a, b)| {
                a.2 == b.2 && std::mem::discriminant(&a.1) == std::mem::discriminant(&b.1)
            })
    }
}

impl Worker {
    /// Starts the thread on `pool`; `wake` is called (from the thread)
    /// whenever a new image is there.
    pub(crate) fn start(pool: rayon::ThreadPool, wake: impl Fn() + Send + 'static) -> Self {
        let (tx, rx) = channel::<Job>();
        let latest = Arc::new(AtomicU64::new(0));
        let shown = Arc::new(Mutex::new(None));
        let published = Arc::new(AtomicU64::new(0));
        let (l, s, p) = (latest.clone(), shown.clone(), published.clone());
        std::thread::Builder::new()
            .name("lightmesh-render".into())
            .spawn(move || {
                let publish = move |img: Shown| {
                    *s.lock().unwrap_or_else(|e| e.into_inner()) = Some(img);
                    p.fetch_add(1, Ordering::Release);
                    wake();
                };
                pool.install(|| run(rx, &l, publish));
            })
            .expect("spawn the render thread");
        Self {
            tx,
            latest,
            shown,
            published,
        }
    }

    /// Queues `job`, cancelling the one in progress.
    pub(crate) fn submit(&self, job: Job) {
        self.latest.store(job.generation, Ordering::Release);
        // The thread outlives the window; a send fails only if it panicked.
        let _ = self.tx.send(job);
    }

    /// How many images were published so far.
    pub(crate) fn published(&self) -> u64 {
        self.published.load(Ordering::Acquire)
    }

    /// The latest image, if any.
    pub(crate) fn latest(&self) -> Option<Shown> {
        self.shown.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

/// The thread: the newest job of the queue, run until done or cancelled.
fn run(rx: Receiver<Job>, latest: &AtomicU64, publish: impl Fn(Shown)) {
    let mut cache = Cache {
        geometry: None,
        accel: None,
        mesh: None,
        rgba: Vec::new(),
        size: (0, 0),
        gpu: Vec::new(),
        gpu_failed: None,
    };
    let mut pending: Option<Job> = None;
    loop {
        let mut job = match pending.take() {
            Some(j) => j,
            None => match rx.recv() {
                Ok(j) => j,
                Err(_) => return,
            },
        };
        loop {
            match rx.try_recv() {
                Ok(j) => job = j,
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => return,
            }
        }
        let cancelled = || latest.load(Ordering::Acquire) != job.generation;
        run_job(&job, &mut cache, &cancelled, &publish);
        // A job that came while this one ran is picked up next.
        if let Ok(j) = rx.try_recv() {
            pending = Some(j);
        }
    }
}

/// The accelerator and light mesh of `job`, from the cache where they
/// still hold.
fn prepare(job: &Job, cache: &mut Cache) -> Result<&'static str, String> {
    if cache.geometry != Some(job.geometry) || cache.accel.is_none() {
        cache.accel = Some(SceneAccel::build(&job.scene));
        cache.geometry = Some(job.geometry);
        cache.mesh = None;
    }
    if !job.method.uses_mesh() {
        return Ok("none");
    }
    let key = MeshKey::of(job);
    let accel = cache.accel.as_ref().expect("built above");
    match cache.mesh.take() {
        Some((old, mesh)) if old == key => {
            cache.mesh = Some((key, mesh));
            Ok("kept")
        }
        Some((old, mesh)) if key.only_moved(&old) => {
            let change = FrameChange {
                lights: &job.scene.lights,
                swept: &[],
            };
            match mesh.next_frame(&change, accel) {
                Ok((next, _)) => {
                    cache.mesh = Some((key, next));
                    Ok("next frame")
                }
                Err(_) => build_mesh(job, cache, key),
            }
        }
        _ => build_mesh(job, cache, key),
    }
}

fn build_mesh(job: &Job, cache: &mut Cache, key: MeshKey) -> Result<&'static str, String> {
    let mesh = LightMesh::for_scene(&job.scene).map_err(|e| format!("light mesh: {e}"))?;
    cache.mesh = Some((key, mesh));
    Ok("built")
}

/// RGBA8 of a film, as `lightmesh render` encodes PNGs (sRGB, clamped).
fn rgba8(film: &Film) -> Vec<u8> {
    film.to_srgb8()
        .chunks_exact(3)
        .flat_map(|p| [p[0], p[1], p[2], 255])
        .collect()
}

/// One GPU frame of `job` at full resolution (it cannot be cancelled: on a
/// real GPU it takes milliseconds). Returns false, rendering nothing, where
/// the renderer cannot be made and `job.gpu_fallback` asks for the CPU.
fn run_gpu_job(job: &Job, cache: &mut Cache, publish: &dyn Fn(Shown)) -> bool {
    let t0 = Instant::now();
    let (w, h) = (job.width.max(1), job.height.max(1));
    let stage = Stage {
        width: w,
        height: h,
        spp: 1,
        divisor: 1,
    };
    let mut scene = Scene::clone(&job.scene);
    scene.camera.width = w;
    scene.camera.height = h;
    let mut stats = RenderStats {
        mesh: if job.method.uses_mesh() {
            "refilled"
        } else {
            "none"
        },
        renderer: "GPU renderer".into(),
        ..Default::default()
    };
    let slot = match cache.gpu.iter().position(|(m, _)| *m == job.method) {
        Some(i) => Ok(i),
        None => {
            let settings = lightmesh_gpu::GpuSettings {
                method: crate::args::gpu_method(job.method),
                masks: job.gpu_masks,
                ..Default::default()
            };
            match lightmesh_gpu::GpuRenderer::new(&scene, settings) {
                Ok(r) => {
                    cache.gpu.push((job.method, r));
                    Ok(cache.gpu.len() - 1)
                }
                Err(e) if job.gpu_fallback => {
                    eprintln!("note: the GPU renderer could not start ({e}): rendering on the CPU");
                    cache.gpu_failed = Some(e.to_string());
                    return false;
                }
                Err(e) => Err(e),
            }
        }
    };
    let result = slot.and_then(|i| {
        let renderer = &mut cache.gpu[i].1;
        stats.renderer = format!("GPU renderer on {}", renderer.adapter().name);
        renderer.render(&scene)
    });
    // On an error the last image stays (black where there is none).
    let last = || {
        if cache.size == (w, h) {
            cache.rgba.clone()
        } else {
            vec![0; (w * h * 4) as usize]
        }
    };
    let (rgba, error) = match result {
        Ok((film, t)) => {
            stats.stage_seconds = t.total;
            stats.n_lm = t.stats.light_points;
            if t.stats.bricks_carried > 0 {
                stats.mesh = "kept";
                stats.bits_retraced = u64::from(t.stats.bits_retraced);
            }
            stats.phases = vec![
                ("gbuffer", t.gbuffer),
                ("maps", t.cube_maps),
                ("fill", t.fill),
                ("shade", t.shade),
                ("readback", t.readback),
            ];
            stats.npix = if job.method.uses_mesh() {
                u64::from(w) * u64::from(h)
            } else {
                0
            };
            (rgba8(&film), None)
        }
        Err(e) => (last(), Some(format!("GPU: {e}"))),
    };
    if error.is_none() {
        cache.rgba.clone_from(&rgba);
        cache.size = (w, h);
    }
    stats.seconds = t0.elapsed().as_secs_f64();
    publish(Shown {
        generation: job.generation,
        width: w,
        height: h,
        rgba,
        stage,
        stage_done: true,
        done: error.is_none(),
        stats,
        error,
    });
    true
}

fn run_job(job: &Job, cache: &mut Cache, cancelled: &dyn Fn() -> bool, publish: &dyn Fn(Shown)) {
    if job.gpu && cache.gpu_failed.is_none() && run_gpu_job(job, cache, publish) {
        return;
    }
    let t0 = Instant::now();
    let (w, h) = (job.width.max(1), job.height.max(1));
    if cache.size != (w, h) {
        cache.rgba = vec![0; (w * h * 4) as usize];
        cache.size = (w, h);
    }
    let stages = schedule(w, h, job.spp, job.coarse_only);
    let mut stats = RenderStats {
        renderer: match &cache.gpu_failed {
            Some(_) if job.gpu => "CPU renderer (the GPU renderer could not start)".into(),
            _ => "CPU renderer".into(),
        },
        ..Default::default()
    };
    let shown = |stage: Stage,
                 stage_done: bool,
                 done: bool,
                 stats: &RenderStats,
                 rgba: &[u8],
                 error: Option<String>| Shown {
        generation: job.generation,
        width: w,
        height: h,
        rgba: rgba.to_vec(),
        stage,
        stage_done,
        done,
        stats: stats.clone(),
        error,
    };
    match prepare(job, cache) {
        Ok(how) => stats.mesh = how,
        Err(e) => {
            publish(shown(stages[0], false, false, &stats, &cache.rgba, Some(e)));
            return;
        }
    }
    let accel = cache.accel.as_ref().expect("prepared");
    let mesh = cache.mesh.as_ref().map(|(_, m)| m);
    let last = stages.len() - 1;
    for (si, &stage) in stages.iter().enumerate() {
        let t_stage = Instant::now();
        let settings = RenderSettings::new(job.method, stage.spp);
        // The stage's size is its camera's (cheap: meshes are shared).
        let mut scene = Scene::clone(&job.scene);
        scene.camera.width = stage.width;
        scene.camera.height = stage.height;
        let rows = AtomicUsize::new(0);
        for (y0, y1) in bands(stage.height) {
            if cancelled() {
                return;
            }
            let region = Region {
                x0: 0,
                y0,
                x1: stage.width,
                y1,
            };
            let options = RenderOptions {
                mesh,
                progress: Some(&rows),
                region: Some(region),
                aovs: false,
            };
            match render_with(&scene, accel, &settings, options) {
                Ok(RenderOutput {
                    film,
                    rays: counts,
                    lmm,
                }) => {
                    stats.rays += counts.total();
                    stats.npix += lmm.shading_points;
                    let band = rgba8(&film);
                    blit_band(
                        &band,
                        stage.width,
                        stage.height,
                        (y0, y1),
                        &mut cache.rgba,
                        w,
                        h,
                    );
                }
                Err(e) => {
                    publish(shown(
                        stage,
                        false,
                        false,
                        &stats,
                        &cache.rgba,
                        Some(e.to_string()),
                    ));
                    return;
                }
            }
            stats.seconds = t0.elapsed().as_secs_f64();
            stats.n_lm = mesh.map_or(0, |m| m.counters().computed);
            let stage_done = y1 == stage.height;
            if stage_done {
                stats.stage_seconds = t_stage.elapsed().as_secs_f64();
            }
            publish(shown(
                stage,
                stage_done,
                stage_done && si == last,
                &stats,
                &cache.rgba,
                None,
            ));
        }
    }
}
