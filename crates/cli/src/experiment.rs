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

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use clap::{Args, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use lightmesh_core::integrator::render_with;
use lightmesh_core::prelude::*;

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
                let settings = RenderSettings {
                    width,
                    height,
                    spp: 1,
                    method,
                };
                // A fresh mesh per timed render: mask evaluation is part of it.
                let cpu0 = process_cpu_ns();
                let t = Instant::now();
                let mesh = if method.uses_mesh() {
                    Some(LightMesh::for_scene(&scene).map_err(|e| e.to_string())?)
                } else {
                    None
                };
                let (film, counts, lmm) =
                    render_with(&scene, accel, &settings, mesh.as_ref(), &progress.rows)
                        .map_err(|e| e.to_string())?;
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

/// Where `ys` (over increasing `xs`) changes sign, linearly interpolated.
fn crossings(xs: &[f64], ys: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 0..xs.len() {
        if ys[i] == 0.0 {
            out.push(xs[i]);
        } else if i + 1 < xs.len() && ys[i + 1] != 0.0 && (ys[i] < 0.0) != (ys[i + 1] < 0.0) {
            let f = ys[i] / (ys[i] - ys[i + 1]);
            out.push(xs[i] + f * (xs[i + 1] - xs[i]));
        }
    }
    out
}

/// The crossover of `ys` over `xs` in words.
fn crossover_text(xs: &[f64], ys: &[f64]) -> String {
    let c = crossings(xs, ys);
    if !c.is_empty() {
        return c
            .iter()
            .map(|x| format!("nL = {x:.1}"))
            .collect::<Vec<_>>()
            .join(", ");
    }
    if ys.iter().all(|&y| y > 0.0) {
        "none (always slower)".into()
    } else {
        "none (always faster)".into()
    }
}

/// Seconds with four significant digits, or milliseconds below a tenth of a
/// second.
fn secs(v: f64) -> String {
    let a = v.abs();
    if a >= 0.1 {
        format!("{v:.3}")
    } else if a >= 1e-3 {
        format!("{v:.4}")
    } else {
        format!("{v:.2e}")
    }
}

/// The resolutions in the order measured, each with its rows (increasing nL).
fn by_resolution(rows: &[Row]) -> Vec<((u32, u32), Vec<&Row>)> {
    let mut out: Vec<((u32, u32), Vec<&Row>)> = Vec::new();
    for r in rows {
        let key = (r.width, r.height);
        match out.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(r),
            None => out.push((key, vec![r])),
        }
    }
    out
}

fn long_source(rows: &[Row]) -> &'static str {
    if rows.iter().all(|r| r.long_measured) {
        "measured: mean distance from the points a 64-pixel-wide grid of camera rays hits to the lights"
    } else {
        "half the scene's bounding-box diagonal (the camera rays of the probe hit nothing)"
    }
}

fn csv(meta: &Meta, rows: &[Row]) -> String {
    let mut s = String::from(
        "scene,width,height,pixels,lights,repeat,threads,\
         t_rrta_s,t_lmm_s,t_lmm1_s,dt_lmm_s,dt_lmm1_s,dt_lmm_est_s,dt_lmm1_est_s,\
         t_rrta_cpu_s,t_lmm_cpu_s,t_lmm1_cpu_s,\
         rrta_shadow_segments,rrta_shading_points,npix,n_lm,n_lm1,n_ki,\
         lmm_mask_segments,lmm_step3_tests,lmm_fallback_segments,lmm1_mask_segments,\
         lmm_mesh_bytes,mesh_step,mesh_k,radius,long,long_measured,c_long_s,c_short_s,rrta_mean_radiance\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{},{},{},{:.4},{},{},{},{},{},{:.6},{:.4},{:.6},{:.6},{},{:.6e},{:.6e},{:.6}",
            meta.scene,
            r.width,
            r.height,
            r.width as u64 * r.height as u64,
            r.lights,
            meta.repeat,
            meta.threads,
            r.t[0],
            r.t[1],
            r.t[2],
            r.dt(),
            r.dt1(),
            r.dt_est(),
            r.dt1_est(),
            r.cpu[0],
            r.cpu[1],
            r.cpu[2],
            r.rrta_shadow,
            r.rrta_points,
            r.lmm.npix,
            r.lmm.n_lm,
            r.lmm1.n_lm,
            r.lmm.n_ki,
            r.lmm.mask_segments,
            r.lmm.step3_tests,
            r.lmm.fallback_segments,
            r.lmm1.mask_segments,
            r.lmm.bytes,
            r.step,
            r.k,
            r.radius,
            r.long,
            r.long_measured,
            r.c_long(),
            r.c_short(),
            r.rrta_mean
        );
    }
    s
}

