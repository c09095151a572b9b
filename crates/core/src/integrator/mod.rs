//! The integrators: Whitted's backward recursive ray tracer with the exact
//! shading model of `assets/reference/scenes/README.md`, and three ways to get its direct
//! light ([`Method`]): RRTA's sharp shadows (formula 1), and the light mesh
//! method LMM (steps 1-6, formula 2) with its preview variant LMM1 (no step 3).
//! Every shading point, primary or reached by a mirror, uses the chosen method.

use glam::Vec3;

use crate::accel::{Accelerator, ShadowHint};
use crate::error::ValidationError;
use crate::geometry::Ray;
use crate::lightmesh::{Candidate, Finger, LightMesh};
use crate::scene::Scene;

mod adaptive;
mod light_terms;
mod lmm;
mod reference;
mod render;
pub(crate) mod shading;

pub use adaptive::AdaptiveStats;
pub use light_terms::{
    LANES, LightArrays, LightTerms, light_terms, light_terms_portable, weighted_sum,
};
pub use lmm::{LmmStats, LmmTimes, UPDATE_MAX};
pub use reference::sample_grid;
pub use render::{Region, RenderOptions, RenderOutput, render, render_with};
pub use shading::{
    ShadingPoint, light_radiance, light_segment, light_term, phong_lobe, reflectance,
};

use lmm::{Groups, RecentNeighbourhoods};

/// How direct light is computed at a shading point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Method {
    /// Formula (1): one shadow segment per light; sharp shadows.
    #[default]
    Rrta,
    /// The light mesh method, steps 1-6 and formula (2): soft shadows.
    Lmm,
    /// LMM without step 3 (no segments from the shading point to light
    /// points): a cheaper preview that can leak light through thin walls.
    Lmm1,
    /// Ground truth for soft shadows: each point light becomes a sphere of
    /// its radius ([`Scene::light_radius`]) and direct light is the integral of
    /// `assets/reference/scenes/README.md` ("Soft-shadow ground truth"), estimated with
    /// `samples` stratified directions per light and shading point.
    Reference {
        /// Stratified directions per light and shading point, in
        /// `1..=`[`MAX_LIGHT_SAMPLES`] (a perfect square stratifies best).
        samples: u32,
    },
}

/// Default samples per light and shading point of [`Method::Reference`].
pub const DEFAULT_LIGHT_SAMPLES: u32 = 64;

impl Method {
    /// The paper's three methods (the reference, with its sample count, is
    /// apart).
    pub const ALL: [Method; 3] = [Method::Rrta, Method::Lmm, Method::Lmm1];

    /// The method's name on the command line and in reports: `rrta`, `lmm`,
    /// `lmm1` or `reference` (what [`str::parse`] reads back).
    pub fn name(self) -> &'static str {
        match self {
            Method::Rrta => "rrta",
            Method::Lmm => "lmm",
            Method::Lmm1 => "lmm1",
            Method::Reference { .. } => "reference",
        }
    }

    /// Whether the method reads a [`LightMesh`] (LMM and LMM1), which
    /// [`render_with`] then needs in its options.
    pub fn uses_mesh(self) -> bool {
        matches!(self, Method::Lmm | Method::Lmm1)
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "reference" {
            return Ok(Method::Reference {
                samples: DEFAULT_LIGHT_SAMPLES,
            });
        }
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("unknown method '{s}' (rrta, lmm, lmm1 or reference)"))
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Settings of one render; they travel as a value, never as globals. The
/// image's size is the scene camera's ([`Camera::width`](crate::camera::Camera::width)
/// and `height`), its one place: to render another size, render a scene whose
/// camera has it.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// Samples per pixel: a perfect square `n * n` (stratified `n x n` grid of
    /// sub-pixel positions); 1 = the pixel centre.
    pub spp: u32,
    /// How direct light is computed at every shading point.
    pub method: Method,
}

impl Default for RenderSettings {
    /// One sample per pixel, RRTA.
    fn default() -> Self {
        Self::new(Method::Rrta, 1)
    }
}

