//! The wgpu side: device, pipelines, buffers, and the frame's passes.

pub(crate) use readback::map_copy;
pub(crate) use resources::upload;

mod carry;
mod passes;
mod pipelines;
mod rays;
mod readback;
mod records;
mod resources;
mod timing;

use std::time::Instant;

use lightmesh_core::film::Film;
use lightmesh_core::lightmesh::Lattice;
use lightmesh_core::scene::Scene;

use self::pipelines::Pipelines;
use self::readback::read_frame;
use self::records::{level_records, light_views};
use self::resources::{Buffers, DepthMaps, GeometryBuffers, Targets};
use self::timing::{PassTimer, Phase};
use crate::geometry::Signature;
use crate::layout;
use crate::{FrameStats, GpuError, GpuMethod, GpuSettings, GpuTimings, TimingSource};

/// Storage buffers the compute passes bind at once (scene, frame, BVH and
/// changes groups).
const STORAGE_BUFFERS_NEEDED: u32 = 22;
/// Bytes of the counters buffer: bricks, fallback, overflow, bits retraced.
const COUNTER_BYTES: u64 = 16;
/// Most attempts at a frame while the pool grows.
const MAX_ATTEMPTS: u32 = 4;
/// Near plane of the G-buffer's projection, relative to the farthest corner
/// of the scene's bounds from the camera.
const CAMERA_NEAR: f32 = 1e-5;
/// Near plane of a cube map, relative to its far distance.
const LIGHT_NEAR: f32 = 1e-6;

/// One light point's mask as the GPU filled it: the level (index into
/// `Lattice::levels`), the lattice point and `ceil(nL / 32)` words (bit
/// `i % 32` of word `i / 32` is light `i`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PointMask {
    pub level: usize,
    pub cell: [u32; 3],
    pub mask: Vec<u32>,
}

/// The sizes of one frame.
#[derive(Clone, Copy, Debug)]
struct Plan {
    width: u32,
    height: u32,
    lights: u32,
    words: u32,
    capacity: u32,
    fallback_capacity: u32,
    batch: u32,
    batches: u32,
    table_entries: u64,
    view_stride: u64,
    batch_stride: u64,
    /// Shading points per pixel: the scene's `max_depth` where a material
    /// reflects (the camera's point and each mirror's), else 1.
    depth: u32,
    /// Whether touch and shade trace rays (masks by rays, or mirrors).
    traced: bool,
}

/// The records a frame uploads, and the masks it keeps from the last one.
struct FrameInput<'a> {
    levels: &'a [layout::Level],
    lights: &'a [layout::Light],
    views: &'a [layout::View],
    objects: &'a [layout::Object],
    carry: Option<&'a carry::Changes>,
}

/// [`Plan::depth`] for `scene`.
fn chain_depth(scene: &Scene) -> u32 {
    if scene.materials.iter().any(|m| m.kr > 0.0) {
        scene.max_depth.max(1)
    } else {
        1
    }
}

/// The GPU LMM1 renderer: a device with its pipelines and the scene's
/// geometry. Each [`GpuRenderer::render`] fills the light mesh from scratch,
/// except with masks by rays and [`GpuSettings::reuse_masks`], where it
/// keeps the last frame's masks and retraces only the bits that moved
/// lights and objects may have changed (the same pixels either way).
pub struct GpuRenderer {
    settings: GpuSettings,
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    limits: wgpu::Limits,
    timestamps: bool,
    /// Indirect draws may start at any instance (`INDIRECT_FIRST_INSTANCE`):
    /// each view is one `multi_draw_indirect`.
    multi_draw: bool,
    pipelines: Pipelines,
    geometry: GeometryBuffers,
    targets: Option<Targets>,
    depth_maps: Option<DepthMaps>,
    buffers: Buffers,
    /// Bricks the pool holds, and fallback points the fallback list holds;
    /// both grow when a frame asks for more.
    capacity: u32,
    fallback_capacity: u32,
    /// The last frame's plan and lattice dims (for reading its masks back).
    last: Option<Plan>,
    last_levels: Vec<[u32; 3]>,
    query_set: Option<(u32, wgpu::QuerySet)>,
    /// The BVH, for the methods that trace rays.
    rays: Option<rays::RayScene>,
    /// An empty BVH, bound where a frame traces no ray.
    no_rays: wgpu::BindGroup,
    /// The masks the last frame left in the pool, where the next may keep
    /// them.
    carried: Option<carry::Carried>,
}

