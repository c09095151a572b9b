//! `lightmesh experiment`: measurements that compare the methods.
//!
//! `cost-model` measures the paper's cost model ("Cost model" in
//! `docs/PAPER.md`): for every resolution and number of lights it
//! renders the scene with RRTA, LMM and LMM1 in turn (interleaved, best of
//! `--repeat`), and sets `dt = time(LMM) - time(RRTA)` beside the paper's
//! estimate
//!
//! ```text
//! dt_est  = c_long (N_LM nL - Npix nL) + c_short Npix n(kI)
//! dt1_est = c_long (N_LM - Npix) nL                          (LMM1)
//! ```
//!
//! with `c_long` = RRTA's render time over its shadow segments and
//! `c_short = c_long * r / LONG` (`r` the interpolation radius, `LONG` the mean
//! distance from the points the camera sees to the lights).
//!
//! ```text
//! lightmesh experiment cost-model                        # many, 1..256 lights, 320x240..3840x2160
//! lightmesh experiment cost-model --scene street --lights 1,4,16,64 \
//!     --resolutions 320x240,640x480 --repeat 3 -o street-cost/
//! ```
//!
//! This file holds the command and the measurement; `report.rs` writes the
//! CSV and markdown tables, `plot.rs` the SVG plot.

mod plot;
mod report;