impl RenderSettings {
    /// `method` at `spp` samples per pixel.
    pub fn new(method: Method, spp: u32) -> Self {
        Self { spp, method }
    }

    /// Side `n` of the `n x n` sample grid.
    pub fn spp_side(&self) -> Result<u32, ValidationError> {
        square_side(self.spp, "spp")
    }

    /// Checks that `spp` is a square in 1..=4096 and that a reference
    /// method's samples are in 1..=[`MAX_LIGHT_SAMPLES`]; the error names the
    /// setting. (The resolution is the camera's, which
    /// [`Scene::validate`](crate::scene::Scene::validate) checks.)
    pub fn validate(&self) -> Result<(), ValidationError> {
        if let Method::Reference { samples } = self.method {
            if !(1..=MAX_LIGHT_SAMPLES).contains(&samples) {
                return Err(ValidationError {
                    path: "light-samples".into(),
                    message: format!("{samples} samples is not in 1..={MAX_LIGHT_SAMPLES}"),
                });
            }
        }
        self.spp_side().map(|_| ())
    }
}

/// Most samples per light and shading point of [`Method::Reference`].
pub const MAX_LIGHT_SAMPLES: u32 = 4096;

/// `n` for a count of `n x n` stratified samples, `n` in 1..=64.
fn square_side(count: u32, path: &str) -> Result<u32, ValidationError> {
    let n = (count as f64).sqrt().round() as u32;
    if count == 0 || n > 64 || n * n != count {
        return Err(ValidationError {
            path: path.into(),
            message: format!(
                "{count} is not a square number of samples in 1..=4096 (1, 4, 9, 16, ...)"
            ),
        });
    }
    Ok(n)
}

/// Ray counts of a render, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounts {
    /// Camera rays: `width * height * spp`.
    pub camera: u64,
    /// Shadow segments from shading points to lights (formula 1: every RRTA
    /// point, and LMM's fallback points).
    pub shadow: u64,
    /// Rays reflected by mirrors (materials with a reflectance), below the
    /// scene's `max_depth`.
    pub reflection: u64,
    /// Surface points shaded (camera and reflection rays that hit something).
    pub shading_points: u64,
    /// Shadow segments from light points to lights (mask evaluation).
    pub mask: u64,
    /// LMM's step-3 segments from shading points to light points.
    pub visibility: u64,
}

impl RayCounts {
    /// Every ray and segment traced (`shading_points`, which are not rays,
    /// left out).
    pub fn total(&self) -> u64 {
        self.camera + self.shadow + self.reflection + self.mask + self.visibility
    }

    /// Shadow segments of every kind that end at a light.
    pub fn to_lights(&self) -> u64 {
        self.shadow + self.mask
    }
}

impl std::ops::Add for RayCounts {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            camera: self.camera + o.camera,
            shadow: self.shadow + o.shadow,
            reflection: self.reflection + o.reflection,
            shading_points: self.shading_points + o.shading_points,
            mask: self.mask + o.mask,
            visibility: self.visibility + o.visibility,
        }
    }
}

/// Side of the square tiles a worker renders in turn, and height of the
/// bands of rows that workers take.
const TILE: usize = 8;