fn markdown(meta: &Meta, rows: &[Row]) -> String {
    let mut s = String::new();
    let long = rows.iter().map(|r| r.long).fold(f64::NAN, f64::min);
    let long_hi = rows.iter().map(|r| r.long).fold(f64::NAN, f64::max);
    let _ = writeln!(
        s,
        "Cost model on `{}`: lights on a {} (total intensity kept), {} threads, best of {}, \
         1 spp; light mesh h = {:.4}, kI = {}, r = {:.4}. Sweep took {:.0} s{}.\n",
        meta.scene,
        meta.layout,
        meta.threads,
        meta.repeat,
        meta.step,
        meta.k,
        meta.radius,
        meta.elapsed,
        match meta.load {
            [Some(a), Some(b)] => format!(" (1-minute load average {a:.2} before, {b:.2} after)"),
            _ => String::new(),
        }
    );
    let _ = writeln!(
        s,
        "dt = t(method) - t(RRTA), seconds (negative: the light mesh is faster). \
         Estimates: dt_est = c_long (N_LM nL - Npix nL) + c_short Npix n(kI) and, for LMM1, \
         dt1_est = c_long (N_LM - Npix) nL, with c_long = t(RRTA) / RRTA shadow segments, \
         c_short = c_long r / LONG; LONG = {:.2}..{:.2} ({}).\n",
        long,
        long_hi,
        long_source(rows)
    );
    s.push_str(
        "| resolution | nL | RRTA s | LMM s | LMM1 s | dt LMM | est. | dt LMM1 | est. | Npix | N_LM | N_LM/Npix | n(kI) |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "| {}x{} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.3} | {:.2} |",
            r.width,
            r.height,
            r.lights,
            secs(r.t[0]),
            secs(r.t[1]),
            secs(r.t[2]),
            secs(r.dt()),
            secs(r.dt_est()),
            secs(r.dt1()),
            secs(r.dt1_est()),
            r.lmm.npix,
            r.lmm.n_lm,
            r.lmm.n_lm as f64 / r.lmm.npix.max(1) as f64,
            r.lmm.n_ki
        );
    }
    let has_cpu = rows.iter().all(|r| r.cpu.iter().all(|c| c.is_finite()));
    s.push_str(
        "\nCrossover (where dt changes sign, linear in nL between measured counts; \
         \"CPU\": from CPU seconds summed over threads instead of wall-clock time):\n\n\
         | resolution | LMM measured | LMM estimate | LMM1 measured | LMM1 estimate |",
    );
    s.push_str(if has_cpu {
        " LMM, CPU | LMM1, CPU |\n|---|---|---|---|---|---|---|\n"
    } else {
        "\n|---|---|---|---|---|\n"
    });
    for ((w, h), rs) in by_resolution(rows) {
        let xs: Vec<f64> = rs.iter().map(|r| r.lights as f64).collect();
        let col = |f: fn(&Row) -> f64| {
            let ys: Vec<f64> = rs.iter().map(|r| f(r)).collect();
            crossover_text(&xs, &ys)
        };
        let _ = write!(
            s,
            "| {w}x{h} | {} | {} | {} | {} |",
            col(Row::dt),
            col(Row::dt_est),
            col(Row::dt1),
            col(Row::dt1_est)
        );
        if has_cpu {
            let _ = write!(s, " {} | {} |", col(Row::dt_cpu), col(Row::dt1_cpu));
        }
        s.push('\n');
    }
    s
}

/// Symmetric log scale for a plot of values of both signs:
/// `sign(v) log10(1 + |v| / t0)`.
#[derive(Clone, Copy)]
struct SymLog {
    t0: f64,
}

impl SymLog {
    fn fwd(self, v: f64) -> f64 {
        v.signum() * (1.0 + v.abs() / self.t0).log10()
    }
    #[cfg(test)]
    fn inv(self, y: f64) -> f64 {
        y.signum() * (10f64.powf(y.abs()) - 1.0) * self.t0
    }
}

