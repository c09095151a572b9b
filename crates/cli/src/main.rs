//! `lightmesh`: the command-line renderer.
//!
//! ```text
//! lightmesh render                      # built-in `base` scene -> lightmesh.png
//! lightmesh render many -o many.exr --width 1920 --height 1080 --spp 4
//! lightmesh render my_scene.toml --threads 2 --stats stats.json
//! lightmesh scenes                      # list the built-in scenes
//! ```
//!
//! Exit codes: 0 success, 2 bad input (scene file, arguments, output path),
//! 1 any other failure (for example a full disk).

mod animate;
mod compare;
mod error_time;
mod experiment;
mod info;
mod output;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use lightmesh_core::prelude::*;
use serde::Serialize;

#[derive(Parser)]
#[command(
    name = "lightmesh",
    version = env!("LIGHTMESH_VERSION"),
    about = "Renders scenes lit by point lights: ray tracing with sharp shadows (RRTA) or soft shadows from light meshes (LMM, LMM1)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene file or a built-in scene to a PNG (8-bit sRGB) or EXR (linear float).
    Render(RenderArgs),
    /// List the built-in scenes.
    Scenes,
    /// Compare two images (.png or .exr): RMSE (linear and 8-bit sRGB), PSNR, SSIM, FLIP.
    Diff(DiffArgs),
    /// Render a scene with several methods and write an HTML report against the reference.
    Compare(compare::CompareArgs),
    /// Render the frames of an animated scene, keeping one light mesh across them.
    Animate(animate::AnimateArgs),
    /// What a scene holds: meshes, triangles, instances, lights by type, cameras,
    /// materials, textures, bounds, and every warning of its importers.
    Info(info::InfoArgs),
    /// Measurement experiments (`cost-model`: RRTA vs LMM vs LMM1 over lights and resolutions).
    #[command(subcommand)]
    Experiment(experiment::Experiment),
    /// Print a shell completion script: `lightmesh completions bash > /etc/bash_completion.d/lightmesh`.
    Completions {
        /// The shell: bash, elvish, fish, powershell or zsh.
        shell: clap_complete::Shell,
    },
    /// Print the manual page (roff): `lightmesh man > lightmesh.1 && man ./lightmesh.1`.
    Man,
}

#[derive(Args)]
struct RenderArgs {
    /// A scene file (.toml native format, .json reference layout, .gltf/.glb glTF 2.0,
    /// .obj Wavefront) or the name of a built-in scene.
    #[arg(default_value = "base")]
    scene: String,
    #[command(flatten)]
    load: LoadArgs,
    /// Output image: .png (8-bit sRGB) or .exr (linear float). Written atomically.
    #[arg(short, long, default_value = "lightmesh.png")]
    output: PathBuf,
    #[command(flatten)]
    shade: ShadeArgs,
    /// Where to render: cpu (every method), or gpu (LMM1 on a Vulkan device through wgpu:
    /// depth cube maps fill the light mesh; mirror reflections are not rendered there).
    #[arg(long, default_value = "cpu", value_parser = ["cpu", "gpu"])]
    device: String,
    /// --device gpu: side of each depth cube-map face, in texels (default 512).
    #[arg(long)]
    cube_resolution: Option<u32>,
    /// Worker threads (default: all cores). The image is the same for any count.
    #[arg(long)]
    threads: Option<usize>,
    /// Write timings and ray counts as JSON to this file.
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Print nothing but warnings and errors.
    #[arg(short, long)]
    quiet: bool,
}