/// One worker's scratch space and counters (a worker shades one band of
/// rows, tile by tile). [`render_with`] keeps one per band; a caller of
/// [`Whitted::radiance_in`] or [`Whitted::direct_light`] keeps one per
/// thread, starting from `Worker::default()`.
#[derive(Default)]
pub struct Worker {
    /// Whether the last camera ray hit the scene (for the film's alpha).
    pub primary_hit: bool,
    /// The albedo, shading normal and distance of what the last camera ray
    /// hit (zero, zero and infinity if nothing), for the film's
    /// [`Aovs`](crate::film::Aovs).
    pub(crate) primary: (Vec3, Vec3, f32),
    /// Rays traced by this worker so far, by kind.
    pub counts: RayCounts,
    /// LMM statistics of this worker's shading points so far (its `time`
    /// and `mesh` are filled in by the render, not here).
    pub lmm: LmmStats,
    candidates: Vec<Candidate>,
    /// Light points around recent shading points, per recursion depth
    /// (neighbouring pixels' points, and their mirror images, are close).
    near: Vec<RecentNeighbourhoods>,
    /// Per light, what last blocked a shadow segment of this worker
    /// ([`Accelerator::occluded_hinted`]): neighbouring pixels' segments to a
    /// light are often blocked by the same object.
    hints: Vec<ShadowHint>,
    /// Recursion depth of the shading point being lit.
    depth: usize,
    /// Seed of the current camera sample (the reference method's samples
    /// depend on it and on the depth and light only, not on the thread).
    /// Set it before each camera sample for images independent of the
    /// order of shading.
    pub seed: u64,
    /// The camera sample's place `[sx, sy]` in its pixel's `n x n` grid,
    /// and `n`: the adaptive mesh's sphere samples of a pixel's camera
    /// samples interleave, so that together they stratify the sphere
    /// `n` times finer.
    pub(crate) stratum: [u32; 3],
    /// The spacing of camera samples on the surface at the current shading
    /// point (from `Whitted::sample_angle`; 0 where unknown).
    pub(crate) footprint: f32,
    /// The camera ray's path length to the mirror the current ray left.
    path_to_mirror: f32,
    /// Where this worker's last mask lookup went in the mesh's tree.
    finger: Finger,
    /// The adaptive mesh's scratch space.
    adaptive: adaptive::Scratch,
    /// The current shading point's candidates grouped by mask (LMM; LMM1
    /// keeps them in `near`).
    groups: Groups,
    /// `Q(i, P)` of every light at the current shading point, and `V(i, P)`
    /// (RRTA).
    q: LightTerms,
    visible: Vec<f32>,
    tick: u32,
    timed_points: u64,
    /// Nanoseconds on timed points: gather, step 3, lookups + formula.
    timed_ns: [u64; 3],
    mask_ns: u64,
}

impl Worker {
    /// Seed of the sphere-light samples of light `li` at the current shading
    /// point: a function of the camera sample, the depth and the light.
    fn sample_seed(&self, li: usize) -> u64 {
        self.seed
            ^ (li as u64).wrapping_mul(0xA24B_AED4_963E_E407)
            ^ (self.depth as u64 + 1).wrapping_mul(0x9FB2_1C65_1E98_DF25)
    }

    fn absorb(&mut self, o: &Worker) {
        self.counts = self.counts + o.counts;
        self.lmm.merge(&o.lmm);
        self.timed_points += o.timed_points;
        for k in 0..3 {
            self.timed_ns[k] += o.timed_ns[k];
        }
        self.mask_ns += o.mask_ns;
    }

    fn times(&self) -> LmmTimes {
        let scale = if self.timed_points == 0 {
            0.0
        } else {
            self.lmm.shading_points as f64 / self.timed_points as f64 * 1e-9
        };
        LmmTimes {
            gather: self.timed_ns[0] as f64 * scale,
            visibility: self.timed_ns[1] as f64 * scale,
            masks: self.mask_ns as f64 * 1e-9,
            shading: self.timed_ns[2] as f64 * scale,
        }
    }
}

/// The Whitted tracer over any accelerator, with the direct light of
/// `method`: the per-ray layer under [`render`], for tracing rays of one's
/// own (one [`Worker`] per thread).
pub struct Whitted<'a, A: Accelerator> {
    /// The scene whose materials, lights and camera are shaded.
    pub scene: &'a Scene,
    /// The acceleration structure over `scene`'s objects (the same
    /// transforms), for closest hits and shadow segments.
    pub accel: &'a A,
    /// How direct light is computed.
    pub method: Method,
    /// The light mesh, for LMM and LMM1.
    pub mesh: Option<&'a LightMesh>,
    lights: LightArrays,
    /// [`Scene::light_radii`].
    radii: Vec<f32>,
    /// [`adaptive::hard_lights`] of `radii`.
    hard: Vec<u64>,
    /// The angle between neighbouring camera samples (0: unknown). The
    /// adaptive mesh lights a camera ray's point from lattices no finer
    /// than the samples' spacing there (the worker's footprint).
    pub(crate) sample_angle: f32,
}