use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use clap::{Args, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use lightmesh_core::integrator::render_with;
use lightmesh_core::prelude::*;

use self::plot::svg;
use self::report::{csv, markdown};
use crate::{CliError, MeshArgs, input, output};

#[derive(Subcommand)]
pub enum Experiment {
    /// The paper's cost model, measured: RRTA, LMM and LMM1 timed side by side
    /// over the number of lights and the resolution, against the estimate
    /// dt = c_long (N_LM nL - Npix nL) + c_short Npix n(kI). Writes DIR/cost-model.csv,
    /// DIR/cost-model.md (also printed) and DIR/cost-model.svg.
    CostModel(CostModelArgs),
    /// Error against time: RRTA, LMM, LMM1 and the reference method at several
    /// light samples, each at several spp, against a converged reference (RMSE in
    /// 8-bit sRGB, FLIP). Writes DIR/error-time.md (also printed), .csv and .svg
    /// (error against time, the Pareto front).
    ErrorTime(crate::error_time::ErrorTimeArgs),
}

#[derive(Args)]
pub struct CostModelArgs {
    /// A scene file or the name of a built-in scene; its own lights are replaced
    /// by each count of --lights (same total intensity and mean colour).
    #[arg(long, default_value = "many")]
    scene: String,
    #[command(flatten)]
    load: crate::LoadArgs,
    /// Numbers of lights, comma-separated.
    #[arg(long, default_value = "1,4,16,64,256")]
    lights: String,
    /// Resolutions WIDTHxHEIGHT, comma-separated.
    #[arg(long, default_value = "320x240,640x480,1280x720,1920x1080,3840x2160")]
    resolutions: String,
    /// Where the lights go: on a ring through the scene's own lights (their
    /// centroid, mean height and RMS distance from the centroid), on a grid over
    /// the rectangle they span, or `auto`: a grid where that rectangle is more
    /// than 3 times longer than wide (a street), else a ring.
    #[arg(long, value_enum, default_value_t = Layout::Auto)]
    layout: Layout,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Renders per method and configuration; the fastest counts.
    #[arg(long, default_value_t = 2)]
    repeat: u32,
    /// Folder for cost-model.csv, cost-model.md and cost-model.svg (created if missing).
    #[arg(short, long, value_name = "DIR", default_value = "cost-model")]
    output: PathBuf,
    #[command(flatten)]
    mesh: MeshArgs,
    /// No progress bar and no table on stdout (the files are still written).
    #[arg(short, long)]
    quiet: bool,
}

/// Runs the cost-model sweep with these command-line words (as after
/// `lightmesh experiment cost-model`), for `lightmesh compare --cost-model`.
pub fn cost_model_with(words: &[String]) -> Result<(), CliError> {
    use clap::{Args as _, FromArgMatches as _};
    let cmd = CostModelArgs::augment_args(clap::Command::new("cost-model").no_binary_name(true));
    let matches = cmd
        .try_get_matches_from(words)
        .map_err(|e| input(format!("--cost-model: {e}")))?;
    let args = CostModelArgs::from_arg_matches(&matches)
        .map_err(|e| input(format!("--cost-model: {e}")))?;
    cost_model(args)
}

pub fn run(e: Experiment) -> Result<(), CliError> {
    match e {
        Experiment::CostModel(args) => cost_model(args),
        Experiment::ErrorTime(args) => crate::error_time::run(args),
    }
}

/// Most lights in one configuration.
const MAX_LIGHTS: usize = 1 << 16;

/// Side, in pixels, of the coarse grid of camera rays that measures LONG.
const PROBE_WIDTH: u32 = 64;

/// Parses `1,4,16`: positive counts, sorted, duplicates dropped.
fn parse_lights(s: &str) -> Result<Vec<usize>, String> {
    let mut v = Vec::new();
    for part in s.split(',') {
        let p = part.trim();
        let n: usize = p.parse().map_err(|_| {
            format!("--lights: '{p}' is not a number of lights (expected a list like 1,4,16)")
        })?;
        if n == 0 || n > MAX_LIGHTS {
            return Err(format!(
                "--lights: {n} is not in 1..={MAX_LIGHTS} (a render needs at least one light)"
            ));
        }
        v.push(n);
    }
    v.sort_unstable();
    v.dedup();
    Ok(v)
}

/// Parses `320x240,640x480`: resolutions within the core's limits, in the
/// order given, duplicates dropped.
fn parse_resolutions(s: &str) -> Result<Vec<(u32, u32)>, String> {
    let mut v: Vec<(u32, u32)> = Vec::new();
    for part in s.split(',') {
        let p = part.trim();
        let bad = || {
            format!(
                "--resolutions: '{p}' is not a resolution WIDTHxHEIGHT (expected a list like 320x240,640x480)"
            )
        };
        let (w, h) = p.split_once(['x', 'X']).ok_or_else(bad)?;
        let w: u32 = w.trim().parse().map_err(|_| bad())?;
        let h: u32 = h.trim().parse().map_err(|_| bad())?;
        lightmesh_core::scene::validate_resolution(w, h)
            .map_err(|e| format!("--resolutions: {}", e.message))?;
        if !v.contains(&(w, h)) {
            v.push((w, h));
        }
    }
    Ok(v)
}

/// How the lights of a configuration are placed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Layout {
    Auto,
    Ring,
    Grid,
}

/// The replacement lights of a scene: where they go, and the total intensity
/// and mean colour of the scene's own lights, which they share equally.
#[derive(Clone, Debug)]
struct LightPlan {
    /// `Ring` or `Grid`, never `Auto`.
    layout: Layout,
    centre: Vec3,
    /// Horizontal axes (perpendicular to the camera's up).
    e1: Vec3,
    e2: Vec3,
    /// Ring: radius, and the angle of the scene's first light.
    radius: f32,
    angle0: f32,
    /// Grid: the rectangle `[lo, hi]` in (e1, e2) coordinates around `centre`.
    lo: [f32; 2],
    hi: [f32; 2],
    intensity: f32,
    color: Vec3,
}