/// How a scene is rendered: resolution, samples, method and light mesh,
/// shared by `render` and `animate`.
#[derive(Args)]
struct ShadeArgs {
    /// Image width in pixels (default: the scene's; with only --width, the height keeps the aspect ratio).
    #[arg(long)]
    width: Option<u32>,
    /// Image height in pixels (default: the scene's; with only --height, the width keeps the aspect ratio).
    #[arg(long)]
    height: Option<u32>,
    /// Samples per pixel: a square number n*n, traced on a stratified n x n grid.
    #[arg(long, default_value_t = 1)]
    spp: u32,
    /// Direct light: rrta (sharp shadows, formula 1), lmm (light mesh soft shadows,
    /// formula 2), lmm1 (lmm without step 3: faster, may leak through thin walls),
    /// reference (sphere lights integrated by Monte Carlo: the soft-shadow ground truth).
    /// Default rrta; a light mesh flag or --light-radius implies lmm, --light-samples
    /// reference, --device gpu lmm1.
    #[arg(long)]
    method: Option<Method>,
    /// Reference method: stratified samples per light and shading point, 1 to 4096 (a
    /// square n*n is an n x n grid, others the nearest divisor pair: 8 = 4 x 2; default
    /// 64).
    #[arg(long)]
    light_samples: Option<u32>,
    /// Radius of every light's sphere (default: each light's own, else the scene's
    /// soft_light_radius, else the median object size / 16); 0 = true points, sharp
    /// shadows. With --mesh-adaptive off and no mesh flag, the mesh radius r = 0.3 R.
    #[arg(long, value_name = "R", allow_negative_numbers = true)]
    light_radius: Option<f32>,
    #[command(flatten)]
    mesh: MeshArgs,
}

impl ShadeArgs {
    /// The method the flags ask for, and a note or warnings on the flags
    /// it does not use: with no `--method`, a light mesh flag or
    /// `--light-radius` implies lmm, `--light-samples` reference and
    /// `--device gpu` lmm1 (`gpu`).
    fn method(&self, gpu: bool) -> (Method, Vec<String>) {
        let samples = self
            .light_samples
            .unwrap_or(lightmesh_core::integrator::DEFAULT_LIGHT_SAMPLES);
        let mut notes = Vec::new();
        let mesh_flag = self.mesh.given();
        let method = match self.method {
            Some(Method::Reference { .. }) => Method::Reference { samples },
            Some(m) => m,
            None => {
                let (m, why) = if gpu {
                    (Method::Lmm1, Some("--device gpu"))
                } else if let Some(flag) = mesh_flag {
                    (Method::Lmm, Some(flag))
                } else if self.light_radius.is_some() {
                    (Method::Lmm, Some("--light-radius"))
                } else if self.light_samples.is_some() {
                    (Method::Reference { samples }, Some("--light-samples"))
                } else {
                    (Method::Rrta, None)
                };
                if let Some(flag) = why {
                    notes.push(format!("note: {flag} implies --method {m}"));
                }
                m
            }
        };
        let unused = |flag: &str| format!("warning: {flag} has no effect with --method {method}");
        if let (false, Some(flag)) = (method.uses_mesh(), mesh_flag) {
            notes.push(unused(flag));
        }
        if self.light_samples.is_some() && !matches!(method, Method::Reference { .. }) {
            notes.push(unused("--light-samples"));
        }
        if self.light_radius.is_some() && method == Method::Rrta {
            notes.push(format!(
                "{} (RRTA's lights are points)",
                unused("--light-radius")
            ));
        }
        (method, notes)
    }

    /// Applies the flags to `scene` (named `name` in errors) and returns
    /// the render settings, both validated, and the notes on the flags
    /// ([`ShadeArgs::method`]).
    fn apply(
        &self,
        scene: &mut Scene,
        name: &str,
        gpu: bool,
    ) -> Result<(RenderSettings, Vec<String>), CliError> {
        let (method, notes) = self.method(gpu);
        self.mesh.apply(scene).map_err(input)?;
        apply_light_radius(scene, self.light_radius, &self.mesh, method.uses_mesh())?;
        let (width, height) = resolution(scene, self.width, self.height)?;
        scene.camera.width = width;
        scene.camera.height = height;
        let settings = RenderSettings {
            width,
            height,
            spp: self.spp,
            method,
        };
        settings
            .validate()
            .map_err(|e| input(format!("--{}: {}", e.path, e.message)))?;
        scene
            .validate()
            .map_err(|e| input(format!("{name}: {e}")))?;
        Ok((settings, notes))
    }
}

/// `--light-radius`: every light's sphere; for the paper's mesh (which has
/// one radius for all penumbrae) also the mesh radius that imitates it,
/// unless a mesh flag set one. The adaptive mesh follows the lights' radii
/// by itself. Shared by `render`, `animate` and `compare`.
fn apply_light_radius(
    scene: &mut Scene,
    radius: Option<f32>,
    mesh: &MeshArgs,
    uses_mesh: bool,
) -> Result<(), CliError> {
    if let Some(r) = set_light_radius(scene, radius)?
        && uses_mesh
        && scene.light_mesh.adaptive == Some(false)
        && mesh.mesh_step.is_none()
        && mesh.penumbra.is_none()
    {
        let radius = lightmesh_core::lightmesh::LIGHT_RADIUS_TO_MESH_RADIUS * r;
        scene.light_mesh.penumbra = Some(2.0 * radius);
        scene.light_mesh.step = None;
    }
    Ok(())
}