/// The Vulkan adapter the GPU code runs on: the highest-performance one (a
/// GPU, or lavapipe on the CPU).
pub(crate) fn open_adapter() -> Result<wgpu::Adapter, GpuError> {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
        backends: wgpu::Backends::VULKAN,
        ..wgpu::InstanceDescriptor::new_without_display_handle()
    });
    pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        ..Default::default()
    }))
    .map_err(|e| GpuError::NoAdapter(e.to_string()))
}

impl GpuRenderer {
    /// Opens a Vulkan adapter (a GPU, or lavapipe on the CPU), builds the
    /// pipelines and uploads `scene`'s geometry.
    pub fn new(scene: &Scene, settings: GpuSettings) -> Result<Self, GpuError> {
        scene.validate()?;
        if !(1..=8192).contains(&settings.cube_resolution) {
            return Err(GpuError::Unsupported(format!(
                "a cube-map resolution of {} (1 to 8192)",
                settings.cube_resolution
            )));
        }
        let adapter = open_adapter()?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        if limits.max_storage_buffers_per_shader_stage < STORAGE_BUFFERS_NEEDED {
            return Err(GpuError::Unsupported(format!(
                "{} ({:?}) binds {} storage buffers per shader stage; LMM1 needs {STORAGE_BUFFERS_NEEDED}",
                info.name, info.backend, limits.max_storage_buffers_per_shader_stage
            )));
        }
        if settings.cube_resolution > limits.max_texture_dimension_2d {
            return Err(GpuError::Unsupported(format!(
                "a cube-map resolution of {}: the adapter's textures are at most {} texels wide",
                settings.cube_resolution, limits.max_texture_dimension_2d
            )));
        }
        // Not on a CPU device: lavapipe's timestamps put most of a frame's
        // work in no phase after the first frame (a 1.4 s frame whose
        // phases sum to 1 ms); the CPU clock around each phase is right.
        let timestamps = settings.timestamps
            && adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY)
            && info.device_type != wgpu::DeviceType::Cpu;
        let multi_draw = adapter
            .features()
            .contains(wgpu::Features::INDIRECT_FIRST_INSTANCE)
            && adapter
                .get_downlevel_capabilities()
                .flags
                .contains(wgpu::DownlevelFlags::INDIRECT_EXECUTION);
        let mut features = wgpu::Features::empty();
        if timestamps {
            features |= wgpu::Features::TIMESTAMP_QUERY;
        }
        if multi_draw {
            features |= wgpu::Features::INDIRECT_FIRST_INSTANCE;
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("lightmesh-gpu"),
            required_features: features,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device(e.to_string()))?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipelines = Pipelines::new(&device);
        let no_rays = crate::tracer::BvhBuffers::new(
            &device,
            &pipelines.bvh_bgl,
            &crate::bvh::BvhUpload::empty(),
            u64::MAX,
        )
        .group;
        let geometry = GeometryBuffers::new(&device, scene, &limits);
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Wgpu(e.to_string()));
        }
        Ok(Self {
            settings,
            device,
            queue,
            info,
            limits,
            timestamps,
            multi_draw,
            pipelines,
            geometry: geometry?,
            targets: None,
            depth_maps: None,
            buffers: Buffers::new(),
            capacity: 0,
            fallback_capacity: 0,
            last: None,
            last_levels: Vec::new(),
            query_set: None,
            rays: None,
            no_rays,
            carried: None,
        })
    }

    /// The settings it renders with.
    pub fn settings(&self) -> &GpuSettings {
        &self.settings
    }

    /// Turns [`GpuSettings::reuse_masks`] on or off (off: the next frames
    /// fill their meshes from scratch, as `animate --from-scratch` asks).
    pub fn set_reuse_masks(&mut self, on: bool) {
        self.settings.reuse_masks = on;
        if !on {
            self.carried = None;
        }
    }

    /// The adapter in use (name, backend, device type).
    pub fn adapter(&self) -> &wgpu::AdapterInfo {
        &self.info
    }

    /// Whether the adapter is a CPU emulating a GPU (Mesa's lavapipe, say).
    pub fn adapter_is_cpu(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// How this renderer's timings are measured.
    pub fn timing_source(&self) -> TimingSource {
        if self.timestamps {
            TimingSource::GpuTimestamps
        } else {
            TimingSource::CpuClock
        }
    }

    /// Renders `scene` at its camera's resolution with the settings' method
    /// (or depth-map shadows alone), filling the light mesh from scratch. The
    /// geometry is uploaded again if the scene's meshes changed; lights,
    /// materials, transforms and the camera are read every frame.
    pub fn render(&mut self, scene: &Scene) -> Result<(Film, GpuTimings), GpuError> {
        let start = Instant::now();
        scene.validate()?;
        let (width, height) = (scene.camera.width, scene.camera.height);
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let result = self.frame(scene, width, height, start);
        let errors = [
            pollster::block_on(validation.pop()),
            pollster::block_on(oom.pop()),
        ];
        if let Some(e) = errors.into_iter().flatten().next() {
            // The frame's commands may not have run: nothing to keep.
            self.carried = None;
            return Err(GpuError::Wgpu(e.to_string()));
        }
        result
    }

    fn plan(
        &self,
        scene: &Scene,
        width: u32,
        height: u32,
        table_entries: u64,
    ) -> Result<Plan, GpuError> {
        let lights = scene.lights.len() as u32;
        let words = lights.div_ceil(32).max(1);
        let res = self.settings.cube_resolution as u64;
        let layer_bytes = 6 * res * res * 4;
        let by_memory = (self.settings.batch_bytes / layer_bytes).max(1);
        let by_layers = (self.limits.max_texture_array_layers / 6).max(1) as u64;
        let most = by_memory
            .min(by_layers)
            .min(32)
            .min(lights.max(1).next_power_of_two() as u64);
        let batch = 1u32 << (63 - most.leading_zeros());
        let max_binding = self
            .limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size);
        let depth = chain_depth(scene);
        let pixels = width as u64 * height as u64;
        let check = |what: &str, bytes: u64| -> Result<(), GpuError> {
            if bytes > max_binding {
                Err(GpuError::TooLarge(format!(
                    "{what} would take {bytes} bytes; the adapter binds at most {max_binding}"
                )))
            } else {
                Ok(())
            }
        };
        check("the light mesh's brick table", table_entries * 4)?;
        if table_entries >= u32::MAX as u64 {
            return Err(GpuError::TooLarge(format!(
                "the light mesh has {table_entries} bricks; at most 2^32 - 1 (use a larger mesh step)"
            )));
        }
        check(&format!("the image ({width}x{height})"), pixels * 12)?;
        let brick_bytes = 64 * words as u64 * 4;
        let most_bricks = (max_binding.min(self.settings.max_pool_bytes) / brick_bytes).max(1);
        // First guesses, grown by `frame` when a frame asks for more.
        let capacity = if self.capacity == 0 {
            (pixels * depth as u64 / 32).max(1024)
        } else {
            self.capacity as u64
        }
        .min(most_bricks) as u32;
        let fallback_capacity = if self.fallback_capacity == 0 {
            (pixels / 64).max(1024)
        } else {
            self.fallback_capacity as u64
        }
        .min(self.most_fallback(pixels * depth as u64, words))
            as u32;
        let align = self.limits.min_uniform_buffer_offset_alignment as u64;
        Ok(Plan {
            width,
            height,
            lights,
            words,
            capacity,
            fallback_capacity,
            batch,
            batches: lights.div_ceil(batch),
            table_entries,
            view_stride: (size_of::<layout::View>() as u64).next_multiple_of(align),
            batch_stride: (size_of::<layout::Batch>() as u64).next_multiple_of(align),
            depth,
            traced: depth > 1
                || self.settings.masks == crate::Masks::Rays
                || self.settings.method == GpuMethod::Lmm,
        })
    }

    /// Most fallback points: one per shading point (`pixels` of them), within
    /// the binding limit.
    fn most_fallback(&self, pixels: u64, words: u32) -> u64 {
        let max_binding = self
            .limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size);
        pixels
            .min(max_binding / (words as u64 * 4))
            .min(max_binding / 16)
            .max(1)
    }

    fn most_bricks(&self, words: u32) -> u64 {
        let max_binding = self
            .limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size);
        (max_binding.min(self.settings.max_pool_bytes) / (64 * words as u64 * 4)).max(1)
    }

    fn frame(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
        start: Instant,
    ) -> Result<(Film, GpuTimings), GpuError> {
        if self.geometry.geometry.signature != Signature::of(scene) {
            self.carried = None;
            self.geometry = GeometryBuffers::new(&self.device, scene, &self.limits)?;
            self.rays = None;
        }
        // Rays for RRTA and masks by rays, and for mirrors (LMM1 follows
        // them through the BVH).
        let bvh_bytes = if self.settings.traces_rays() || chain_depth(scene) > 1 {
            self.ensure_rays(scene)?
        } else {
            0
        };
        // The paper's LMM1 (the adaptive mesh is not on the GPU yet): its
        // lattice alone, no CPU storage.
        let lattice = Lattice::paper_for_scene(scene)?;
        let (levels, table_entries) = level_records(&lattice);
        let res = self.settings.cube_resolution;
        let (lights, views) = light_views(scene, res, width, height);
        let objects: Vec<layout::Object> = (0..scene.objects.len())
            .map(|i| crate::geometry::object_record(scene, i))
            .collect();
        // The last frame's masks, where this one may keep them.
        let mut changes = self
            .carried
            .take()
            .filter(|_| self.settings.reuses_masks())
            .and_then(|c| c.changes(scene, &levels, &lights, &objects));
        // Room for the kept bricks and as many new: the pool grows keeping
        // its bricks (a frame that still runs out starts from scratch).
        if let Some(c) = &changes {
            let words = (lights.len() as u32).div_ceil(32).max(1);
            let want = (2 * c.bricks as u64).min(self.most_bricks(words));
            self.capacity = self.capacity.max(want as u32);
        }
        let mut attempts = 0;
        loop {
            attempts += 1;
            let plan = self.plan(scene, width, height, table_entries)?;
            let carry = changes.take();
            let kept_try = carry.is_some();
            let frame = FrameInput {
                levels: &levels,
                lights: &lights,
                views: &views,
                objects: &objects,
                carry: carry.as_ref(),
            };
            let (film, mut timings, asked, asked_fallback) = self.draw(scene, &plan, &frame)?;
            self.last = Some(plan);
            self.last_levels = levels
                .iter()
                .map(|l| [l.dims[0], l.dims[1], l.dims[2]])
                .collect();
            let points = width as u64 * height as u64 * plan.depth as u64;
            let most_fallback = self.most_fallback(points, plan.words);
            let fallback_short = asked_fallback > plan.fallback_capacity
                && (plan.fallback_capacity as u64) < most_fallback;
            if fallback_short {
                self.fallback_capacity =
                    (asked_fallback as u64 + asked_fallback as u64 / 4).min(most_fallback) as u32;
            }
            if asked <= plan.capacity && !(fallback_short && attempts < MAX_ATTEMPTS) {
                timings.stats.attempts = attempts;
                timings.stats.bvh_bytes = bvh_bytes;
                timings.total = start.elapsed().as_secs_f64();
                if self.settings.reuses_masks() {
                    self.carried = Some(carry::Carried::after(
                        scene, &levels, &lights, objects, asked,
                    ));
                }
                return Ok((film, timings));
            }
            // A frame drawn again starts from an empty mesh (the first try
            // left bricks, or a full pool, in the table). A try over kept
            // bricks (which may hold many no longer in view) is not
            // counted: it is never the last word.
            let most = self.most_bricks(plan.words);
            if kept_try {
                attempts -= 1;
                continue;
            }
            if asked as u64 > most || attempts >= MAX_ATTEMPTS {
                return Err(GpuError::TooLarge(format!(
                    "the light mesh needs {asked} bricks of {} bytes at {width}x{height}; the pool \
                     holds at most {most} (the adapter's largest storage binding, or \
                     GpuSettings::max_pool_bytes): use a larger mesh step or a smaller image",
                    64 * plan.words * 4
                )));
            }
            if asked > plan.capacity {
                self.capacity = (asked as u64 + asked as u64 / 4)
                    .max(2 * plan.capacity as u64)
                    .min(most) as u32;
            }
        }
    }

    /// Records and runs one frame; returns the film, the timings and the
    /// bricks and fallback points the frame asked for.
    fn draw(
        &mut self,
        scene: &Scene,
        plan: &Plan,
        input: &FrameInput,
    ) -> Result<(Film, GpuTimings, u32, u32), GpuError> {
        self.capacity = plan.capacity;
        self.fallback_capacity = plan.fallback_capacity;
        self.ensure_targets(plan.width, plan.height);
        let rays = self.settings.method.rays_only();
        let maps = self.settings.draws_maps();
        // Without depth maps a 1-texel one is bound.
        let (res, batch) = if maps {
            (self.settings.cube_resolution, plan.batch)
        } else {
            (1, 1)
        };
        self.ensure_depth_maps(res, batch);
        let (film_bytes, lists) = self.upload_frame(scene, plan, input);
        let views = input.views;
        let bg = self.bind_groups();
        self.ensure_query_set(plan);
        let (device, queue) = (&self.device, &self.queue);
        let mut timer = PassTimer::new(device, queue, &self.query_set, self.timestamps);
        let mut encoder = device.create_command_encoder(&Default::default());
        // The bricks carried from the last frame stay in the table; this
        // frame's are allocated after them.
        let kept = input.carry.map_or(0, |c| c.bricks);
        if input.carry.is_none() {
            encoder.clear_buffer(self.buffers.table.buffer(), 0, None);
        }
        queue.write_buffer(
            self.buffers.counters.buffer(),
            0,
            bytemuck::cast_slice(&[kept, 0, 0, 0]),
        );
        timer.cut(&mut encoder, Phase::Fill)?;
        if rays {
            // RRTA: every ray through the BVH, in one pass.
            self.rrta_pass(&mut encoder, &mut timer, &bg, plan);
            timer.cut(&mut encoder, Phase::Shade)?;
        } else {
            // 1. The visibility buffer (with masks by rays, camera rays
            // find the surfaces instead).
            if maps {
                self.gbuffer_pass(&mut encoder, &mut timer, &bg, &lists, plan, views);
                timer.cut(&mut encoder, Phase::GBuffer)?;
            }
            // 2. The carried bricks' bits that may have changed, traced
            // again; then steps 1-2 and brick allocation.
            if let Some(c) = input.carry.filter(|c| c.retraces()) {
                self.retrace_pass(&mut encoder, &mut timer, &bg, c.bricks);
                timer.cut(&mut encoder, Phase::Fill)?;
            }
            self.touch_pass(&mut encoder, &mut timer, &bg, plan);
            timer.cut(&mut encoder, Phase::Fill)?;
            // 3. Per batch: the depth maps, then the fill; or every mask by rays.
            if maps {
                for k in 0..plan.batches {
                    self.depth_map_passes(&mut encoder, &mut timer, scene, &bg, &lists, plan, k);
                    timer.cut(&mut encoder, Phase::Maps)?;
                    self.fill_pass(&mut encoder, &mut timer, &bg, plan, k);
                    timer.cut(&mut encoder, Phase::Fill)?;
                }
            } else {
                self.fill_rays_pass(&mut encoder, &mut timer, &bg);
                timer.cut(&mut encoder, Phase::Fill)?;
            }
            // 4. Formula (2), or (1) where m = 0.
            self.shade_pass(&mut encoder, &mut timer, &bg, plan);
            timer.cut(&mut encoder, Phase::Shade)?;
        }
        timer.resolve(&mut encoder, &mut self.buffers.query_resolve);
        let work = queue.submit([encoder.finish()]);
        device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(work),
                timeout: None,
            })
            .map_err(|e| GpuError::Wgpu(e.to_string()))?;
        let shade_done = Instant::now();

        // 5. Readback: the film, the counters, the timestamps.
        let (film, counters, sums) =
            read_frame(device, queue, &mut self.buffers, plan, film_bytes, &timer)?;
        let readback_s = shade_done.elapsed().as_secs_f64();
        let bricks = counters[0].min(plan.capacity);
        let timings = GpuTimings {
            gbuffer: sums[Phase::GBuffer as usize],
            cube_maps: sums[Phase::Maps as usize],
            fill: sums[Phase::Fill as usize],
            shade: sums[Phase::Shade as usize],
            readback: readback_s,
            total: 0.0,
            source: self.timing_source(),
            stats: FrameStats {
                bricks,
                light_points: bricks as u64 * 64,
                fallback_points: counters[1].min(plan.fallback_capacity),
                overflow: counters[2],
                bricks_carried: kept,
                lights_moved: input.carry.map_or(0, |c| c.lights_moved),
                swept_boxes: input.carry.map_or(0, |c| c.boxes),
                bits_retraced: counters[3],
                bvh_bytes: 0,
                batches: if maps { plan.batches } else { 0 },
                lights_per_batch: if maps { plan.batch } else { 0 },
                attempts: 0,
                triangles: self.geometry.geometry.triangles,
                map_triangles: if maps { lists.map_triangles() } else { 0 },
            },
        };
        Ok((film, timings, counters[0], counters[1]))
    }
}
