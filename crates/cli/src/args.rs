//! The flags several commands share: how a scene is loaded (`LoadArgs`),
//! shaded (`ShadeArgs`: resolution, samples, method, light radius) and
//! meshed (`MeshArgs`), which method the flags imply, and worker threads.

use clap::Args;
use lightmesh_core::error::ValidationError;
use lightmesh_core::lightmesh::MeshParam;
use lightmesh_core::prelude::*;

use crate::{CliError, input};

/// How a scene is rendered: resolution, samples, method and light mesh,
/// shared by `render` and `animate`.
#[derive(Args)]
pub(crate) struct ShadeArgs {
    /// Image width in pixels (default: the scene's; with only --width, the height keeps the aspect ratio).
    #[arg(long)]
    pub(crate) width: Option<u32>,
    /// Image height in pixels (default: the scene's; with only --height, the width keeps the aspect ratio).
    #[arg(long)]
    pub(crate) height: Option<u32>,
    /// Samples per pixel: a square number n*n, traced on a stratified n x n grid.
    #[arg(long, default_value_t = 1)]
    pub(crate) spp: u32,
    /// Direct light: rrta (sharp shadows, formula 1), lmm (light mesh soft shadows,
    /// formula 2), lmm1 (lmm without step 3: faster, may leak through thin walls),
    /// reference (sphere lights integrated by Monte Carlo: the soft-shadow ground truth).
    /// Default rrta; a light mesh flag or --light-radius implies lmm, --light-samples
    /// reference, --device gpu lmm1.
    #[arg(long)]
    pub(crate) method: Option<Method>,
    /// Reference method: stratified samples per light and shading point, 1 to 4096 (a
    /// square n*n is an n x n grid, others the nearest divisor pair: 8 = 4 x 2; default
    /// 64).
    #[arg(long)]
    pub(crate) light_samples: Option<u32>,
    /// Radius of every light's sphere (default: each light's own, else the scene's
    /// soft_light_radius, else the median object size / 16); 0 = true points, sharp
    /// shadows. With --mesh-adaptive off and no mesh flag, the mesh radius r = 0.3 R.
    #[arg(long, value_name = "R", allow_negative_numbers = true)]
    pub(crate) light_radius: Option<f32>,
    #[command(flatten)]
    pub(crate) mesh: MeshArgs,
}

