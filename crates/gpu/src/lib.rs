//! # lightmesh-gpu
//!
//! Rendering on a Vulkan device with wgpu: the paper's LMM1 (the light mesh
//! method without step 3) after its "GPU implementation" (`docs/PAPER.md`),
//! and RRTA, both with the scene's BVH traversed in a compute shader
//! (`shaders/trace.wgsl`, over the structure the CPU builds: [`bvh`]). The
//! CPU's renderer (`lightmesh_core::integrator`) is the oracle: the same
//! camera rays, the same lattice (the paper's mesh,
//! [`lightmesh_core::lightmesh::Lattice::paper_for_scene`]: the adaptive
//! mesh's penumbrae from the lights' sizes are CPU-only for now), the same
//! steps 1-2 and the same `Q(i, P)`. `docs/GPU.md` describes the pipeline,
//! the bias policy, the storage layout, the traversal and the limits.
//!
//! [`GpuSettings::method`] picks:
//! - [`GpuMethod::Lmm1`], each frame:
//!   1. **G-buffer**: the scene is rasterised from the camera into a
//!      visibility buffer (object, triangle); a compute pass rebuilds each
//!      pixel's shading point exactly as the CPU does (with
//!      [`Masks::Rays`], the camera rays are traced instead).
//!   2. **Touch**: each shading point gathers its light points (steps 1-2)
//!      and allocates the 4x4x4-cell bricks that hold them (a brick table
//!      over each level's brick grid, a pool filled by an atomic counter).
//!   3. **Fill**: with [`Masks::DepthMaps`], per batch of lights, a depth
//!      cube map per point or spot light (an orthographic map per
//!      directional light) stores the distance to the light, and a compute
//!      pass sets the batch's bits of every light point of the allocated
//!      bricks (`ceil(nL / 32)` words per point); with [`Masks::Rays`], one
//!      pass traces a shadow segment per light point and light.
//!   4. **Shade**: formula (2), regrouped as `sum_i (c_i / m) Q(i, P)`;
//!      where no light point remains (m = 0) formula (1), with `V(i, P)`
//!      from the depth maps (or shadow segments).
//! - [`GpuMethod::Lmm`]: the same with step 3, a segment from each shading
//!   point to each of its candidate light points through the BVH.
//! - [`GpuMethod::Rrta`]: one pass traces per pixel the camera ray, a
//!   shadow segment per light and the mirror reflections to the scene's
//!   `max_depth`.
//! - [`GpuMethod::Reference`]: the same pass with sphere lights sampled as
//!   the CPU's reference method samples them (the same seeds).
//!
//! Both follow mirror reflections through the BVH, to the scene's
//! `max_depth`, as the CPU does. [`notes`] says what still differs from the
//! CPU. [`GpuTracer`] traces lists of rays, for tests and benchmarks.

pub mod bvh;
pub mod geometry;
pub mod layout;
pub mod mirror;
mod renderer;
mod tracer;

pub use renderer::{GpuRenderer, PointMask};
pub use tracer::GpuTracer;

use lightmesh_core::scene::{Scene, ValidationError};

/// The WGSL of the raster pipelines: `shaders/common.wgsl` then
/// `shaders/raster.wgsl`.
pub const RASTER_WGSL: &str = concat!(
    include_str!("../shaders/common.wgsl"),
    include_str!("../shaders/raster.wgsl")
);

/// The WGSL of the compute passes: `shaders/common.wgsl`,
/// `shaders/trace.wgsl` (the BVH traversal), `shaders/lmm1.wgsl`,
/// `shaders/masks.wgsl` (masks by rays, and carried across frames) and
/// `shaders/rrta.wgsl`.
pub const LMM1_WGSL: &str = concat!(
    include_str!("../shaders/common.wgsl"),
    include_str!("../shaders/trace.wgsl"),
    include_str!("../shaders/lmm1.wgsl"),
    include_str!("../shaders/masks.wgsl"),
    include_str!("../shaders/rrta.wgsl")
);

/// The WGSL of [`GpuTracer`]'s kernels: `shaders/common.wgsl`,
/// `shaders/trace.wgsl` and `shaders/trace_rays.wgsl`.
pub const TRACE_RAYS_WGSL: &str = concat!(
    include_str!("../shaders/common.wgsl"),
    include_str!("../shaders/trace.wgsl"),
    include_str!("../shaders/trace_rays.wgsl")
);

