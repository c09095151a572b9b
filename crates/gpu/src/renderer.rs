//! The wgpu side: device, pipelines, buffers, and the frame's passes.

use std::borrow::Cow;
use std::num::NonZeroU64;
use std::time::Instant;

use glam::Vec3;
use lightmesh_core::film::Film;
use lightmesh_core::lightmesh::LightMesh;
use lightmesh_core::scene::{LightKind, Scene, validate_resolution};
use wgpu::util::DeviceExt;

use crate::geometry::{self, DrawLists, SceneGeometry, Signature};
use crate::layout;
use crate::mirror::face_basis;
use crate::{FrameStats, GpuError, GpuSettings, GpuTimings, LMM1_WGSL, RASTER_WGSL, TimingSource};

/// Storage buffers the compute passes bind at once (scene and frame groups).
const STORAGE_BUFFERS_NEEDED: u32 = 18;
/// Bytes of the counters buffer: bricks, fallback, overflow, pad.
const COUNTER_BYTES: u64 = 16;
/// Most attempts at a frame while the pool grows.
const MAX_ATTEMPTS: u32 = 4;
/// Near plane of the G-buffer's projection, relative to the farthest corner
/// of the scene's bounds from the camera.
const CAMERA_NEAR: f32 = 1e-5;
/// Near plane of a cube map, relative to its far distance.
const LIGHT_NEAR: f32 = 1e-6;

/// One light point's mask as the GPU filled it: the level (index into
/// `LightMesh::levels`), the lattice point and `ceil(nL / 32)` words (bit
/// `i % 32` of word `i / 32` is light `i`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PointMask {
    pub level: usize,
    pub cell: [u32; 3],
    pub mask: Vec<u32>,
}

struct Pipelines {
    raster_bgl: wgpu::BindGroupLayout,
    view_bgl: wgpu::BindGroupLayout,
    scene_bgl: wgpu::BindGroupLayout,
    frame_bgl: wgpu::BindGroupLayout,
    batch_bgl: wgpu::BindGroupLayout,
    args_bgl: wgpu::BindGroupLayout,
    gbuffer: wgpu::RenderPipeline,
    shadow: wgpu::RenderPipeline,
    touch: wgpu::ComputePipeline,
    args: wgpu::ComputePipeline,
    fill_bricks: wgpu::ComputePipeline,
    fill_fallback: wgpu::ComputePipeline,
    shade: wgpu::ComputePipeline,
}

/// A buffer that is recreated when a larger one is needed.
struct Grow {
    label: &'static str,
    usage: wgpu::BufferUsages,
    buffer: Option<wgpu::Buffer>,
}

impl Grow {
    fn new(label: &'static str, usage: wgpu::BufferUsages) -> Self {
        Self {
            label,
            usage,
            buffer: None,
        }
    }

    /// The buffer, at least `size` bytes (and at least 16).
    fn get(&mut self, device: &wgpu::Device, size: u64) -> &wgpu::Buffer {
        let size = size.max(16).next_multiple_of(16);
        if self.buffer.as_ref().is_none_or(|b| b.size() < size) {
            self.buffer = Some(device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(self.label),
                size,
                usage: self.usage,
                mapped_at_creation: false,
            }));
        }
        self.buffer.as_ref().expect("just made")
    }

    /// The buffer, at least `data.len()` bytes, holding `data`.
    fn write(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, data: &[u8]) -> &wgpu::Buffer {
        let b = self.get(device, data.len() as u64);
        if !data.is_empty() {
            queue.write_buffer(b, 0, data);
        }
        b
    }

    fn buffer(&self) -> &wgpu::Buffer {
        self.buffer.as_ref().expect("created this frame")
    }
}

/// The static scene data on the GPU.
struct GeometryBuffers {
    geometry: SceneGeometry,
    positions: wgpu::Buffer,
    attributes: wgpu::Buffer,
    indices: wgpu::Buffer,
    texels: wgpu::Buffer,
}

/// Targets that depend on the image size.
struct Targets {
    width: u32,
    height: u32,
    vis: wgpu::TextureView,
    depth: wgpu::TextureView,
}

/// The batch's depth maps: `6 * lights` layers.
struct DepthMaps {
    resolution: u32,
    layers: u32,
    sampled: wgpu::TextureView,
    faces: Vec<wgpu::TextureView>,
}

/// Everything a frame binds beyond the static geometry.
struct Buffers {
    frame: Grow,
    objects: Grow,
    materials: Grow,
    lights: Grow,
    levels: Grow,
    views: Grow,
    view_uniforms: Grow,
    batches: Grow,
    table: Grow,
    pool: Grow,
    brick_info: Grow,
    counters: Grow,
    args: Grow,
    fb_slot: Grow,
    fb_points: Grow,
    fb_masks: Grow,
    film: Grow,
    instances: Grow,
    draws: Grow,
    readback: Grow,
    query_resolve: Grow,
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
}

/// The GPU LMM1 renderer: a device with its pipelines and the scene's
/// geometry. Each [`GpuRenderer::render`] refills the light mesh from
/// scratch.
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
}

fn storage(
    binding: u32,
    read_only: bool,
    visibility: wgpu::ShaderStages,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn uniform(
    binding: u32,
    dynamic: bool,
    visibility: wgpu::ShaderStages,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: dynamic,
            min_binding_size: None,
        },
        count: None,
    }
}