impl LightPlan {
    fn new(scene: &Scene, layout: Layout) -> Result<Self, String> {
        let lights = &scene.lights;
        if lights.is_empty() {
            return Err(format!(
                "{}: the scene has no lights to take the total intensity from",
                scene.name
            ));
        }
        let up = scene.camera.up.try_normalize().unwrap_or(Vec3::Y);
        let a = if up.x.abs() < 0.9 { Vec3::X } else { Vec3::Z };
        let e1 = (a - up * a.dot(up)).normalize();
        let e2 = e1.cross(up);
        let n = lights.len() as f32;
        let centre = lights.iter().map(|l| l.position).sum::<Vec3>() / n;
        let uv: Vec<[f32; 2]> = lights
            .iter()
            .map(|l| {
                let d = l.position - centre;
                [d.dot(e1), d.dot(e2)]
            })
            .collect();
        let diag = scene.bounds().diagonal();
        let diag = if diag.is_finite() && diag > 0.0 {
            diag
        } else {
            1.0
        };
        // A ring or side too small to spread lights over gets a twentieth of
        // the scene's diagonal.
        let tiny = 1e-3 * diag;
        let fallback = diag / 20.0;
        let rms = (uv.iter().map(|p| p[0] * p[0] + p[1] * p[1]).sum::<f32>() / n).sqrt();
        let (radius, angle0) = if rms > tiny {
            (rms, uv[0][1].atan2(uv[0][0]))
        } else {
            (fallback, 0.0)
        };
        let mut lo = [0f32; 2];
        let mut hi = [0f32; 2];
        for k in 0..2 {
            lo[k] = uv.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min);
            hi[k] = uv.iter().map(|p| p[k]).fold(f32::NEG_INFINITY, f32::max);
            if hi[k] - lo[k] <= tiny {
                let mid = 0.5 * (lo[k] + hi[k]);
                lo[k] = mid - fallback;
                hi[k] = mid + fallback;
            }
        }
        let layout = match layout {
            Layout::Auto => {
                let (eu, ev) = (hi[0] - lo[0], hi[1] - lo[1]);
                if lights.len() >= 2 && eu.max(ev) > 3.0 * eu.min(ev) {
                    Layout::Grid
                } else {
                    Layout::Ring
                }
            }
            l => l,
        };
        let total: f32 = lights.iter().map(|l| l.intensity).sum();
        let color = if total > 0.0 {
            lights.iter().map(|l| l.color * l.intensity).sum::<Vec3>() / total
        } else {
            lights.iter().map(|l| l.color).sum::<Vec3>() / n
        };
        Ok(Self {
            layout,
            centre,
            e1,
            e2,
            radius,
            angle0,
            lo,
            hi,
            intensity: total,
            color,
        })
    }

    fn describe(&self) -> String {
        let c = self.centre;
        match self.layout {
            Layout::Grid => format!(
                "grid over {:.2} x {:.2} at ({:.2}, {:.2}, {:.2})",
                self.hi[0] - self.lo[0],
                self.hi[1] - self.lo[1],
                c.x,
                c.y,
                c.z
            ),
            _ => format!(
                "ring of radius {:.2} around ({:.2}, {:.2}, {:.2})",
                self.radius, c.x, c.y, c.z
            ),
        }
    }

    /// `n` lights of intensity `total / n` each.
    fn lights(&self, n: usize) -> Vec<Light> {
        let at = |u: f32, v: f32| Light {
            kind: LightKind::Point,
            range: None,
            radius: None,
            position: self.centre + self.e1 * u + self.e2 * v,
            color: self.color,
            intensity: self.intensity / n as f32,
        };
        match self.layout {
            Layout::Grid => {
                let (eu, ev) = (self.hi[0] - self.lo[0], self.hi[1] - self.lo[1]);
                let nu = ((n as f32 * eu / ev).sqrt().round() as usize).clamp(1, n);
                let nv = n.div_ceil(nu);
                let coord = |i: usize, m: usize, k: usize| {
                    let t = if m > 1 {
                        i as f32 / (m - 1) as f32
                    } else {
                        0.5
                    };
                    self.lo[k] + t * (self.hi[k] - self.lo[k])
                };
                (0..n)
                    .map(|k| at(coord(k % nu, nu, 0), coord(k / nu, nv, 1)))
                    .collect()
            }
            _ => (0..n)
                .map(|k| {
                    let a = self.angle0 + std::f32::consts::TAU * k as f32 / n as f32;
                    at(self.radius * a.cos(), self.radius * a.sin())
                })
                .collect(),
        }
    }
}