#[derive(Args)]
struct DiffArgs {
    /// The reference image (for example a `--method reference` render).
    reference: PathBuf,
    /// The image to measure against it.
    test: PathBuf,
    /// Write the FLIP error map here (.png, magma colours: black = equal).
    #[arg(long)]
    heatmap: Option<PathBuf>,
    /// Write the metrics as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
}

fn diff(args: DiffArgs) -> Result<(), CliError> {
    if let Some(h) = &args.heatmap {
        match output::check_output_path(h).map_err(input)? {
            output::Format::Png => {}
            _ => return Err(input(format!("--heatmap: {}: write a .png", h.display()))),
        }
    }
    if let Some(j) = &args.json {
        output::check_text_path(j).map_err(|e| input(format!("--json: {e}")))?;
    }
    let mut files = vec![
        ("the reference", args.reference.as_path(), false),
        ("the test image", args.test.as_path(), false),
    ];
    files.extend(args.heatmap.as_deref().map(|h| ("--heatmap", h, true)));
    files.extend(args.json.as_deref().map(|j| ("--json", j, true)));
    output::check_distinct(&files).map_err(input)?;
    let a = output::read_image(&args.reference).map_err(input)?;
    let b = output::read_image(&args.test).map_err(input)?;
    let c = lightmesh_metrics::compare(&a, &b).map_err(|e| {
        input(format!(
            "{} against {}: {e}",
            args.test.display(),
            args.reference.display()
        ))
    })?;
    let m = &c.metrics;
    println!(
        "{} against {} ({}x{}):",
        args.test.display(),
        args.reference.display(),
        c.width,
        c.height
    );
    println!("  RMSE linear  {:.6}", m.rmse_linear);
    println!("  RMSE sRGB 8  {:.4} (of 255)", m.rmse_srgb8);
    println!("  PSNR         {:.2} dB", m.psnr_srgb8);
    println!("  SSIM         {:.5}", m.ssim);
    println!("  FLIP         {:.5}", m.flip);
    if let Some(h) = &args.heatmap {
        output::write_png(h, c.width, c.height, c.heatmap_rgb8())?;
        println!("wrote {}", h.display());
    }
    if let Some(j) = &args.json {
        let json = serde_json::json!({
            "reference": args.reference.display().to_string(),
            "test": args.test.display().to_string(),
            "width": c.width,
            "height": c.height,
            "rmse_linear": m.rmse_linear,
            "rmse_srgb8": m.rmse_srgb8,
            // JSON has no infinity: equal images give null.
            "psnr_srgb8": m.psnr_srgb8.is_finite().then_some(m.psnr_srgb8),
            "ssim": m.ssim,
            "flip": m.flip,
        });
        let text = serde_json::to_string_pretty(&json).map_err(|e| CliError::Other(e.into()))?;
        output::write_text(j, &text)?;
    }
    Ok(())
}

/// Light mesh parameters; each overrides the scene file's `[light_mesh]`.
#[derive(Args, Clone, Debug, Default)]
struct LoadArgs {
    /// The camera to render through, by name, among a glTF file's cameras (default: the first).
    #[arg(long)]
    camera: Option<String>,
    /// How glTF light intensities become W/sr: auto (Blender's convention for files Blender
    /// wrote, else photometric), photometric (cd / 683), blender, raw.
    #[arg(long, default_value = "auto", value_parser = |s: &str| s.parse::<lightmesh_scene::LightUnits>())]
    light_units: lightmesh_scene::LightUnits,
}

impl LoadArgs {
    fn options(&self) -> lightmesh_scene::LoadOptions {
        lightmesh_scene::LoadOptions {
            camera: self.camera.clone(),
            import: lightmesh_scene::ImportOptions {
                light_units: self.light_units,
            },
        }
    }