/// What a [`GpuRenderer`] computes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GpuMethod {
    /// The paper's LMM1: the light mesh filled from depth maps (or rays),
    /// formula (2).
    #[default]
    Lmm1,
    /// LMM: LMM1 with step 3, each candidate light point kept only if the
    /// segment from the shading point to it is free (traced through the
    /// BVH, as the CPU's LMM traces it).
    Lmm,
    /// RRTA by rays through the BVH: formula (1) with a shadow segment per
    /// light, and mirrors followed to the scene's max depth.
    Rrta,
    /// The reference method: each light a sphere of its radius
    /// (`Scene::light_radii`), `samples` stratified shadow segments into its
    /// cone per shading point, seeded per pixel, depth and light exactly as
    /// the CPU seeds them; otherwise as RRTA.
    Reference {
        /// Samples per light and shading point.
        samples: u32,
    },
}

impl GpuMethod {
    /// Whether the frame is the one pass of rays (RRTA, the reference), with
    /// no light mesh.
    pub fn rays_only(self) -> bool {
        matches!(self, GpuMethod::Rrta | GpuMethod::Reference { .. })
    }
}

/// Where LMM1's masks `V(i, x)` come from on the GPU.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Masks {
    /// The paper's depth cube maps, one per light (docs/GPU.md's bias
    /// policy): fast on a GPU, within a texel of the CPU's bits.
    #[default]
    DepthMaps,
    /// A shadow segment per light point and light through the BVH, as the
    /// CPU traces them (and formula (1) at fallback points by shadow
    /// segments, as the CPU's step 6).
    Rays,
}

/// Settings of a [`GpuRenderer`]; they travel as a value.
#[derive(Clone, Debug, PartialEq)]
pub struct GpuSettings {
    /// The method.
    pub method: GpuMethod,
    /// LMM1's masks: depth maps or rays.
    pub masks: Masks,
    /// Side of each cube-map face (and of a directional light's map), texels.
    pub cube_resolution: u32,
    /// Bytes of depth maps held at once: the lights of a batch are at most
    /// what fits (a power of two, at most 32).
    pub batch_bytes: u64,
    /// Most bytes of the brick pool (also bounded by the adapter's largest
    /// storage binding).
    pub max_pool_bytes: u64,
    /// Formula (1) with depth-map shadows at every shading point instead of
    /// LMM1: sharp shadows, no light mesh (for tests of the bias policy).
    pub shadow_maps_only: bool,
    /// Time the GPU phases with timestamp queries where the adapter has
    /// them and is a GPU (else, and when false, by the CPU clock around
    /// each phase: on lavapipe, a CPU device, the timestamps are wrong).
    pub timestamps: bool,
    /// With masks by rays, keep the light mesh from one frame to the next
    /// (the paper's "Dynamic scenes"): the next frame retraces only the
    /// bits of moved lights and those whose segments a moved object may
    /// cross, and fills only the bricks it newly needs. The pixels are
    /// those of a fresh mesh, bit for bit. (Depth-map masks are always
    /// refilled.)
    pub reuse_masks: bool,
}

impl Default for GpuSettings {
    fn default() -> Self {
        Self {
            method: GpuMethod::Lmm1,
            masks: Masks::DepthMaps,
            cube_resolution: 1024,
            batch_bytes: 192 << 20,
            max_pool_bytes: 1 << 30,
            shadow_maps_only: false,
            timestamps: true,
            reuse_masks: true,
        }
    }
}

impl GpuSettings {
    /// Whether a frame traces rays through the BVH (RRTA, LMM's step 3, or
    /// masks by rays).
    pub fn traces_rays(&self) -> bool {
        self.method != GpuMethod::Lmm1 || self.masks == Masks::Rays
    }

    /// Whether frames keep the masks of the last one
    /// ([`GpuSettings::reuse_masks`] with masks by rays, for LMM1 and LMM).
    pub fn reuses_masks(&self) -> bool {
        self.reuse_masks
            && self.masks == Masks::Rays
            && !self.method.rays_only()
            && !self.shadow_maps_only
    }