fn texture(
    binding: u32,
    sample_type: wgpu::TextureSampleType,
    view_dimension: wgpu::TextureViewDimension,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Texture {
            sample_type,
            view_dimension,
            multisampled: false,
        },
        count: None,
    }
}

fn entries<'a>(buffers: &[&'a wgpu::Buffer]) -> Vec<wgpu::BindGroupEntry<'a>> {
    buffers
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource: b.as_entire_binding(),
        })
        .collect()
}

fn sized(buffer: &wgpu::Buffer, size: u64) -> wgpu::BindingResource<'_> {
    wgpu::BindingResource::Buffer(wgpu::BufferBinding {
        buffer,
        offset: 0,
        size: NonZeroU64::new(size),
    })
}

impl Pipelines {
    fn new(device: &wgpu::Device) -> Self {
        use wgpu::ShaderStages as S;
        let vf = S::VERTEX | S::FRAGMENT;
        let raster_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("raster scene"),
            entries: &[
                uniform(0, false, vf),
                storage(1, true, vf),
                storage(2, true, vf),
                storage(3, true, vf),
                storage(4, true, vf),
            ],
        });
        let view_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("view"),
            entries: &[uniform(0, true, vf)],
        });
        let mut scene_entries = vec![uniform(0, false, S::COMPUTE)];
        scene_entries.extend((1..10).map(|b| storage(b, true, S::COMPUTE)));
        let scene_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("scene"),
            entries: &scene_entries,
        });
        let mut frame_entries = vec![texture(
            0,
            wgpu::TextureSampleType::Uint,
            wgpu::TextureViewDimension::D2,
        )];
        frame_entries.extend((1..9).map(|b| storage(b, false, S::COMPUTE)));
        let frame_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("frame"),
            entries: &frame_entries,
        });
        let batch_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("batch"),
            entries: &[
                uniform(0, true, S::COMPUTE),
                texture(
                    1,
                    wgpu::TextureSampleType::Depth,
                    wgpu::TextureViewDimension::D2Array,
                ),
            ],
        });
        let args_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dispatch args"),
            entries: &[storage(0, false, S::COMPUTE)],
        });
        let raster = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("raster.wgsl"),
            source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(RASTER_WGSL)),
        });
        let lmm1 = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("lmm1.wgsl"),
            source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(LMM1_WGSL)),
        });
        let raster_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("raster"),
            bind_group_layouts: &[Some(&raster_bgl), Some(&view_bgl)],
            immediate_size: 0,
        });
        let compute_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("lmm1"),
            bind_group_layouts: &[Some(&scene_bgl), Some(&frame_bgl), Some(&batch_bgl)],
            immediate_size: 0,
        });
        let args_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("dispatch args"),
            bind_group_layouts: &[
                Some(&scene_bgl),
                Some(&frame_bgl),
                Some(&batch_bgl),
                Some(&args_bgl),
            ],
            immediate_size: 0,
        });
        let render =
            |label, fragment: &str, targets: &[Option<wgpu::ColorTargetState>], compare| {
                device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                    label: Some(label),
                    layout: Some(&raster_layout),
                    vertex: wgpu::VertexState {
                        module: &raster,
                        entry_point: Some("vs"),
                        compilation_options: Default::default(),
                        buffers: &[],
                    },
                    primitive: wgpu::PrimitiveState {
                        // Surfaces are two-sided, as on the CPU.
                        cull_mode: None,
                        ..Default::default()
                    },
                    depth_stencil: Some(wgpu::DepthStencilState {
                        format: wgpu::TextureFormat::Depth32Float,
                        depth_write_enabled: Some(true),
                        depth_compare: Some(compare),
                        stencil: Default::default(),
                        bias: Default::default(),
                    }),
                    multisample: Default::default(),
                    fragment: Some(wgpu::FragmentState {
                        module: &raster,
                        entry_point: Some(fragment),
                        compilation_options: Default::default(),
                        targets,
                    }),
                    multiview_mask: None,
                    cache: None,
                })
            };
        let vis_target = [Some(wgpu::ColorTargetState {
            format: wgpu::TextureFormat::Rg32Uint,
            blend: None,
            write_mask: wgpu::ColorWrites::ALL,
        })];
        // Reverse depth for the camera (near / distance), distance for maps.
        let gbuffer = render(
            "gbuffer",
            "fs_gbuffer",
            &vis_target,
            wgpu::CompareFunction::Greater,
        );
        let shadow = render("shadow", "fs_shadow", &[], wgpu::CompareFunction::Less);
        let compute = |entry: &str, layout| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(layout),
                module: &lmm1,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        Self {
            touch: compute("touch", &compute_layout),
            args: compute("dispatch_args", &args_layout),
            fill_bricks: compute("fill_bricks", &compute_layout),
            fill_fallback: compute("fill_fallback", &compute_layout),
            shade: compute("shade", &compute_layout),
            raster_bgl,
            view_bgl,
            scene_bgl,
            frame_bgl,
            batch_bgl,
            args_bgl,
            gbuffer,
            shadow,
        }
    }
}

fn upload(device: &wgpu::Device, label: &str, data: &[u8]) -> wgpu::Buffer {
    // Bindings may not be empty.
    let padded;
    let contents = if data.len() < 16 {
        padded = [data, &[0u8; 16][data.len()..]].concat();
        &padded[..]
    } else {
        data
    };
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents,
        usage: wgpu::BufferUsages::STORAGE,
    })
}