/// A plotters axis over `lo..hi` seconds on a [`SymLog`] scale, with ticks at
/// 0 and the powers of ten of either sign.
struct SymLogAxis {
    scale: SymLog,
    lo: f64,
    hi: f64,
    ticks: Vec<f64>,
}

impl SymLogAxis {
    fn new(values: &[f64]) -> Self {
        // t0: the decade below the smallest non-zero |value|, at least 1 us.
        let smallest = values
            .iter()
            .map(|v| v.abs())
            .filter(|&v| v > 0.0)
            .fold(f64::INFINITY, f64::min);
        let t0 = if smallest.is_finite() {
            10f64.powf(smallest.log10().floor()).clamp(1e-6, 1.0)
        } else {
            1e-3
        };
        let scale = SymLog { t0 };
        // Pad by 8 % of the scaled span on each side, and always show zero.
        let f: Vec<f64> = values.iter().map(|&v| scale.fwd(v)).collect();
        let top = f.iter().copied().fold(0.1f64, f64::max);
        let bottom = f.iter().copied().fold(-0.1f64, f64::min);
        let pad = 0.08 * (top - bottom);
        let inv = |y: f64| y.signum() * (10f64.powf(y.abs()) - 1.0) * t0;
        let (lo, hi) = (inv(bottom - pad), inv(top + pad));
        let mut ticks = vec![0.0];
        let mut d = t0;
        while d < 1e5 {
            ticks.extend([d, -d].into_iter().filter(|v| (lo..hi).contains(v)));
            d *= 10.0;
        }
        ticks.sort_by(f64::total_cmp);
        Self {
            scale,
            lo,
            hi,
            ticks,
        }
    }
}

impl plotters::coord::ranged1d::Ranged for SymLogAxis {
    type FormatOption = plotters::coord::ranged1d::DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let (a, b) = (self.scale.fwd(self.lo), self.scale.fwd(self.hi));
        let t = (self.scale.fwd(*v) - a) / (b - a);
        (limit.0 as f64 + t * (limit.1 - limit.0) as f64).round() as i32
    }

    fn key_points<H: plotters::coord::ranged1d::KeyPointHint>(&self, hint: H) -> Vec<f64> {
        let max = hint.max_num_points().max(1);
        if self.ticks.len() <= max {
            return self.ticks.clone();
        }
        // Every other decade (zero stays).
        let step = self.ticks.len().div_ceil(max);
        self.ticks
            .iter()
            .copied()
            .filter(|&v| {
                v == 0.0 || ((v.abs() / self.scale.t0).log10().round() as usize) % step == 0
            })
            .collect()
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

/// A tick label in seconds: `-10 ms`, `0`, `1 s`.
fn tick_label(v: f64) -> String {
    let a = v.abs();
    let (x, unit) = if a == 0.0 {
        return "0".into();
    } else if a >= 0.999 {
        (v, "s")
    } else if a >= 0.999e-3 {
        (v * 1e3, "ms")
    } else {
        (v * 1e6, "µs")
    };
    format!("{} {unit}", x.round())
}

const COLORS: [(u8, u8, u8); 8] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
];

/// A quantity of a row to plot (measured dt, estimated dt).
type Series = fn(&Row) -> f64;

/// The polyline through `(xs, ys)` with each segment cut into straight pieces
/// in `(x, y)`, so that on log axes it still runs linear in nL between the
/// measured counts, as [`crossings`] interpolates.
fn dense(xs: &[f64], ys: &[f64]) -> Vec<(f64, f64)> {
    const PIECES: usize = 24;
    let mut out = Vec::with_capacity(xs.len() * PIECES + 1);
    for i in 0..xs.len() {
        out.push((xs[i], ys[i]));
        if i + 1 < xs.len() {
            for k in 1..PIECES {
                let f = k as f64 / PIECES as f64;
                out.push((
                    xs[i] + f * (xs[i + 1] - xs[i]),
                    ys[i] + f * (ys[i + 1] - ys[i]),
                ));
            }
        }
    }
    out
}

/// Two panels (LMM, LMM1) of dt against nL, one solid curve per resolution,
/// the paper's estimate dashed in the same colour, crossovers marked.
fn svg(meta: &Meta, rows: &[Row]) -> Result<String, CliError> {
    svg_inner(meta, rows).map_err(|e| CliError::Other(anyhow::anyhow!("drawing the plot: {e}")))
}