impl ShadeArgs {
    /// The method the flags ask for, and a note or warnings on the flags
    /// it does not use: with no `--method`, a light mesh flag or
    /// `--light-radius` implies lmm, `--light-samples` reference and
    /// `--device gpu` lmm1 (`gpu`).
    pub(crate) fn method(&self, gpu: bool) -> (Method, Vec<String>) {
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
    pub(crate) fn apply(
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
        let settings = RenderSettings::new(method, self.spp);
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
pub(crate) fn apply_light_radius(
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

/// How a scene file is read: the camera to use, glTF light units.
#[derive(Args, Clone, Debug, Default)]
pub(crate) struct LoadArgs {
    /// The camera to render through, by name, among a glTF file's cameras (default: the first).
    #[arg(long)]
    pub(crate) camera: Option<String>,
    /// How glTF light intensities become W/sr: auto (Blender's convention for files Blender
    /// wrote, else photometric), photometric (cd / 683), blender, raw.
    #[arg(long, default_value = "auto", value_parser = |s: &str| s.parse::<lightmesh_scene::LightUnits>())]
    pub(crate) light_units: lightmesh_scene::LightUnits,
    /// Put a white ground under the scene (ten times its size, at its lowest point), so that
    /// a lone model shows its shadow.
    #[arg(long)]
    pub(crate) ground: bool,
}

impl LoadArgs {
    pub(crate) fn options(&self) -> lightmesh_scene::LoadOptions {
        lightmesh_scene::LoadOptions {
            camera: self.camera.clone(),
            import: lightmesh_scene::ImportOptions {
                light_units: self.light_units,
            },
        }
    }

    /// Loads `scene` (a file or a built-in), printing the loaders' warnings
    /// and (unless `quiet`) notes on stderr.
    pub(crate) fn load(
        &self,
        scene: &str,
        quiet: bool,
    ) -> Result<lightmesh_scene::Loaded, CliError> {
        let mut loaded = lightmesh_scene::resolve_with(scene, &self.options()).map_err(input)?;
        if self.ground {
            let s = &mut loaded.scene;
            let bounds = s.bounds();
            lightmesh_scene::import::add_ground(&mut s.objects, &mut s.materials, bounds);
            loaded.notes.push(format!(
                "--ground: a white ground at y = {}",
                if bounds.min.y.is_finite() {
                    bounds.min.y
                } else {
                    0.0
                }
            ));
        }
        for n in loaded.notes.iter().filter(|_| !quiet) {
            eprintln!("note: {n}");
        }
        for w in &loaded.warnings {
            eprintln!("warning: {w}");
        }
        Ok(loaded)
    }
}

/// Light mesh parameters; each overrides the scene file's `[light_mesh]`.
#[derive(Args)]
pub(crate) struct MeshArgs {
    /// Light mesh step h, in scene units (default: the median object size / 16).
    #[arg(
        long,
        value_name = "H",
        conflicts_with = "penumbra",
        allow_negative_numbers = true
    )]
    pub(crate) mesh_step: Option<f32>,
    /// Interpolation factor kI: light points within r = h * kI are averaged (default 2).
    #[arg(long, value_name = "KI", allow_negative_numbers = true)]
    pub(crate) mesh_k: Option<f32>,
    /// Penumbra width instead of a step: r = width / 2, h = r / kI.
    #[arg(long, value_name = "WIDTH", allow_negative_numbers = true)]
    pub(crate) penumbra: Option<f32>,
    /// on (default): penumbrae as wide as the lights' spheres cast them, from
    /// a pyramid of lattices h, 2h, 4h, ...; off: the paper's method, a box
    /// average over r = h * kI everywhere.
    #[arg(long, value_name = "on|off", value_parser = parse_on_off)]
    pub(crate) mesh_adaptive: Option<bool>,
    /// Lattices per level of the adaptive mesh (default: enough for the
    /// largest light's widest penumbra).
    #[arg(long, value_name = "N")]
    pub(crate) mesh_levels: Option<u32>,
    /// Weights of the adaptive mesh's light points: smooth (default) or box.
    #[arg(long, value_name = "smooth|box")]
    pub(crate) mesh_weights: Option<lightmesh_core::lightmesh::MeshWeights>,
}

pub(crate) fn parse_on_off(s: &str) -> Result<bool, String> {
    match s {
        "on" => Ok(true),
        "off" => Ok(false),
        _ => Err(format!("'{s}' is not on or off")),
    }
}

impl MeshArgs {
    /// The first light mesh flag given, if any.
    pub(crate) fn given(&self) -> Option<&'static str> {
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

    /// The flag that set the value `e` is about, if a flag did: the one
    /// place where light mesh errors are mapped to flags.
    pub(crate) fn flag_of(&self, e: &ValidationError) -> Option<&'static str> {
        let (given, flag) = match MeshParam::of(e)? {
            MeshParam::Step => (self.mesh_step.is_some(), "--mesh-step"),
            MeshParam::K => (self.mesh_k.is_some(), "--mesh-k"),
            MeshParam::Penumbra => (self.penumbra.is_some(), "--penumbra"),
            MeshParam::Levels => (self.mesh_levels.is_some(), "--mesh-levels"),
            MeshParam::Bounds => (false, ""),
        };
        given.then_some(flag)
    }

    /// Applies the overrides to `scene`'s light mesh settings; a bad value is an
    /// input error naming its flag.
    pub(crate) fn apply(&self, scene: &mut Scene) -> Result<(), String> {
        let alone = LightMeshSettings {
            step: self.mesh_step,
            k: self.mesh_k,
            penumbra: self.penumbra,
            levels: self.mesh_levels,
            ..Default::default()
        };
        alone.validate().map_err(|e| {
            // Every value checked here came from a flag.
            let flag = self.flag_of(&e).unwrap_or("--penumbra");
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

/// Largest `--threads` accepted.
pub(crate) const MAX_THREADS: usize = 1024;

/// Output size from the scene's camera and the optional overrides.
pub(crate) fn resolution(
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
pub(crate) fn set_light_radius(
    scene: &mut Scene,
    radius: Option<f32>,
) -> Result<Option<f32>, CliError> {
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
pub(crate) fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool, CliError> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        if n == 0 || n > MAX_THREADS {
            return Err(input(format!("--threads: {n} is not in 1..={MAX_THREADS}")));
        }
        b = b.num_threads(n);
    }
    b.build().map_err(|e| CliError::Other(e.into()))
}

/// Where a render runs, and the GPU's settings (`render` and `animate`).
#[derive(Args, Clone, Debug)]
pub(crate) struct GpuArgs {
    /// Where to render: cpu, or gpu (a Vulkan device through wgpu, one sample per pixel):
    /// lmm1 and lmm (depth cube maps or rays fill the light mesh; step 3 by rays), rrta
    /// and reference (rays through the BVH); all follow mirrors.
    #[arg(long, default_value = "cpu", value_parser = ["cpu", "gpu"])]
    pub(crate) device: String,
    /// --device gpu: side of each depth cube-map face, in texels (default 1024).
    #[arg(long)]
    pub(crate) cube_resolution: Option<u32>,
    /// --device gpu --method lmm1: where the masks come from: depth-maps (the paper's
    /// cube maps: fast on a GPU, within a texel of the CPU's) or rays (shadow segments
    /// through the BVH: the CPU's masks bit for bit).
    #[arg(long, value_parser = ["depth-maps", "rays"])]
    pub(crate) gpu_masks: Option<String>,
}

impl GpuArgs {
    /// Whether `--device gpu` was asked for.
    pub(crate) fn on_gpu(&self) -> bool {
        self.device == "gpu"
    }

    /// Warnings for the GPU flags given with `--device cpu`.
    pub(crate) fn warn_unused(&self) {
        if self.on_gpu() {
            return;
        }
        if self.cube_resolution.is_some() {
            eprintln!("warning: --cube-resolution has no effect with --device cpu");
        }
        if self.gpu_masks.is_some() {
            eprintln!("warning: --gpu-masks has no effect with --device cpu");
        }
    }

    /// The GPU renderer for `scene` with `settings` (LMM1 or RRTA, one
    /// sample per pixel), its notes printed; errors name `path`.
    pub(crate) fn renderer(
        &self,
        scene: &Scene,
        settings: &RenderSettings,
        path: &str,
    ) -> Result<lightmesh_gpu::GpuRenderer, CliError> {
        let method = gpu_method(settings.method);
        if settings.spp != 1 {
            return Err(input(format!(
                "--device gpu traces one ray per pixel centre (asked for --spp {})",
                settings.spp
            )));
        }
        let cube_resolution = self
            .cube_resolution
            .unwrap_or(lightmesh_gpu::GpuSettings::default().cube_resolution);
        if cube_resolution == 0 || cube_resolution > 16_384 {
            return Err(input(format!(
                "--cube-resolution: {cube_resolution} is not in 1..=16384"
            )));
        }
        for n in lightmesh_gpu::notes(scene, method) {
            eprintln!("note: {n}");
        }
        let masks = match self.gpu_masks.as_deref() {
            Some("rays") => lightmesh_gpu::Masks::Rays,
            _ => lightmesh_gpu::Masks::DepthMaps,
        };
        if self.gpu_masks.is_some() && method.rays_only() {
            eprintln!(
                "warning: --gpu-masks has no effect with --method {} (no light mesh)",
                settings.method
            );
        }
        let gpu_settings = lightmesh_gpu::GpuSettings {
            method,
            masks,
            cube_resolution,
            ..Default::default()
        };
        lightmesh_gpu::GpuRenderer::new(scene, gpu_settings).map_err(|e| match e {
            lightmesh_gpu::GpuError::Scene(v) => input(format!("{path}: {v}")),
            lightmesh_gpu::GpuError::Unsupported(_) | lightmesh_gpu::GpuError::TooLarge(_) => {
                input(format!("{path}: {e}"))
            }
            other => CliError::Other(anyhow::anyhow!("{other}")),
        })
    }
}

/// How the rendered radiance is developed into the output image.
#[derive(Args, Clone, Copy, Debug)]
pub(crate) struct DevelopArgs {
    /// Exposure in photographic stops: every pixel times 2^STOPS (PNG and EXR alike).
    #[arg(
        long,
        value_name = "STOPS",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub(crate) exposure: f32,
    /// How a PNG maps radiance above 1: clamp (the default, the scenes README's encoding)
    /// or aces (a filmic curve whose highlights roll off). EXR stays linear.
    #[arg(long, value_name = "clamp|aces", default_value = "clamp")]
    pub(crate) tonemap: lightmesh_core::film::ToneMap,
    /// Write an alpha channel: the share of each pixel's camera samples that hit the scene
    /// (EXR premultiplied RGBA, PNG straight RGBA; the background taken out where they
    /// missed).
    #[arg(long)]
    pub(crate) alpha: bool,
}

impl DevelopArgs {
    /// Checks the values before anything is rendered.
    pub(crate) fn check(&self) -> Result<(), CliError> {
        if !(self.exposure.is_finite() && self.exposure.abs() <= 64.0) {
            return Err(input(format!(
                "--exposure: {} is not a number of stops in -64..=64",
                self.exposure
            )));
        }
        Ok(())
    }

    /// `film` developed for `path`: exposure for every format, the tone
    /// map for PNG only (EXR keeps linear radiance).
    pub(crate) fn apply(&self, film: &mut lightmesh_core::film::Film, path: &std::path::Path) {
        let png = crate::output::Format::from_path(path) == Some(crate::output::Format::Png);
        let tone = if png {
            self.tonemap
        } else {
            lightmesh_core::film::ToneMap::Clamp
        };
        if self.exposure != 0.0 || tone != lightmesh_core::film::ToneMap::Clamp {
            film.develop(self.exposure, tone);
        }
    }

    /// Writes `film` (developed) to `path`, with alpha if asked for;
    /// `background` is the scene's, developed as the film is before it is
    /// taken out of the colours of pixels whose samples missed.
    pub(crate) fn write(
        &self,
        film: &mut lightmesh_core::film::Film,
        path: &std::path::Path,
        background: lightmesh_core::glam::Vec3,
    ) -> Result<(), CliError> {
        self.apply(film, path);
        if film.aovs.is_some() {
            let bg = self.alpha.then(|| {
                let mut bg = lightmesh_core::film::Film::new(1, 1);
                bg.pixels[0] = background;
                self.apply(&mut bg, path);
                bg.pixels[0]
            });
            crate::output::write_exr_layers(film, path, bg)?;
        } else if self.alpha {
            let mut bg = lightmesh_core::film::Film::new(1, 1);
            bg.pixels[0] = background;
            self.apply(&mut bg, path);
            crate::output::write_image_alpha(film, path, bg.pixels[0])?;
        } else {
            crate::output::write_image(film, path)?;
        }
        Ok(())
    }
}

/// The GPU's name for `method`: every method has one.
pub(crate) fn gpu_method(method: Method) -> lightmesh_gpu::GpuMethod {
    match method {
        Method::Lmm1 => lightmesh_gpu::GpuMethod::Lmm1,
        Method::Lmm => lightmesh_gpu::GpuMethod::Lmm,
        Method::Rrta => lightmesh_gpu::GpuMethod::Rrta,
        Method::Reference { samples } => lightmesh_gpu::GpuMethod::Reference { samples },
    }
}