impl<'a, A: Accelerator> Whitted<'a, A> {
    /// RRTA.
    pub fn new(scene: &'a Scene, accel: &'a A) -> Self {
        Self::with_method(scene, accel, Method::Rrta, None)
    }

    /// `method` over `mesh`; LMM and LMM1 need a mesh built for this scene's
    /// lights.
    pub fn with_method(
        scene: &'a Scene,
        accel: &'a A,
        method: Method,
        mesh: Option<&'a LightMesh>,
    ) -> Self {
        assert!(
            !method.uses_mesh() || mesh.is_some_and(|m| m.lights() == scene.lights.len()),
            "{method} needs a light mesh over the scene's {} lights",
            scene.lights.len()
        );
        let radii = scene.light_radii();
        Self {
            scene,
            accel,
            method,
            mesh,
            lights: LightArrays::new(&scene.lights),
            hard: adaptive::hard_lights(&radii),
            radii,
            sample_angle: 0.0,
        }
    }

    /// Direct light at `sp` by the tracer's method (at the worker's depth
    /// and camera sample: [`Worker::seed`] and its place in the pixel).
    pub fn direct_light(&self, sp: &ShadingPoint, w: &mut Worker) -> Vec3 {
        match (self.method, self.mesh) {
            (Method::Lmm | Method::Lmm1, Some(mesh)) if mesh.is_adaptive() => {
                self.direct_adaptive(mesh, sp, w)
            }
            (Method::Lmm | Method::Lmm1, Some(mesh)) => self.direct_lmm(mesh, sp, w),
            (Method::Reference { samples }, _) => self.direct_reference(sp, samples, w),
            _ => self.direct_in(sp, w),
        }
    }

    /// Radiance along `ray` at recursion level `depth` (0 = camera ray).
    pub fn radiance_in(&self, ray: &Ray, depth: u32, w: &mut Worker) -> Vec3 {
        let found = self.accel.intersect(ray, f32::INFINITY);
        if depth == 0 {
            w.primary_hit = found.is_some();
            w.primary = (Vec3::ZERO, Vec3::ZERO, f32::INFINITY);
        }
        let Some(hit) = found else {
            return self.scene.background;
        };
        w.counts.shading_points += 1;
        w.depth = depth as usize;
        let sp = self.shading_point(ray, &hit);
        if depth == 0 {
            w.primary = (sp.albedo, sp.n, hit.t);
        }
        // How far apart neighbouring camera samples land here: their
        // angle times the path's length (through flat mirrors; a curved one
        // spreads them more, and more samples than needed are taken).
        let path = if depth == 0 {
            hit.t
        } else {
            w.path_to_mirror + hit.t
        };
        let cos = sp.n_geom.dot(-ray.d).abs().max(0.25);
        w.footprint = path * self.sample_angle / cos;
        let mut l = self.direct_light(&sp, w);
        let kr = self.scene.materials[sp.material as usize].kr;
        if kr > 0.0 && depth + 1 < self.scene.max_depth {
            w.counts.reflection += 1;
            w.path_to_mirror = path;
            let reflected = sp.spawn_ray(sp.rv);
            l += self.radiance_in(&reflected, depth + 1, w) * kr;
        }
        l
    }

    /// [`Whitted::radiance_in`] with fresh scratch space, adding to `counts`.
    pub fn radiance(&self, ray: &Ray, depth: u32, counts: &mut RayCounts) -> Vec3 {
        let mut w = Worker::default();
        let l = self.radiance_in(ray, depth, &mut w);
        *counts = *counts + w.counts;
        l
    }
}