/// What a light mesh render reports for the cost model.
#[derive(Clone, Copy, Debug, Default)]
struct MeshRun {
    /// Npix: shading points that used the mesh.
    npix: u64,
    /// N_LM: light points whose masks were computed.
    n_lm: u64,
    mask_segments: u64,
    step3_tests: u64,
    /// n(kI): mean step-3 tests per shading point.
    n_ki: f64,
    /// Formula (1) segments of the points that fell back (step 6).
    fallback_segments: u64,
    bytes: u64,
}

impl MeshRun {
    fn of(counts: &RayCounts, s: &LmmStats) -> Self {
        Self {
            npix: s.shading_points,
            n_lm: s.mesh.computed,
            mask_segments: counts.mask,
            step3_tests: s.step3_tests,
            n_ki: s.mean_step3(),
            fallback_segments: counts.shadow,
            bytes: s.mesh.bytes,
        }
    }
}

/// One configuration (resolution, number of lights), measured.
#[derive(Clone, Debug)]
struct Row {
    width: u32,
    height: u32,
    lights: usize,
    /// Best render time of RRTA, LMM and LMM1, wall-clock seconds.
    t: [f64; 3],
    /// Best CPU seconds of the same renders, summed over threads (NaN where
    /// the system does not tell).
    cpu: [f64; 3],
    rrta_shadow: u64,
    rrta_points: u64,
    /// Mean radiance of the RRTA image (checks that brightness stays comparable).
    rrta_mean: f64,
    lmm: MeshRun,
    lmm1: MeshRun,
    step: f64,
    k: f64,
    radius: f64,
    long: f64,
    long_measured: bool,
}

impl Row {
    fn dt(&self) -> f64 {
        self.t[1] - self.t[0]
    }
    fn dt1(&self) -> f64 {
        self.t[2] - self.t[0]
    }
    fn dt_cpu(&self) -> f64 {
        self.cpu[1] - self.cpu[0]
    }
    fn dt1_cpu(&self) -> f64 {
        self.cpu[2] - self.cpu[0]
    }
    /// Seconds per long segment: RRTA's render time over its shadow segments.
    fn c_long(&self) -> f64 {
        self.t[0] / self.rrta_shadow.max(1) as f64
    }
    /// Seconds per short segment: `c_long * r / LONG`.
    fn c_short(&self) -> f64 {
        self.c_long() * self.radius / self.long
    }
    /// The paper's `dt ~ [N_LM nL LONG + Npix n(kI) SHORT] - [Npix nL LONG]`.
    fn dt_est(&self) -> f64 {
        let nl = self.lights as f64;
        let m = &self.lmm;
        self.c_long() * (m.n_lm as f64 * nl - m.npix as f64 * nl)
            + self.c_short() * m.npix as f64 * m.n_ki
    }
    /// The paper's `dt ~ (N_LM - Npix) nL LONG` for LMM1.
    fn dt1_est(&self) -> f64 {
        let m = &self.lmm1;
        self.c_long() * (m.n_lm as f64 - m.npix as f64) * self.lights as f64
    }
}

/// Mean distance from the points the camera sees (a coarse grid of camera
/// rays at the aspect ratio of `width x height`) to `lights`; `None` if no
/// ray hits.
fn mean_light_distance(
    scene: &Scene,
    accel: &SceneAccel,
    lights: &[Light],
    width: u32,
    height: u32,
) -> Option<f64> {
    let mut camera = scene.camera.clone();
    camera.width = PROBE_WIDTH;
    camera.height =
        ((PROBE_WIDTH as f64 * height as f64 / width as f64).round() as u32).clamp(1, 4096);
    let frame = camera.frame();
    let (mut sum, mut hits) = (0.0f64, 0u64);
    for j in 0..camera.height {
        for i in 0..camera.width {
            let ray = frame.ray(i, j, 0.5, 0.5);
            if let Some(hit) = accel.intersect(&ray, f32::INFINITY) {
                let p = ray.at(hit.t);
                let d: f64 = lights
                    .iter()
                    .map(|l| (l.position - p).length() as f64)
                    .sum();
                sum += d / lights.len() as f64;
                hits += 1;
            }
        }
    }
    (hits > 0).then(|| sum / hits as f64)
}