impl GeometryBuffers {
    fn new(device: &wgpu::Device, scene: &Scene, limits: &wgpu::Limits) -> Result<Self, GpuError> {
        let geometry = SceneGeometry::build(scene);
        let max = limits.max_storage_buffer_binding_size;
        for (what, bytes) in [
            ("vertex positions", geometry.positions.len() * 4),
            ("vertex attributes", geometry.attributes.len() * 4),
            ("triangle indices", geometry.indices.len() * 4),
            ("texture texels", geometry.texels.len() * 4),
        ] {
            if bytes as u64 > max {
                return Err(GpuError::TooLarge(format!(
                    "the scene's {what} take {bytes} bytes; the adapter binds at most {max}"
                )));
            }
        }
        Ok(Self {
            positions: upload(
                device,
                "positions",
                bytemuck::cast_slice(&geometry.positions),
            ),
            attributes: upload(
                device,
                "attributes",
                bytemuck::cast_slice(&geometry.attributes),
            ),
            indices: upload(device, "indices", bytemuck::cast_slice(&geometry.indices)),
            texels: upload(device, "texels", bytemuck::cast_slice(&geometry.texels)),
            geometry,
        })
    }
}

impl Buffers {
    fn new() -> Self {
        use wgpu::BufferUsages as U;
        let st = U::STORAGE | U::COPY_DST;
        Self {
            frame: Grow::new("frame", U::UNIFORM | U::COPY_DST),
            objects: Grow::new("objects", st),
            materials: Grow::new("materials", st),
            lights: Grow::new("lights", st),
            levels: Grow::new("levels", st),
            views: Grow::new("views", st),
            view_uniforms: Grow::new("view uniforms", U::UNIFORM | U::COPY_DST),
            batches: Grow::new("batches", U::UNIFORM | U::COPY_DST),
            table: Grow::new("brick table", st),
            pool: Grow::new("brick pool", st | U::COPY_SRC),
            brick_info: Grow::new("brick info", st | U::COPY_SRC),
            counters: Grow::new("counters", st | U::COPY_SRC),
            args: Grow::new("dispatch args", U::STORAGE | U::INDIRECT),
            fb_slot: Grow::new("fallback slots", U::STORAGE),
            fb_points: Grow::new("fallback points", U::STORAGE),
            fb_masks: Grow::new("fallback masks", U::STORAGE),
            film: Grow::new("film", U::STORAGE | U::COPY_SRC),
            instances: Grow::new("instances", U::STORAGE | U::COPY_DST),
            draws: Grow::new("draws", U::INDIRECT | U::COPY_DST),
            readback: Grow::new("readback", U::MAP_READ | U::COPY_DST),
            query_resolve: Grow::new("timestamps", U::QUERY_RESOLVE | U::COPY_SRC),
        }
    }
}

fn v4(v: Vec3, w: f32) -> [f32; 4] {
    [v.x, v.y, v.z, w]
}

/// The light records and the six views per light (a directional light's
/// orthographic map at `6 i`), then the camera's view.
fn light_views(
    scene: &Scene,
    res: u32,
    width: u32,
    height: u32,
) -> (Vec<layout::Light>, Vec<layout::View>) {
    let bounds = scene.bounds();
    let corners: Vec<Vec3> = if bounds.is_empty() {
        vec![Vec3::ZERO]
    } else {
        (0..8)
            .map(|k| {
                Vec3::new(
                    if k & 1 == 0 {
                        bounds.min.x
                    } else {
                        bounds.max.x
                    },
                    if k & 2 == 0 {
                        bounds.min.y
                    } else {
                        bounds.max.y
                    },
                    if k & 4 == 0 {
                        bounds.min.z
                    } else {
                        bounds.max.z
                    },
                )
            })
            .collect()
    };
    let mut lights = Vec::new();
    let mut views = Vec::new();
    for l in &scene.lights {
        let (scale, offset) = l.cone();
        let (origin, pw, kind) = match l.kind {
            LightKind::Directional { direction } => (-direction, 0.0, 2),
            LightKind::Spot { .. } => (l.position, 1.0, 1),
            LightKind::Point => (l.position, 1.0, 0),
        };
        lights.push(layout::Light {
            origin: v4(origin, pw),
            color: v4(l.color, l.intensity),
            spot: v4(l.direction(), scale),
            extra: [offset, l.range.map_or(0.0, |r| 1.0 / (r * r)), 0.0, 0.0],
            info: [kind, 0, 0, 0],
        });
        match l.kind {
            LightKind::Directional { direction } => {
                // An orthographic map over the scene's bounds, looking along
                // the light's direction from a plane before all of them.
                let fwd = direction.normalize();
                let right = fwd.any_orthonormal_vector();
                let up = fwd.cross(right);
                let center = if bounds.is_empty() {
                    Vec3::ZERO
                } else {
                    (bounds.min + bounds.max) * 0.5
                };
                let (mut hw, mut hh, mut hd) = (0.0f32, 0.0f32, 0.0f32);
                for c in &corners {
                    let q = *c - center;
                    hw = hw.max(q.dot(right).abs());
                    hh = hh.max(q.dot(up).abs());
                    hd = hd.max(q.dot(fwd).abs());
                }
                let (hw, hh) = (hw.max(1e-6) * 1.01, hh.max(1e-6) * 1.01);
                let hd = hd.max(1e-6) * 1.01;
                let texel = 2.0 * hw.max(hh) / res as f32;
                let origin = center - fwd * (hd + texel);
                let far = 2.0 * (hd + texel);
                views.push(layout::View {
                    origin: v4(origin, 0.0),
                    fwd: v4(fwd, far),
                    right: v4(right, 1.0 / hw),
                    up: v4(up, 1.0 / hh),
                    info: [texel, 1.0, 1.0, res as f32],
                });
                views.extend(std::iter::repeat_n(views[views.len() - 1], 5));
            }
            _ => {
                let far = corners
                    .iter()
                    .map(|c| (*c - l.position).length())
                    .fold(0.0f32, f32::max)
                    .max(1e-6)
                    * 1.01;
                for f in 0..6 {
                    let (fwd, right, up) = face_basis(f);
                    views.push(layout::View {
                        origin: v4(l.position, far * LIGHT_NEAR),
                        fwd: v4(fwd, far),
                        right: v4(right, 1.0),
                        up: v4(up, 1.0),
                        info: [2.0 / res as f32, 0.0, 1.0, res as f32],
                    });
                }
            }
        }
    }
    // The camera, exactly the CPU's frame at this resolution.
    let mut camera = scene.camera.clone();
    camera.width = width;
    camera.height = height;
    let fr = camera.frame();
    let reach = corners
        .iter()
        .map(|c| (*c - fr.origin).length())
        .fold(0.0f32, f32::max);
    let near = (reach * CAMERA_NEAR).max(1e-30);
    views.push(layout::View {
        origin: v4(fr.origin, near),
        fwd: v4(fr.f, 0.0),
        right: v4(fr.r, 1.0 / fr.t),
        up: v4(fr.u, 1.0 / fr.tv),
        info: [0.0, 0.0, 0.0, 0.0],
    });
    (lights, views)
}