    /// Loads `scene` (a file or a built-in), printing the loaders' warnings
    /// and (unless `quiet`) notes on stderr.
    fn load(&self, scene: &str, quiet: bool) -> Result<lightmesh_scene::Loaded, CliError> {
        let loaded = lightmesh_scene::resolve_with(scene, &self.options()).map_err(input)?;
        for n in loaded.notes.iter().filter(|_| !quiet) {
            eprintln!("note: {n}");
        }
        for w in &loaded.warnings {
            eprintln!("warning: {w}");
        }
        Ok(loaded)
    }
}

#[derive(Args)]
pub struct MeshArgs {
    /// Light mesh step h, in scene units (default: the median object size / 16).
    #[arg(
        long,
        value_name = "H",
        conflicts_with = "penumbra",
        allow_negative_numbers = true
    )]
    pub mesh_step: Option<f32>,
    /// Interpolation factor kI: light points within r = h * kI are averaged (default 2).
    #[arg(long, value_name = "KI", allow_negative_numbers = true)]
    pub mesh_k: Option<f32>,
    /// Penumbra width instead of a step: r = width / 2, h = r / kI.
    #[arg(long, value_name = "WIDTH", allow_negative_numbers = true)]
    pub penumbra: Option<f32>,
    /// on (default): penumbrae as wide as the lights' spheres cast them, from
    /// a pyramid of lattices h, 2h, 4h, ...; off: the paper's method, a box
    /// average over r = h * kI everywhere.
    #[arg(long, value_name = "on|off", value_parser = parse_on_off)]
    pub mesh_adaptive: Option<bool>,
    /// Lattices per level of the adaptive mesh (default: enough for the
    /// largest light's widest penumbra).
    #[arg(long, value_name = "N")]
    pub mesh_levels: Option<u32>,
    /// Weights of the adaptive mesh's light points: smooth (default) or box.
    #[arg(long, value_name = "smooth|box")]
    pub mesh_weights: Option<lightmesh_core::lightmesh::MeshWeights>,
}

fn parse_on_off(s: &str) -> Result<bool, String> {
    match s {
        "on" => Ok(true),
        "off" => Ok(false),
        _ => Err(format!("'{s}' is not on or off")),
    }
}

impl MeshArgs {
    /// The first light mesh flag given, if any.
    pub fn given(&self) -> Option<&'static str> {
        [
            (self.mesh_step.is_some(), "--mesh-step"),
            (self.mesh_k.is_some(), "--mesh-k"),
            (self.penumbra.is_some(), "--penumbra"),
            (self.mesh_adaptive.is_some(), "--mesh-adaptive"),
            (self.mesh_levels.is_some(), "--mesh-levels"),
            (self.mesh_weights.is_some(), "--mesh-weights"),
        ]
        .into_iter()
        .find_map(|(given, flag)| given.then_some(flag))
    }

    /// Applies the overrides to `scene`'s light mesh settings; a bad value is an
    /// input error naming its flag.
    pub fn apply(&self, scene: &mut Scene) -> Result<(), String> {
        let alone = LightMeshSettings {
            step: self.mesh_step,
            k: self.mesh_k,
            penumbra: self.penumbra,
            levels: self.mesh_levels,
            ..Default::default()
        };
        alone.validate().map_err(|e| {
            let flag = match e.path.as_str() {
                "light_mesh.step" => "--mesh-step",
                "light_mesh.k" => "--mesh-k",
                "light_mesh.levels" => "--mesh-levels",
                _ => "--penumbra",
            };
            format!("{flag}: {}", e.message)
        })?;
        let m = &mut scene.light_mesh;
        if self.mesh_step.is_some() {
            m.step = self.mesh_step;
            m.penumbra = None;
        }
        if self.penumbra.is_some() {
            m.penumbra = self.penumbra;
            m.step = None;
        }
        if self.mesh_k.is_some() {
            m.k = self.mesh_k;
        }
        if self.mesh_adaptive.is_some() {
            m.adaptive = self.mesh_adaptive;
        }
        if self.mesh_levels.is_some() {
            m.levels = self.mesh_levels;
        }
        if self.mesh_weights.is_some() {
            m.weights = self.mesh_weights;
        }
        Ok(())
    }
}