/// CPU time of this process so far, all threads, in nanoseconds
/// (`CLOCK_PROCESS_CPUTIME_ID`); `None` where there is no such clock. On a
/// shared machine it moves less than wall-clock time when other work takes
/// the cores.
#[cfg(unix)]
fn process_cpu_ns() -> Option<u64> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec for the call's duration.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    (rc == 0).then(|| ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64)
}

#[cfg(not(unix))]
fn process_cpu_ns() -> Option<u64> {
    None
}

/// The 1-minute load average (Linux), to say how busy the machine was.
fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Where a sweep stands, for the progress bar.
struct Progress {
    rows: AtomicUsize,
    message: Mutex<String>,
}

fn cost_model(args: CostModelArgs) -> Result<(), CliError> {
    // Check every argument before any work.
    let light_counts = parse_lights(&args.lights).map_err(input)?;
    let resolutions = parse_resolutions(&args.resolutions).map_err(input)?;
    if args.repeat == 0 || args.repeat > 1000 {
        return Err(input(format!(
            "--repeat: {} is not in 1..=1000",
            args.repeat
        )));
    }
    let pool = crate::thread_pool(args.threads)?;
    let mut scene = args.load.load(&args.scene, args.quiet)?.scene;
    // The paper's cost model is the paper's mesh's, unless asked otherwise.
    if scene.light_mesh.adaptive.is_none() && args.mesh.mesh_adaptive.is_none() {
        scene.light_mesh.adaptive = Some(false);
    }
    args.mesh.apply(&mut scene).map_err(input)?;
    scene
        .validate()
        .map_err(|e| input(format!("{}: {e}", args.scene)))?;
    let plan = LightPlan::new(&scene, args.layout).map_err(input)?;
    // The mesh's parameters do not depend on the lights: resolve them once,
    // which also checks them.
    let outer = LightMesh::for_scene(&scene)
        .map_err(|e| input(format!("{}: {e}", args.scene)))?
        .outer()
        .ok_or_else(|| input(format!("{}: the scene has no geometry", args.scene)))?;
    let dir = &args.output;
    if dir.exists() && !dir.is_dir() {
        return Err(input(format!(
            "-o: {} is a file, not a folder",
            dir.display()
        )));
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| input(format!("-o: cannot create {}: {e}", dir.display())))?;
    let paths = ["csv", "md", "svg"].map(|ext| dir.join(format!("cost-model.{ext}")));
    for p in &paths {
        output::check_text_path(p).map_err(|e| input(format!("-o: {e}")))?;
    }

    let threads = pool.current_num_threads();
    let accel = pool.install(|| SceneAccel::build(&scene));
    let configs: Vec<(u32, u32, usize)> = resolutions
        .iter()
        .flat_map(|&(w, h)| light_counts.iter().map(move |&n| (w, h, n)))
        .collect();
    let total_rows: u64 = configs
        .iter()
        .map(|&(_, h, _)| h as u64 * 3 * args.repeat as u64)
        .sum();
    let progress = Progress {
        rows: AtomicUsize::new(0),
        message: Mutex::new(String::new()),
    };

    let load_before = load_average();
    let t_start = Instant::now();
    let rows = std::thread::scope(|s| {
        let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
        let (scene, accel, pool, progress, plan, configs) =
            (&scene, &accel, &pool, &progress, &plan, &configs);
        let repeat = args.repeat;
        let job = s.spawn(move || {
            let r = pool.install(|| sweep(scene, accel, plan, configs, repeat, outer, progress));
            let _ = done_tx.send(());
            r
        });
        let bar = if args.quiet {
            ProgressBar::hidden()
        } else {
            let b = ProgressBar::new(total_rows);
            b.set_style(
                ProgressStyle::with_template(
                    "{spinner} {msg} [{bar:30}] {percent}%, {elapsed} elapsed, {eta} left",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b
        };
        while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
            done_rx.recv_timeout(Duration::from_millis(100))
        {
            bar.set_position(progress.rows.load(Ordering::Relaxed) as u64);
            if let Ok(m) = progress.message.lock() {
                bar.set_message(m.clone());
            }
        }
        bar.finish_and_clear();
        job.join().expect("sweep thread panicked")
    })
    .map_err(input)?;
    let elapsed = t_start.elapsed().as_secs_f64();

    let meta = Meta {
        scene: scene.name.clone(),
        layout: plan.describe(),
        threads,
        repeat: args.repeat,
        step: outer.step as f64,
        k: outer.k as f64,
        radius: outer.radius as f64,
        elapsed,
        load: [load_before, load_average()],
    };
    let md = markdown(&meta, &rows);
    output::write_text(&paths[0], &csv(&meta, &rows))?;
    output::write_text(&paths[1], &md)?;
    output::write_text(&paths[2], &svg(&meta, &rows)?)?;
    if !args.quiet {
        print!("{md}");
        println!(
            "wrote {}, {}, {}",
            paths[0].display(),
            paths[1].display(),
            paths[2].display()
        );
    }
    Ok(())
}

/// Renders every configuration with the three methods in turn, `repeat`
/// times (the order rotating each time), keeping the fastest of each.
fn sweep(
    scene: &Scene,
    accel: &SceneAccel,
    plan: &LightPlan,
    configs: &[(u32, u32, usize)],
    repeat: u32,
    outer: lightmesh_core::lightmesh::LevelParams,
    progress: &Progress,
) -> Result<Vec<Row>, String> {
    let mut scene = scene.clone();
    let mut rows = Vec::with_capacity(configs.len());
    for (ci, &(width, height, n)) in configs.iter().enumerate() {
        scene.lights = plan.lights(n);
        scene.camera.width = width;
        scene.camera.height = height;
        let mut row = Row {
            width,
            height,
            lights: n,
            t: [f64::INFINITY; 3],
            cpu: [f64::INFINITY; 3],
            rrta_shadow: 0,
            rrta_points: 0,
            rrta_mean: 0.0,
            lmm: MeshRun::default(),
            lmm1: MeshRun::default(),
            step: outer.step as f64,
            k: outer.k as f64,
            radius: outer.radius as f64,
            long: 0.0,
            long_measured: true,
        };
        row.long = match mean_light_distance(&scene, accel, &scene.lights, width, height) {
            Some(d) if d > 0.0 => d,
            _ => {
                row.long_measured = false;
                0.5 * scene.bounds().diagonal() as f64
            }
        };
        for rep in 0..repeat {
            for k in 0..3 {
                let mi = (k + rep as usize) % 3;
                let method = Method::ALL[mi];
                if let Ok(mut m) = progress.message.lock() {
                    *m = format!(
                        "{width}x{height}, {n} lights ({}/{}), {method} {}/{repeat}",
                        ci + 1,
                        configs.len(),
                        rep + 1
                    );
                }
                let settings = RenderSettings::new(method, 1);
                // A fresh mesh per timed render: mask evaluation is part of it.
                let cpu0 = process_cpu_ns();
                let t = Instant::now();
                let mesh = if method.uses_mesh() {
                    Some(LightMesh::for_scene(&scene).map_err(|e| e.to_string())?)
                } else {
                    None
                };
                let options = RenderOptions {
                    mesh: mesh.as_ref(),
                    progress: Some(&progress.rows),
                    ..Default::default()
                };
                let RenderOutput {
                    film,
                    rays: counts,
                    lmm,
                } = render_with(&scene, accel, &settings, options).map_err(|e| e.to_string())?;
                let secs = t.elapsed().as_secs_f64();
                let cpu = match (cpu0, process_cpu_ns()) {
                    (Some(a), Some(b)) => b.saturating_sub(a) as f64 * 1e-9,
                    _ => f64::NAN,
                };
                drop(mesh);
                row.t[mi] = row.t[mi].min(secs);
                row.cpu[mi] = row.cpu[mi].min(cpu);
                match method {
                    Method::Rrta => {
                        row.rrta_shadow = counts.shadow;
                        row.rrta_points = counts.shading_points;
                        let sum: f64 = film
                            .pixels
                            .iter()
                            .map(|p| (p.x + p.y + p.z) as f64 / 3.0)
                            .sum();
                        row.rrta_mean = sum / film.pixels.len() as f64;
                    }
                    Method::Lmm => row.lmm = MeshRun::of(&counts, &lmm),
                    Method::Lmm1 => row.lmm1 = MeshRun::of(&counts, &lmm),
                    Method::Reference { .. } => unreachable!("the sweep times Method::ALL"),
                }
            }
        }
        rows.push(row);
    }
    Ok(rows)
}

/// What every output file says about the run as a whole.
struct Meta {
    scene: String,
    layout: String,
    threads: usize,
    repeat: u32,
    step: f64,
    k: f64,
    radius: f64,
    elapsed: f64,
    /// 1-minute load average before and after the sweep.
    load: [Option<f64>; 2],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_parse_sort_and_refuse_nonsense() {
        assert_eq!(parse_lights("16, 1,4,4").unwrap(), vec![1, 4, 16]);
        for bad in ["", "1,,4", "0", "1,x", "-3", "1e3", "99999999"] {
            assert!(parse_lights(bad).is_err(), "{bad:?} accepted");
        }
        assert_eq!(
            parse_resolutions("640x480, 320X240,640x480").unwrap(),
            vec![(640, 480), (320, 240)]
        );
        for bad in [
            "",
            "640",
            "640x",
            "x480",
            "0x480",
            "640x480x2",
            "40000x10",
            "20000x20000",
        ] {
            assert!(parse_resolutions(bad).is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn ring_of_the_scenes_own_count_is_the_many_scene() {
        let many = lightmesh_scene::builtin("many").unwrap();
        let plan = LightPlan::new(&many, Layout::Auto).unwrap();
        assert_eq!(plan.layout, Layout::Ring);
        let lights = plan.lights(many.lights.len());
        for (a, b) in lights.iter().zip(&many.lights) {
            assert!((a.position - b.position).length() < 1e-4, "{a:?} vs {b:?}");
            assert!((a.intensity - b.intensity).abs() < 1e-4);
            assert!((a.color - b.color).length() < 1e-5);
        }
    }

    #[test]
    fn every_layout_keeps_count_and_total_intensity() {
        for name in ["base", "leaves", "street"] {
            let scene = lightmesh_scene::builtin(name).unwrap();
            let total: f32 = scene.lights.iter().map(|l| l.intensity).sum();
            for layout in [Layout::Auto, Layout::Ring, Layout::Grid] {
                let plan = LightPlan::new(&scene, layout).unwrap();
                for n in [1, 3, 16, 100] {
                    let lights = plan.lights(n);
                    assert_eq!(lights.len(), n);
                    let sum: f32 = lights.iter().map(|l| l.intensity).sum();
                    assert!((sum - total).abs() < 1e-3 * total, "{name} {layout:?} {n}");
                    assert!(lights.iter().all(|l| l.position.is_finite()));
                    // Distinct positions, so that nL lights are nL shadows.
                    if n > 1 {
                        assert!(
                            (lights[0].position - lights[1].position).length() > 1e-3,
                            "{name} {layout:?} {n}"
                        );
                    }
                }
            }
        }
        let street = lightmesh_scene::builtin("street").unwrap();
        assert_eq!(
            LightPlan::new(&street, Layout::Auto).unwrap().layout,
            Layout::Grid
        );
    }
}