    /// Whether a frame draws depth maps (LMM1 or LMM with the paper's masks).
    pub fn draws_maps(&self) -> bool {
        !self.method.rays_only() && (self.masks == Masks::DepthMaps || self.shadow_maps_only)
    }
}

/// Why the GPU renderer cannot do what was asked.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error(
        "no GPU adapter with Vulkan was found ({0}): install mesa-vulkan-drivers for a CPU \
         Vulkan device (lavapipe), or a GPU driver with Vulkan"
    )]
    NoAdapter(String),
    #[error("the GPU device could not be opened: {0}")]
    Device(String),
    #[error("not supported by the GPU renderer: {0}")]
    Unsupported(String),
    #[error("too large for the GPU: {0}")]
    TooLarge(String),
    #[error(transparent)]
    Scene(#[from] ValidationError),
    #[error("wgpu error: {0}")]
    Wgpu(String),
}

/// How [`GpuTimings`] were measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimingSource {
    /// Timestamp queries written by the GPU at the start and end of each
    /// pass (`Features::TIMESTAMP_QUERY`); readback by the CPU clock.
    GpuTimestamps,
    /// The CPU clock around each phase, submitted and waited for alone.
    CpuClock,
}

impl std::fmt::Display for TimingSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            TimingSource::GpuTimestamps => "GPU timestamp queries",
            TimingSource::CpuClock => "CPU clock per phase",
        })
    }
}

/// Seconds per phase of one frame, and what the frame held.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GpuTimings {
    /// The visibility buffer from the camera.
    pub gbuffer: f64,
    /// Depth maps of all lights (all batches).
    pub cube_maps: f64,
    /// The touch pass (brick allocation) and every batch's fill.
    pub fill: f64,
    /// Formula (2) / (1) per pixel.
    pub shade: f64,
    /// Copying the image back and converting it to a film.
    pub readback: f64,
    /// The whole `render` call by the CPU clock (uploads included).
    pub total: f64,
    pub source: TimingSource,
    pub stats: FrameStats,
}

/// What one frame held.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameStats {
    /// Bricks allocated; each holds 64 light points, all filled.
    pub bricks: u32,
    /// Light points whose masks were computed (64 per brick).
    pub light_points: u64,
    /// Shading points lit by formula (1) (m = 0 or outside the mesh).
    pub fallback_points: u32,
    /// Shading points that found a brick or fallback slot missing (0 unless
    /// a limit was hit).
    pub overflow: u32,
    /// Batches of lights, and lights per batch.
    pub batches: u32,
    pub lights_per_batch: u32,
    /// Times the frame was drawn (more than 1 when the pool grew).
    pub attempts: u32,
    /// Triangles of the scene (instances counted each time): what the
    /// camera's view draws.
    pub triangles: u64,
    /// Triangles drawn into all depth maps after culling objects outside
    /// each face's frustum.
    pub map_triangles: u64,
    /// Bricks kept from the last frame ([`GpuSettings::reuse_masks`]), of
    /// [`FrameStats::bricks`]; the others were filled this frame.
    pub bricks_carried: u32,
    /// Lights that moved since the last frame (0 where no mask was kept).
    pub lights_moved: u32,
    /// Boxes swept by the objects that moved since the last frame (0 where
    /// no mask was kept).
    pub swept_boxes: u32,
    /// Bits of the kept bricks traced again: one shadow segment each.
    pub bits_retraced: u32,
    /// Bytes of BVH records uploaded for this frame: all of them on the
    /// first frame that traces rays, the top level's where objects moved,
    /// none where nothing moved.
    pub bvh_bytes: u64,
}

/// What the GPU renderer draws differently from the CPU for `scene` with
/// `method`, one line each (empty when it draws the same): LMM1's paper's
/// mesh where the scene asks for the adaptive one. RRTA draws what the CPU
/// draws; both follow mirrors.
pub fn notes(scene: &Scene, method: GpuMethod) -> Vec<String> {
    let mut out = Vec::new();
    if !method.rays_only() && scene.light_mesh.adaptive != Some(false) {
        out.push(
            "--device gpu renders the paper's LMM1 and LMM (penumbrae 2 r wide, not the \
             lights' sizes; the CPU's default is the adaptive mesh)"
                .into(),
        );
    }
    out
}