/// `render --device gpu`: LMM1 through `lightmesh-gpu`.
fn render_gpu(
    args: &RenderArgs,
    scene: &Scene,
    settings: &RenderSettings,
    t_start: Instant,
) -> Result<(), CliError> {
    if settings.method != Method::Lmm1 {
        return Err(input(format!(
            "--device gpu renders --method lmm1 only (asked for {}); use --device cpu for the others",
            settings.method
        )));
    }
    if settings.spp != 1 {
        return Err(input(format!(
            "--device gpu traces one ray per pixel centre (asked for --spp {})",
            settings.spp
        )));
    }
    let cube_resolution = args
        .cube_resolution
        .unwrap_or(lightmesh_gpu::GpuSettings::default().cube_resolution);
    if cube_resolution == 0 || cube_resolution > 16_384 {
        return Err(input(format!(
            "--cube-resolution: {} is not in 1..=16384",
            cube_resolution
        )));
    }
    for n in lightmesh_gpu::notes(scene) {
        eprintln!("note: {n}");
    }
    let gpu_settings = lightmesh_gpu::GpuSettings {
        cube_resolution,
        ..Default::default()
    };
    let mut renderer =
        lightmesh_gpu::GpuRenderer::new(scene, gpu_settings).map_err(|e| match e {
            lightmesh_gpu::GpuError::Scene(v) => input(format!("{}: {v}", args.scene)),
            lightmesh_gpu::GpuError::Unsupported(_) | lightmesh_gpu::GpuError::TooLarge(_) => {
                input(format!("{}: {e}", args.scene))
            }
            other => CliError::Other(anyhow::anyhow!("{other}")),
        })?;
    let (film, t) = renderer
        .render(scene, settings.width, settings.height)
        .map_err(|e| CliError::Other(anyhow::anyhow!("{e}")))?;
    output::write_image(&film, &args.output)?;
    let info = renderer.adapter();
    if !args.quiet && renderer.adapter_is_cpu() {
        eprintln!(
            "note: {} is a CPU emulating Vulkan (Mesa's lavapipe): --device cpu renders far faster here",
            info.name
        );
    }
    if !args.quiet {
        eprintln!(
            "{}: {}x{} px, lmm1 on {} ({:?}), {}",
            printable(&scene.name),
            settings.width,
            settings.height,
            info.name,
            info.device_type,
            count(scene.lights.len(), "light")
        );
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
            "method": "lmm1",
            "width": settings.width,
            "height": settings.height,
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

/// Largest `--threads` accepted.
const MAX_THREADS: usize = 1024;

/// Errors sorted by who must act: bad input (exit 2) or anything else (exit 1).
enum CliError {
    Input(String),
    Other(anyhow::Error),
}

impl From<anyhow::Error> for CliError {
    fn from(e: anyhow::Error) -> Self {
        CliError::Other(e)
    }
}

fn input(msg: impl std::fmt::Display) -> CliError {
    CliError::Input(msg.to_string())
}

/// Prints `notes` ("note: ..." and "warning: ...") on stderr; with
/// `quiet`, the warnings only.
pub(crate) fn print_notes(notes: &[String], quiet: bool) {
    for n in notes {
        if !quiet || n.starts_with("warning") {
            eprintln!("{n}");
        }
    }
}

/// `s` safe to print on a terminal: control characters (other than line
/// breaks and tabs) and the bidirectional overrides that can make text
/// read other than it is, as `\u{..}` escapes.
pub(crate) fn printable(s: &str) -> std::borrow::Cow<'_, str> {
    let bad = |c: char| {
        (c.is_control() && c != '\n' && c != '\t')
            || matches!(c, '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
    };
    if !s.chars().any(bad) {
        return s.into();
    }
    s.chars()
        .map(|c| {
            if bad(c) {
                c.escape_unicode().to_string()
            } else {
                c.to_string()
            }
        })
        .collect::<String>()
        .into()
}

/// `n` and `word`, plural unless `n` is 1: "1 light", "2 lights".
pub(crate) fn count(n: usize, word: &str) -> String {
    if n == 1 {
        format!("1 {word}")
    } else {
        format!("{n} {word}s")
    }
}

/// Vulkan's loaders and Mesa want `XDG_RUNTIME_DIR` and complain on stderr
/// without it (a cluster job, a container): give them a private one.
fn private_runtime_dir() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::DirBuilderExt;
        // SAFETY: getuid has no preconditions.
        let uid = unsafe { libc::getuid() };
        let dir = std::env::temp_dir().join(format!("lightmesh-runtime-{uid}"));
        // Made now or before by this user, and private: else left alone.
        let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
        let ours = std::fs::metadata(&dir).is_ok_and(|m| {
            use std::os::unix::fs::MetadataExt;
            m.is_dir() && m.uid() == uid && m.mode() & 0o077 == 0
        });
        if ours {
            // SAFETY: called from `main` before any other thread starts.
            unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
        }
    }
}