/// The mesh's levels as records, with their brick tables laid end to end.
fn level_records(mesh: &LightMesh) -> (Vec<layout::Level>, u64) {
    let mut entries = 0u64;
    let records = mesh
        .levels()
        .iter()
        .map(|l| {
            let dims = l.dims();
            let bricks = dims.map(|d| d.div_ceil(4));
            let first = entries;
            entries += bricks.iter().map(|&b| b as u64).product::<u64>();
            layout::Level {
                origin: v4(l.point([0, 0, 0]), l.params.step),
                params: [1.0 / l.params.step, l.params.radius, 0.0, 0.0],
                dims: [dims[0], dims[1], dims[2], first.min(u32::MAX as u64) as u32],
                bricks: [bricks[0], bricks[1], bricks[2], 0],
                bounds_min: v4(l.bounds.min, 0.0),
                bounds_max: v4(l.bounds.max, 0.0),
            }
        })
        .collect();
    (records, entries)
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
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: wgpu::Backends::VULKAN,
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..Default::default()
        }))
        .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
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
        let timestamps =
            settings.timestamps && adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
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
        })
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

    /// Renders `scene` at `width x height` with LMM1 (or depth-map shadows
    /// alone, per the settings), filling the light mesh from scratch. The
    /// geometry is uploaded again if the scene's meshes changed; lights,
    /// materials, transforms and the camera are read every frame.
    pub fn render(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
    ) -> Result<(Film, GpuTimings), GpuError> {
        let start = Instant::now();
        validate_resolution(width, height)?;
        scene.validate()?;
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let result = self.frame(scene, width, height, start);
        let errors = [
            pollster::block_on(validation.pop()),
            pollster::block_on(oom.pop()),
        ];
        if let Some(e) = errors.into_iter().flatten().next() {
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
            (pixels / 32).max(1024)
        } else {
            self.capacity as u64
        }
        .min(most_bricks) as u32;
        let fallback_capacity = if self.fallback_capacity == 0 {
            (pixels / 64).max(1024)
        } else {
            self.fallback_capacity as u64
        }
        .min(self.most_fallback(pixels, words)) as u32;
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
        })
    }

    /// Most fallback points: one per pixel, within the binding limit.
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

    fn ensure_targets(&mut self, width: u32, height: u32) {
        if self
            .targets
            .as_ref()
            .is_some_and(|t| t.width == width && t.height == height)
        {
            return;
        }
        let make = |label, format| {
            self.device
                .create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: wgpu::Extent3d {
                        width,
                        height,
                        depth_or_array_layers: 1,
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                        | wgpu::TextureUsages::TEXTURE_BINDING,
                    view_formats: &[],
                })
                .create_view(&Default::default())
        };
        self.targets = Some(Targets {
            width,
            height,
            vis: make("visibility", wgpu::TextureFormat::Rg32Uint),
            depth: make("camera depth", wgpu::TextureFormat::Depth32Float),
        });
    }

    fn ensure_depth_maps(&mut self, resolution: u32, lights: u32) {
        let layers = 6 * lights;
        if self
            .depth_maps
            .as_ref()
            .is_some_and(|d| d.resolution == resolution && d.layers == layers)
        {
            return;
        }
        let tex = self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("depth maps"),
            size: wgpu::Extent3d {
                width: resolution,
                height: resolution,
                depth_or_array_layers: layers,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Depth32Float,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let sampled = tex.create_view(&wgpu::TextureViewDescriptor {
            label: Some("depth maps"),
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });
        let faces = (0..layers)
            .map(|l| {
                tex.create_view(&wgpu::TextureViewDescriptor {
                    label: Some("depth map face"),
                    dimension: Some(wgpu::TextureViewDimension::D2),
                    base_array_layer: l,
                    array_layer_count: Some(1),
                    ..Default::default()
                })
            })
            .collect();
        self.depth_maps = Some(DepthMaps {
            resolution,
            layers,
            sampled,
            faces,
        });
    }

    fn frame(
        &mut self,
        scene: &Scene,
        width: u32,
        height: u32,
        start: Instant,
    ) -> Result<(Film, GpuTimings), GpuError> {
        if self.geometry.geometry.signature != Signature::of(scene) {
            self.geometry = GeometryBuffers::new(&self.device, scene, &self.limits)?;
        }
        // The paper's LMM1 (the adaptive mesh is not on the GPU yet).
        let mesh = LightMesh::paper_for_scene(scene)?;
        let (levels, table_entries) = level_records(&mesh);
        let res = self.settings.cube_resolution;
        let (lights, views) = light_views(scene, res, width, height);
        let mut attempts = 0;
        loop {
            attempts += 1;
            let plan = self.plan(scene, width, height, table_entries)?;
            let (film, mut timings, asked, asked_fallback) =
                self.draw(scene, &plan, &levels, &lights, &views)?;
            self.last = Some(plan);
            self.last_levels = levels
                .iter()
                .map(|l| [l.dims[0], l.dims[1], l.dims[2]])
                .collect();
            let most_fallback = self.most_fallback(width as u64 * height as u64, plan.words);
            let fallback_short = asked_fallback > plan.fallback_capacity
                && (plan.fallback_capacity as u64) < most_fallback;
            if fallback_short {
                self.fallback_capacity =
                    (asked_fallback as u64 + asked_fallback as u64 / 4).min(most_fallback) as u32;
            }
            if asked <= plan.capacity && !(fallback_short && attempts < MAX_ATTEMPTS) {
                timings.stats.attempts = attempts;
                timings.total = start.elapsed().as_secs_f64();
                return Ok((film, timings));
            }
            let most = self.most_bricks(plan.words);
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
        levels: &[layout::Level],
        lights: &[layout::Light],
        views: &[layout::View],
    ) -> Result<(Film, GpuTimings, u32, u32), GpuError> {
        self.capacity = plan.capacity;
        self.fallback_capacity = plan.fallback_capacity;
        self.ensure_targets(plan.width, plan.height);
        let res = self.settings.cube_resolution;
        self.ensure_depth_maps(res, plan.batch);
        let (device, queue) = (&self.device, &self.queue);
        let b = &mut self.buffers;
        let fr = {
            let mut camera = scene.camera.clone();
            camera.width = plan.width;
            camera.height = plan.height;
            camera.frame()
        };
        let camera_view = views[views.len() - 1];
        let frame = layout::Frame {
            cam_origin: v4(fr.origin, camera_view.origin[3]),
            cam_f: v4(fr.f, fr.t),
            cam_r: v4(fr.r, fr.tv),
            cam_u: v4(fr.u, 0.0),
            background: v4(scene.background, 0.0),
            size: [plan.width, plan.height, plan.lights, plan.words],
            mesh: [
                levels.len() as u32,
                plan.capacity,
                plan.fallback_capacity,
                self.settings.shadow_maps_only as u32,
            ],
            cube: [res, plan.batch, 0, 0],
        };
        let objects: Vec<layout::Object> = (0..scene.objects.len())
            .map(|i| geometry::object_record(scene, i))
            .collect();
        let materials = geometry::material_records(scene, &self.geometry.geometry);
        b.frame.write(device, queue, bytemuck::bytes_of(&frame));
        b.objects
            .write(device, queue, bytemuck::cast_slice(&objects));
        b.materials
            .write(device, queue, bytemuck::cast_slice(&materials));
        b.lights.write(device, queue, bytemuck::cast_slice(lights));
        b.levels.write(device, queue, bytemuck::cast_slice(levels));
        b.views.write(device, queue, bytemuck::cast_slice(views));
        let mut strided = vec![0u8; views.len() * plan.view_stride as usize];
        for (k, v) in views.iter().enumerate() {
            let at = k * plan.view_stride as usize;
            strided[at..at + size_of::<layout::View>()].copy_from_slice(bytemuck::bytes_of(v));
        }
        b.view_uniforms.write(device, queue, &strided);
        let mut batches = vec![0u8; plan.batches.max(1) as usize * plan.batch_stride as usize];
        for k in 0..plan.batches {
            let first = k * plan.batch;
            let rec = layout::Batch {
                lights: [
                    first,
                    plan.batch.min(plan.lights - first),
                    first / 32,
                    first % 32,
                ],
            };
            let at = (k as u64 * plan.batch_stride) as usize;
            batches[at..at + size_of::<layout::Batch>()].copy_from_slice(bytemuck::bytes_of(&rec));
        }
        b.batches.write(device, queue, &batches);
        let pixels = plan.width as u64 * plan.height as u64;
        b.table.get(device, plan.table_entries * 4);
        b.pool
            .get(device, plan.capacity as u64 * 64 * plan.words as u64 * 4);
        b.brick_info.get(device, plan.capacity as u64 * 16);
        b.counters.get(device, COUNTER_BYTES);
        b.args.get(device, 32);
        b.fb_slot.get(device, pixels * 4);
        b.fb_points.get(device, plan.fallback_capacity as u64 * 16);
        b.fb_masks.get(
            device,
            plan.fallback_capacity as u64 * plan.words as u64 * 4,
        );
        let film_bytes = pixels * 12;
        b.film.get(device, film_bytes);
        let lists = DrawLists::build(scene, &self.geometry.geometry);
        b.instances
            .write(device, queue, bytemuck::cast_slice(&lists.instances));
        b.draws
            .write(device, queue, bytemuck::cast_slice(&lists.draws));

        let g = &self.geometry;
        let p = &self.pipelines;
        let targets = self.targets.as_ref().expect("made above");
        let maps = self.depth_maps.as_ref().expect("made above");
        let raster_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("raster scene"),
            layout: &p.raster_bgl,
            entries: &entries(&[
                b.frame.buffer(),
                &g.positions,
                &g.indices,
                b.objects.buffer(),
                b.instances.buffer(),
            ]),
        });
        let view_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("view"),
            layout: &p.view_bgl,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: sized(b.view_uniforms.buffer(), size_of::<layout::View>() as u64),
            }],
        });
        let scene_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("scene"),
            layout: &p.scene_bgl,
            entries: &entries(&[
                b.frame.buffer(),
                &g.positions,
                &g.attributes,
                &g.indices,
                b.objects.buffer(),
                b.materials.buffer(),
                b.lights.buffer(),
                b.levels.buffer(),
                &g.texels,
                b.views.buffer(),
            ]),
        });
        let mut frame_entries = vec![wgpu::BindGroupEntry {
            binding: 0,
            resource: wgpu::BindingResource::TextureView(&targets.vis),
        }];
        for (i, buf) in [
            b.table.buffer(),
            b.pool.buffer(),
            b.brick_info.buffer(),
            b.counters.buffer(),
            b.fb_slot.buffer(),
            b.fb_points.buffer(),
            b.fb_masks.buffer(),
            b.film.buffer(),
        ]
        .into_iter()
        .enumerate()
        {
            frame_entries.push(wgpu::BindGroupEntry {
                binding: i as u32 + 1,
                resource: buf.as_entire_binding(),
            });
        }
        let frame_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("frame"),
            layout: &p.frame_bgl,
            entries: &frame_entries,
        });
        let args_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("dispatch args"),
            layout: &p.args_bgl,
            entries: &entries(&[b.args.buffer()]),
        });
        let batch_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("batch"),
            layout: &p.batch_bgl,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: sized(b.batches.buffer(), size_of::<layout::Batch>() as u64),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&maps.sampled),
                },
            ],
        });

        // Timestamps: G-buffer, touch, per batch (maps, fill), shade.
        let queries = 2 * (3 + 2 * plan.batches);
        if self.timestamps && self.query_set.as_ref().is_none_or(|(n, _)| *n < queries) {
            self.query_set = Some((
                queries,
                device.create_query_set(&wgpu::QuerySetDescriptor {
                    label: Some("phases"),
                    ty: wgpu::QueryType::Timestamp,
                    count: queries,
                }),
            ));
        }
        let qs = self
            .query_set
            .as_ref()
            .filter(|_| self.timestamps)
            .map(|(_, q)| q);
        let pass_ts = |begin: Option<u32>, end: Option<u32>| {
            qs.map(|query_set| wgpu::ComputePassTimestampWrites {
                query_set,
                beginning_of_pass_write_index: begin,
                end_of_pass_write_index: end,
            })
        };
        let groups = [&scene_bg, &frame_bg, &batch_bg];
        let render_ts = |begin: Option<u32>, end: Option<u32>| {
            qs.filter(|_| begin.is_some() || end.is_some())
                .map(|query_set| wgpu::RenderPassTimestampWrites {
                    query_set,
                    beginning_of_pass_write_index: begin,
                    end_of_pass_write_index: end,
                })
        };
        // Phase of each pair of queries, and the CPU clock's sums.
        #[derive(Clone, Copy, PartialEq)]
        enum Phase {
            GBuffer,
            Maps,
            Fill,
            Shade,
        }
        let mut phases: Vec<Phase> = Vec::new();
        let mut cpu = [0f64; 4];
        let timestamps = self.timestamps;
        let mut encoder = device.create_command_encoder(&Default::default());
        // Without timestamps each phase is submitted and waited for alone.
        let mut cut = |encoder: &mut wgpu::CommandEncoder, phase: Phase| -> Result<(), GpuError> {
            if timestamps {
                return Ok(());
            }
            let done =
                std::mem::replace(encoder, device.create_command_encoder(&Default::default()));
            let t = Instant::now();
            queue.submit([done.finish()]);
            device
                .poll(wgpu::PollType::wait_indefinitely())
                .map_err(|e| GpuError::Wgpu(e.to_string()))?;
            cpu[phase as usize] += t.elapsed().as_secs_f64();
            Ok(())
        };
        encoder.clear_buffer(b.table.buffer(), 0, None);
        encoder.clear_buffer(b.counters.buffer(), 0, None);
        cut(&mut encoder, Phase::Fill)?;
        // The draws of view `v`: one indirect call where the device draws
        // instances from any first instance, else one call per draw.
        let multi = self.multi_draw;
        let draw_view = |pass: &mut wgpu::RenderPass<'_>, v: usize| {
            let (first, count) = lists.views[v];
            if count == 0 {
                return;
            }
            if multi {
                pass.multi_draw_indirect(b.draws.buffer(), first as u64 * 16, count);
            } else {
                for d in &lists.draws[first as usize..(first + count) as usize] {
                    pass.draw(
                        d.first_vertex..d.first_vertex + d.vertex_count,
                        d.first_instance..d.first_instance + d.instance_count,
                    );
                }
            }
        };
        // 1. The visibility buffer.
        {
            let q = phases.len() as u32 * 2;
            phases.push(Phase::GBuffer);
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("gbuffer"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &targets.vis,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &targets.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(0.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: render_ts(Some(q), Some(q + 1)),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&p.gbuffer);
            pass.set_bind_group(0, &raster_bg, &[]);
            let camera = (views.len() as u64 - 1) * plan.view_stride;
            pass.set_bind_group(1, &view_bg, &[camera as u32]);
            draw_view(&mut pass, views.len() - 1);
        }
        cut(&mut encoder, Phase::GBuffer)?;
        // 2. Steps 1-2 and brick allocation.
        {
            let q = phases.len() as u32 * 2;
            phases.push(Phase::Fill);
            let mut pass = compute_pass(
                &mut encoder,
                "touch",
                pass_ts(Some(q), Some(q + 1)),
                groups,
                0,
            );
            pass.set_pipeline(&p.touch);
            pass.dispatch_workgroups(plan.width.div_ceil(8), plan.height.div_ceil(8), 1);
            pass.set_pipeline(&p.args);
            pass.set_bind_group(3, &args_bg, &[]);
            pass.dispatch_workgroups(1, 1, 1);
        }
        cut(&mut encoder, Phase::Fill)?;
        // 3. Per batch: the depth maps, then the fill.
        for k in 0..plan.batches {
            let first = k * plan.batch;
            let count = plan.batch.min(plan.lights - first);
            let q = phases.len() as u32 * 2;
            phases.push(Phase::Maps);
            let mut faces = Vec::new();
            for j in 0..count {
                let li = first + j;
                let n = if scene.lights[li as usize].is_directional() {
                    1
                } else {
                    6
                };
                faces.extend((0..n).map(|f| (j, li, f)));
            }
            for (fi, &(j, li, f)) in faces.iter().enumerate() {
                let begin = (fi == 0).then_some(q);
                let end = (fi + 1 == faces.len()).then_some(q + 1);
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("depth map"),
                    color_attachments: &[],
                    depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                        view: &maps.faces[(6 * j + f) as usize],
                        depth_ops: Some(wgpu::Operations {
                            load: wgpu::LoadOp::Clear(1.0),
                            store: wgpu::StoreOp::Store,
                        }),
                        stencil_ops: None,
                    }),
                    timestamp_writes: render_ts(begin, end),
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                pass.set_pipeline(&p.shadow);
                pass.set_bind_group(0, &raster_bg, &[]);
                let at = (6 * li + f) as u64 * plan.view_stride;
                pass.set_bind_group(1, &view_bg, &[at as u32]);
                draw_view(&mut pass, (6 * li + f) as usize);
            }
            cut(&mut encoder, Phase::Maps)?;
            let q = phases.len() as u32 * 2;
            phases.push(Phase::Fill);
            {
                let offset = (k as u64 * plan.batch_stride) as u32;
                let mut pass = compute_pass(
                    &mut encoder,
                    "fill",
                    pass_ts(Some(q), Some(q + 1)),
                    groups,
                    offset,
                );
                pass.set_pipeline(&p.fill_bricks);
                pass.dispatch_workgroups_indirect(b.args.buffer(), 0);
                pass.set_pipeline(&p.fill_fallback);
                pass.dispatch_workgroups_indirect(b.args.buffer(), 16);
            }
            cut(&mut encoder, Phase::Fill)?;
        }
        // 4. Formula (2), or (1) where m = 0.
        {
            let q = phases.len() as u32 * 2;
            phases.push(Phase::Shade);
            let mut pass = compute_pass(
                &mut encoder,
                "shade",
                pass_ts(Some(q), Some(q + 1)),
                groups,
                0,
            );
            pass.set_pipeline(&p.shade);
            pass.dispatch_workgroups(plan.width.div_ceil(8), plan.height.div_ceil(8), 1);
        }
        cut(&mut encoder, Phase::Shade)?;
        let used = phases.len() as u32 * 2;
        if let Some(qs) = qs {
            let resolve = b.query_resolve.get(device, used as u64 * 8);
            encoder.resolve_query_set(qs, 0..used, resolve, 0);
        }
        let work = queue.submit([encoder.finish()]);
        device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(work),
                timeout: None,
            })
            .map_err(|e| GpuError::Wgpu(e.to_string()))?;
        let shade_done = Instant::now();

        // 5. Readback: the film, the counters, the timestamps.
        let query_bytes = if qs.is_some() { used as u64 * 8 } else { 0 };
        let readback_bytes = film_bytes + COUNTER_BYTES + query_bytes;
        let readback = b.readback.get(device, readback_bytes);
        let mut copy = device.create_command_encoder(&Default::default());
        copy.copy_buffer_to_buffer(b.film.buffer(), 0, readback, 0, film_bytes);
        copy.copy_buffer_to_buffer(b.counters.buffer(), 0, readback, film_bytes, COUNTER_BYTES);
        if query_bytes > 0 {
            copy.copy_buffer_to_buffer(
                b.query_resolve.buffer(),
                0,
                readback,
                film_bytes + COUNTER_BYTES,
                query_bytes,
            );
        }
        queue.submit([copy.finish()]);
        let data = map_read(device, readback, readback_bytes)?;
        let floats: &[f32] = bytemuck::cast_slice(&data[..film_bytes as usize]);
        let mut film = Film::new(plan.width, plan.height);
        for (px, c) in film.pixels.iter_mut().zip(floats.chunks_exact(3)) {
            *px = Vec3::new(c[0], c[1], c[2]);
        }
        let counters: [u32; 4] = bytemuck::pod_read_unaligned(
            &data[film_bytes as usize..(film_bytes + COUNTER_BYTES) as usize],
        );
        let mut sums = [0f64; 4];
        if query_bytes > 0 {
            let ticks: &[u64] =
                bytemuck::cast_slice(&data[(film_bytes + COUNTER_BYTES) as usize..]);
            let period = queue.get_timestamp_period() as f64 * 1e-9;
            for (k, ph) in phases.iter().enumerate() {
                let dt = ticks[2 * k + 1].saturating_sub(ticks[2 * k]);
                sums[*ph as usize] += dt as f64 * period;
            }
        } else {
            sums = cpu;
        }
        drop(data);
        readback.unmap();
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
                batches: plan.batches,
                lights_per_batch: plan.batch,
                attempts: 0,
                triangles: g.geometry.triangles,
                map_triangles: lists.map_triangles(),
            },
        };
        Ok((film, timings, counters[0], counters[1]))
    }

    /// The masks of every light point the last frame filled (every cell of
    /// every allocated brick that lies in its level's lattice), for tests
    /// and tools: copies the pool back.
    pub fn mesh_masks(&self) -> Result<Vec<PointMask>, GpuError> {
        let Some(plan) = self.last else {
            return Ok(Vec::new());
        };
        let b = &self.buffers;
        let counters = map_copy(
            &self.device,
            &self.queue,
            b.counters.buffer(),
            COUNTER_BYTES,
        )?;
        let counters: [u32; 4] = bytemuck::pod_read_unaligned(&counters[..16]);
        let bricks = counters[0].min(plan.capacity) as u64;
        if bricks == 0 {
            return Ok(Vec::new());
        }
        let words = plan.words as usize;
        let info = map_copy(
            &self.device,
            &self.queue,
            b.brick_info.buffer(),
            bricks * 16,
        )?;
        let info: Vec<[u32; 4]> = bytemuck::pod_collect_to_vec(&info);
        let pool = map_copy(
            &self.device,
            &self.queue,
            b.pool.buffer(),
            bricks * 64 * words as u64 * 4,
        )?;
        let pool: Vec<u32> = bytemuck::pod_collect_to_vec(&pool);
        let mut out = Vec::with_capacity(bricks as usize * 64);
        for (slot, rec) in info.iter().enumerate() {
            let level = rec[0] as usize;
            let dims = self.last_levels[level];
            for cell in 0..64u32 {
                let c = [
                    rec[1] * 4 + (cell & 3),
                    rec[2] * 4 + ((cell >> 2) & 3),
                    rec[3] * 4 + (cell >> 4),
                ];
                if (0..3).any(|a| c[a] >= dims[a]) {
                    continue;
                }
                let mask = (0..words)
                    .map(|w| pool[(slot * words + w) * 64 + cell as usize])
                    .collect();
                out.push(PointMask {
                    level,
                    cell: c,
                    mask,
                });
            }
        }
        Ok(out)
    }
}