fn svg_inner(meta: &Meta, rows: &[Row]) -> Result<String, Box<dyn std::error::Error>> {
    use plotters::prelude::*;

    let groups = by_resolution(rows);
    let all: Vec<f64> = rows
        .iter()
        .flat_map(|r| [r.dt(), r.dt_est(), r.dt1(), r.dt1_est()])
        .filter(|v| v.is_finite())
        .collect();
    let mut xs: Vec<f64> = rows.iter().map(|r| r.lights as f64).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let (x0, x1) = if xs.len() > 1 {
        (xs[0] / 1.3, xs[xs.len() - 1] * 1.3)
    } else {
        (xs[0] / 2.0, xs[0] * 2.0)
    };

    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (1400, 620)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!(
                "{}: dt = t(method) - t(RRTA) against the number of lights ({} threads, best of {}); solid: measured, dashed: paper's estimate, x: crossover",
                meta.scene, meta.threads, meta.repeat
            ),
            ("sans-serif", 17),
        )?;
        let panels = root.split_evenly((1, 2));
        let methods: [(&str, Series, Series); 2] = [
            ("LMM", Row::dt, Row::dt_est),
            ("LMM1", Row::dt1, Row::dt1_est),
        ];
        for (panel, (name, measured, estimate)) in panels.iter().zip(methods) {
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!("{name} (negative: faster than RRTA)"),
                    ("sans-serif", 16),
                )
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(75)
                .build_cartesian_2d(
                    (x0..x1).log_scale().with_key_points(xs.clone()),
                    SymLogAxis::new(&all),
                )?;
            chart
                .configure_mesh()
                .x_desc("number of lights nL (log scale)")
                .y_desc("dt (symmetric log scale)")
                .x_label_formatter(&|x| format!("{x:.0}"))
                .y_label_formatter(&|y| tick_label(*y))
                .light_line_style(WHITE)
                .draw()?;
            chart.draw_series(LineSeries::new(
                [(x0, 0.0), (x1, 0.0)],
                BLACK.stroke_width(1),
            ))?;
            for (i, ((w, h), rs)) in groups.iter().enumerate() {
                let (r, g, b) = COLORS[i % COLORS.len()];
                let color = RGBColor(r, g, b);
                let lx: Vec<f64> = rs.iter().map(|r| r.lights as f64).collect();
                let m: Vec<f64> = rs.iter().map(|r| measured(r)).collect();
                let e: Vec<f64> = rs.iter().map(|r| estimate(r)).collect();
                let pm: Vec<(f64, f64)> = lx.iter().copied().zip(m.iter().copied()).collect();
                chart
                    .draw_series(LineSeries::new(dense(&lx, &m), color.stroke_width(2)))?
                    .label(format!("{w}x{h}"))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
                chart.draw_series(pm.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
                chart.draw_series(DashedLineSeries::new(
                    dense(&lx, &e),
                    6,
                    4,
                    color.stroke_width(1),
                ))?;
                chart.draw_series(
                    crossings(&lx, &m)
                        .into_iter()
                        .map(|x| Cross::new((x, 0.0), 7, color.stroke_width(2))),
                )?;
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()?;
        }
        root.present()?;
    }
    Ok(out)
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
    fn crossings_interpolate_linearly() {
        let xs = [1.0, 4.0, 16.0];
        assert_eq!(crossings(&xs, &[1.0, 0.5, -0.5]), vec![10.0]);
        assert_eq!(crossings(&xs, &[-1.0, 1.0, 0.0]), vec![2.5, 16.0]);
        assert!(crossings(&xs, &[1.0, 2.0, 3.0]).is_empty());
        assert!(crossover_text(&xs, &[1.0, 2.0, 3.0]).contains("slower"));
        assert!(crossover_text(&xs, &[-1.0, -2.0, -3.0]).contains("faster"));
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

    #[test]
    fn symlog_round_trips() {
        let s = SymLog { t0: 1e-3 };
        for v in [-12.5, -1e-3, 0.0, 2e-4, 0.37, 40.0] {
            assert!((s.inv(s.fwd(v)) - v).abs() < 1e-9 * (1.0 + v.abs()));
        }
        assert_eq!(tick_label(-0.01), "-10 ms");
        assert_eq!(tick_label(1.0), "1 s");
        assert_eq!(tick_label(0.0), "0");
    }
}