fn main() -> ExitCode {
    // Output piped into `head` and closed: end quietly, as Unix tools do,
    // instead of panicking in `println!` (Rust ignores SIGPIPE by default).
    #[cfg(unix)]
    // SAFETY: restoring a signal's default disposition before any thread
    // starts has no memory-safety requirement.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    if matches!(&cli.command, Command::Render(a) if a.device == "gpu") {
        private_runtime_dir();
    }
    let result = match cli.command {
        Command::Render(args) => render(args),
        Command::Experiment(e) => experiment::run(e),
        Command::Diff(args) => diff(args),
        Command::Compare(args) => compare::run(args),
        Command::Info(args) => info::run(args),
        Command::Animate(args) => animate::run(args),
        Command::Completions { shell } => {
            let mut cmd = <Cli as clap::CommandFactory>::command();
            clap_complete::generate(shell, &mut cmd, "lightmesh", &mut std::io::stdout());
            Ok(())
        }
        Command::Man => {
            let cmd = <Cli as clap::CommandFactory>::command();
            let mut out = Vec::new();
            clap_mangen::Man::new(cmd)
                .render(&mut out)
                .map_err(|e| CliError::Other(e.into()))
                .and_then(|()| {
                    use std::io::Write;
                    std::io::stdout()
                        .write_all(&out)
                        .map_err(|e| CliError::Other(e.into()))
                })
        }
        Command::Scenes => {
            for (name, about) in lightmesh_scene::BUILTINS {
                let animated = if lightmesh_scene::animations::ANIMATED.contains(name) {
                    format!(" (animated: `lightmesh animate {name}`)")
                } else {
                    String::new()
                };
                println!("{name:<10} {about}{animated}");
            }
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(CliError::Input(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
        Err(CliError::Other(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

#[derive(Serialize)]
struct Stats {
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
struct MeshStats {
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
struct AdaptiveSummary {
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
struct LevelStats {
    name: String,
    step: f32,
    k: f32,
    radius: f32,
    dims: [u32; 3],
}

#[derive(Serialize)]
struct MeshTimes {
    gather: f64,
    step3: f64,
    masks: f64,
    shading: f64,
}

#[derive(Serialize)]
struct PhaseTimes {
    load: f64,
    build: f64,
    render: f64,
    write: f64,
    total: f64,
}

#[derive(Serialize)]
struct RayStats {
    camera: u64,
    shadow: u64,
    reflection: u64,
    total: u64,
    shading_points: u64,
    mask: u64,
    visibility: u64,
    rays_per_second: f64,
}

/// Output size from the scene's camera and the optional overrides.
fn resolution(
    scene: &Scene,
    width: Option<u32>,
    height: Option<u32>,
) -> Result<(u32, u32), CliError> {
    for (flag, v) in [("--width", width), ("--height", height)] {
        if v == Some(0) {
            return Err(input(format!(
                "{flag} 0: an image needs at least one pixel on each side"
            )));
        }
    }
    let (cw, ch) = (scene.camera.width as f64, scene.camera.height as f64);
    let scaled = |v: u32, from: f64, to: f64| ((v as f64) * to / from).round().max(1.0) as u32;
    let (w, h) = match (width, height) {
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, scaled(w, cw, ch)),
        (None, Some(h)) => (scaled(h, ch, cw), h),
        (None, None) => (scene.camera.width, scene.camera.height),
    };
    lightmesh_core::scene::validate_resolution(w, h)
        .map_err(|e| input(format!("--width/--height: {}", e.message)))?;
    Ok((w, h))
}

/// `--light-radius`: checked and made the radius of every light (and the
/// scene's default).
fn set_light_radius(scene: &mut Scene, radius: Option<f32>) -> Result<Option<f32>, CliError> {
    if let Some(r) = radius {
        if !(r.is_finite() && r >= 0.0) {
            return Err(input(format!(
                "--light-radius: {r} is not a finite radius >= 0"
            )));
        }
        scene.soft_light_radius = Some(r);
        for l in &mut scene.lights {
            if !l.is_directional() {
                l.radius = Some(r);
            }
        }
    }
    Ok(radius)
}

/// The rayon pool of `--threads` (default: all cores).
fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool, CliError> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        if n == 0 || n > MAX_THREADS {
            return Err(input(format!("--threads: {n} is not in 1..={MAX_THREADS}")));
        }
        b = b.num_threads(n);
    }
    b.build().map_err(|e| CliError::Other(e.into()))
}

fn render(args: RenderArgs) -> Result<(), CliError> {
    let t_start = Instant::now();
    output::check_output_path(&args.output).map_err(input)?;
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
    let mut scene = args.load.load(&args.scene, args.quiet)?.scene;
    let gpu = args.device == "gpu";
    let (settings, notes) = args.shade.apply(&mut scene, &args.scene, gpu)?;
    print_notes(&notes, args.quiet);
    if args.cube_resolution.is_some() && !gpu {
        eprintln!("warning: --cube-resolution has no effect with --device cpu");
    }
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
    let (width, height) = (settings.width, settings.height);
    let t_load = t_start.elapsed();
    if args.device == "gpu" {
        return render_gpu(&args, &scene, &settings, t_start);
    }

    // Build the acceleration structure, and resolve the light mesh (its
    // masks are filled lazily while rendering).
    let t = Instant::now();
    let accel = pool.install(|| SceneAccel::build(&scene));
    let mesh = if settings.method.uses_mesh() {
        Some(LightMesh::for_scene(&scene).map_err(|e| {
            // Name the flag when a flag set the value.
            let flag = match e.path.as_str() {
                "light_mesh.step" if args.shade.mesh.mesh_step.is_some() => Some("--mesh-step"),
                "light_mesh.penumbra" if args.shade.mesh.penumbra.is_some() => Some("--penumbra"),
                _ => None,
            };
            match flag {
                Some(f) => input(format!("{f}: {}: {}", args.scene, e.message)),
                None => input(format!("{}: {e}", args.scene)),
            }
        })?)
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
                lightmesh_core::integrator::render_with(scene, accel, settings, mesh, rows_done)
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
    let (film, counts, lmm) = result.map_err(input)?;
    let t_render = t.elapsed();

    // Write.
    let t = Instant::now();
    let overflowed = film.pixels.iter().filter(|p| !p.is_finite()).count();
    if overflowed > 0 {
        eprintln!(
            "warning: {overflowed} pixels overflowed 32-bit radiance (a light very close to a surface, or very bright)"
        );
    }
    output::write_image(&film, &args.output)?;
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

fn mesh_stats(mesh: &LightMesh, s: &LmmStats, counts: &RayCounts) -> MeshStats {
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

fn print_summary(s: &Stats) {
    let t = &s.time_s;
    let r = &s.rays;
    println!(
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
    println!(
        "time: load {:.3} s, build {:.3} s, render {:.3} s, write {:.3} s, total {:.3} s",
        t.load, t.build, t.render, t.write, t.total
    );
    println!(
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
        println!(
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
        println!(
            "  shadow segments to lights: {} ({} from light points, {} from fallback points)",
            m.segments_to_lights,
            m.mask_segments,
            m.segments_to_lights - m.mask_segments
        );
        println!(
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
        println!(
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
            println!(
                "  adaptive: {} lattice(s) per level, {} weights; light points by lattice [{}], {} bytes of blocker distances",
                a.lattices_per_level,
                a.weights,
                points.join(", "),
                a.distance_bytes
            );
            println!(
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
    println!("wrote {}", s.output);
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    /// Every flag of every command (and subcommand) says what it does in
    /// `--help`.
    #[test]
    fn every_flag_has_a_description() {
        fn check(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            for arg in cmd.get_arguments() {
                let id = arg.get_id().as_str();
                if id == "help" || id == "version" || arg.is_hide_set() {
                    continue;
                }
                if arg.get_help().is_none() && arg.get_long_help().is_none() {
                    missing.push(format!("{path} --{id}"));
                }
            }
            for sub in cmd.get_subcommands() {
                check(sub, &format!("{path} {}", sub.get_name()), missing);
            }
        }
        let mut missing = Vec::new();
        check(&super::Cli::command(), "lightmesh", &mut missing);
        assert!(
            missing.is_empty(),
            "flags without a description: {missing:?}"
        );
    }
}