/// Maps `size` bytes of a MAP_READ buffer and copies them out.
fn map_read(device: &wgpu::Device, buffer: &wgpu::Buffer, size: u64) -> Result<Vec<u8>, GpuError> {
    let (tx, rx) = std::sync::mpsc::channel();
    buffer.map_async(wgpu::MapMode::Read, 0..size, move |r| {
        let _ = tx.send(r);
    });
    device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| GpuError::Wgpu(e.to_string()))?;
    rx.recv()
        .map_err(|e| GpuError::Wgpu(e.to_string()))?
        .map_err(|e| GpuError::Wgpu(e.to_string()))?;
    let view = buffer
        .get_mapped_range(0..size)
        .map_err(|e| GpuError::Wgpu(e.to_string()))?;
    Ok(view.to_vec())
}

/// Copies `size` bytes of `src` into a fresh readback buffer and reads them.
fn map_copy(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    src: &wgpu::Buffer,
    size: u64,
) -> Result<Vec<u8>, GpuError> {
    let size = size.next_multiple_of(4);
    let dst = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("copy back"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = device.create_command_encoder(&Default::default());
    enc.copy_buffer_to_buffer(src, 0, &dst, 0, size);
    queue.submit([enc.finish()]);
    let data = map_read(device, &dst, size)?;
    dst.unmap();
    Ok(data)
}

/// A compute pass with the scene, frame and batch bind groups (`groups`, in
/// that order) bound, the batch's uniforms at `offset`: every compute pass of
/// a frame binds these three.
fn compute_pass<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    label: &str,
    timestamp_writes: Option<wgpu::ComputePassTimestampWrites<'_>>,
    groups: [&wgpu::BindGroup; 3],
    offset: u32,
) -> wgpu::ComputePass<'e> {
    let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
        label: Some(label),
        timestamp_writes,
    });
    pass.set_bind_group(0, groups[0], &[]);
    pass.set_bind_group(1, groups[1], &[]);
    pass.set_bind_group(2, groups[2], &[offset]);
    pass
}
