//! [`GpuTracer`]: rays traced on the GPU by the compute traversal of
//! `shaders/trace.wgsl` over the scene's two-level structure
//! ([`crate::bvh`]), a batch of rays at a time. The renderer's passes call
//! the same WGSL functions; this type gives them to tests (against the
//! CPU's [`lightmesh_core::accel::SceneAccel`] and brute force) and to the
//! rays-per-second benchmark.

use lightmesh_core::accel::{Hit, SceneAccel};
use lightmesh_core::geometry::Ray;
use lightmesh_core::scene::Scene;
use wgpu::util::DeviceExt;

use crate::bvh::{BvhUpload, TopUpload};
use crate::geometry::{SceneGeometry, object_record};
use crate::layout;
use crate::renderer::{map_copy, open_adapter, upload};
use crate::{GpuError, TRACE_RAYS_WGSL};

/// Rays per dispatch row: `x` workgroups of 64 threads, more rows along `y`.
const ROW_GROUPS: u32 = 32768;

/// The scene's structure on a GPU, with the two ray kernels.
pub struct GpuTracer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    closest: wgpu::ComputePipeline,
    any: wgpu::ComputePipeline,
    rays_bgl: wgpu::BindGroupLayout,
    scene_group: wgpu::BindGroup,
    bvh_group: wgpu::BindGroup,
    /// The deepest tree uploaded, in levels of nodes.
    depth: u32,
    max_rays: u64,
}

fn storage(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: true },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn uniform(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        ..storage(binding)
    }
}

/// The bind-group layout of the traversal's buffers (group 2, bindings
/// 8-12 of `shaders/trace.wgsl`).
pub(crate) fn bvh_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("bvh"),
        entries: &[
            storage(8),
            storage(9),
            storage(10),
            storage(11),
            uniform(12),
        ],
    })
}

/// The traversal's buffers, bound as [`bvh_layout`], with room for the top
/// level to be written again in place when objects move
/// ([`BvhBuffers::write_top`]): the meshes' trees are uploaded once.
pub(crate) struct BvhBuffers {
    nodes: wgpu::Buffer,
    items: wgpu::Buffer,
    info: wgpu::Buffer,
    /// Records the node and item buffers hold.
    node_room: u64,
    item_room: u64,
    pub(crate) group: wgpu::BindGroup,
}

/// A buffer of `room` records of `T`, starting with `data`, that the queue
/// may write again.
fn with_room<T: bytemuck::Pod>(
    device: &wgpu::Device,
    label: &str,
    data: &[T],
    room: u64,
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    let bytes: &[u8] = bytemuck::cast_slice(data);
    let size = (room * size_of::<T>() as u64)
        .max(bytes.len() as u64)
        .max(16)
        .next_multiple_of(16);
    let mut contents = bytes.to_vec();
    contents.resize(size as usize, 0);
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: &contents,
        usage: usage | wgpu::BufferUsages::COPY_DST,
    })
}

impl BvhBuffers {
    /// The buffers of `up`, with room for a top level twice as large within
    /// `max_binding` bytes a buffer.
    pub(crate) fn new(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        up: &BvhUpload,
        max_binding: u64,
    ) -> Self {
        // The room, within the binding limit (and at least `up` itself,
        // which `BvhUpload::check_fits` checked).
        let fit = |room: u64, len: usize, size: usize| {
            room.min(max_binding / size as u64).max(len as u64)
        };
        let top_nodes = up.nodes.len() as u64 - up.mesh_nodes as u64;
        let node_room = fit(
            up.nodes.len() as u64 + top_nodes.max(8),
            up.nodes.len(),
            size_of::<layout::BvhNode>(),
        );
        let item_room = fit(
            2 * (up.top_items.len() as u64).max(8),
            up.top_items.len(),
            8,
        );
        let storage = wgpu::BufferUsages::STORAGE;
        let nodes = with_room(device, "bvh nodes", &up.nodes, node_room, storage);
        let items = with_room(device, "bvh top items", &up.top_items, item_room, storage);
        let info = with_room(
            device,
            "bvh info",
            &[up.info],
            1,
            wgpu::BufferUsages::UNIFORM,
        );
        let blocks = upload(device, "bvh blocks", bytemuck::cast_slice(&up.blocks));
        let instances = upload(device, "bvh instances", bytemuck::cast_slice(&up.instances));
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("bvh"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 8,
                    resource: nodes.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 9,
                    resource: blocks.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 10,
                    resource: instances.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 11,
                    resource: items.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 12,
                    resource: info.as_entire_binding(),
                },
            ],
        });
        Self {
            nodes,
            items,
            info,
            node_room,
            item_room,
            group,
        }
    }

    /// Writes `top` (placed after `mesh_nodes` mesh nodes) over the top
    /// level; returns the bytes written, or `None` (nothing written) where
    /// it does not fit the room.
    pub(crate) fn write_top(
        &self,
        queue: &wgpu::Queue,
        mesh_nodes: u32,
        top: &TopUpload,
    ) -> Option<u64> {
        if mesh_nodes as u64 + top.nodes.len() as u64 > self.node_room
            || top.items.len() as u64 > self.item_room
        {
            return None;
        }
        let at = mesh_nodes as u64 * size_of::<layout::BvhNode>() as u64;
        let nodes: &[u8] = bytemuck::cast_slice(&top.nodes);
        let items: &[u8] = bytemuck::cast_slice(&top.items);
        if !nodes.is_empty() {
            queue.write_buffer(&self.nodes, at, nodes);
        }
        if !items.is_empty() {
            queue.write_buffer(&self.items, 0, items);
        }
        queue.write_buffer(&self.info, 0, bytemuck::bytes_of(&top.info));
        Some((nodes.len() + items.len() + size_of::<layout::BvhInfo>()) as u64)
    }
}

impl GpuTracer {
    /// Opens a Vulkan adapter and uploads `scene`'s structure (built here
    /// by [`SceneAccel::build`], exactly as the CPU builds it).
    pub fn new(scene: &Scene) -> Result<Self, GpuError> {
        scene.validate()?;
        let accel = SceneAccel::build(scene);
        let geometry = SceneGeometry::build(scene);
        let up = BvhUpload::new(&accel, &geometry.first_triangles(scene.objects.len()))?;
        let adapter = open_adapter()?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("lightmesh-gpu tracer"),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device(e.to_string()))?;
        let largest = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        up.check_fits(largest)?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("trace rays"),
            source: wgpu::ShaderSource::Wgsl(TRACE_RAYS_WGSL.into()),
        });
        let scene_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("trace scene"),
            entries: &[storage(4)],
        });
        let rays_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("rays"),
            entries: &[
                uniform(0),
                storage(1),
                wgpu::BindGroupLayoutEntry {
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage { read_only: false },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    ..storage(2)
                },
            ],
        });
        let bvh_bgl = bvh_layout(&device);
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("trace rays"),
            bind_group_layouts: &[Some(&scene_bgl), Some(&rays_bgl), Some(&bvh_bgl)],
            immediate_size: 0,
        });
        let pipeline = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let closest = pipeline("closest_rays");
        let any = pipeline("any_rays");
        let mut objects: Vec<_> = (0..scene.objects.len())
            .map(|i| object_record(scene, i))
            .collect();
        if objects.is_empty() {
            // A binding holds at least one record; the traversal reads none.
            objects.push(Default::default());
        }
        let objects = upload(&device, "objects", bytemuck::cast_slice(&objects));
        let scene_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("trace scene"),
            layout: &scene_bgl,
            entries: &[wgpu::BindGroupEntry {
                binding: 4,
                resource: objects.as_entire_binding(),
            }],
        });
        let bvh_group = BvhBuffers::new(&device, &bvh_bgl, &up, largest).group;
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Wgpu(e.to_string()));
        }
        Ok(Self {
            device,
            queue,
            info,
            closest,
            any,
            rays_bgl,
            scene_group,
            bvh_group,
            depth: up.depth,
            // Each ray takes 32 bytes in and out.
            max_rays: largest / 32,
        })
    }

    /// The adapter in use.
    pub fn adapter(&self) -> &wgpu::AdapterInfo {
        &self.info
    }

    /// Levels of nodes of the deepest tree uploaded.
    pub fn depth(&self) -> u32 {
        self.depth
    }

    /// Runs `pipeline` on `rays` (each with its `t_max`); two words of four
    /// per ray.
    fn run(
        &self,
        pipeline: &wgpu::ComputePipeline,
        rays: &[(Ray, f32)],
    ) -> Result<Vec<[u32; 4]>, GpuError> {
        let mut out = Vec::with_capacity(rays.len() * 2);
        for chunk in rays.chunks(self.max_rays.max(1) as usize) {
            out.extend(self.run_chunk(pipeline, chunk)?);
        }
        Ok(out)
    }

    fn run_chunk(
        &self,
        pipeline: &wgpu::ComputePipeline,
        rays: &[(Ray, f32)],
    ) -> Result<Vec<[u32; 4]>, GpuError> {
        if rays.is_empty() {
            return Ok(Vec::new());
        }
        let n = rays.len() as u32;
        let groups = n.div_ceil(64);
        let (gx, gy) = (groups.min(ROW_GROUPS), groups.div_ceil(ROW_GROUPS));
        let data: Vec<[f32; 8]> = rays
            .iter()
            .map(|(r, t)| [r.o.x, r.o.y, r.o.z, *t, r.d.x, r.d.y, r.d.z, 0.0])
            .collect();
        let device = &self.device;
        let count = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("ray count"),
            contents: bytemuck::cast_slice(&[n, gx * 64, 0, 0]),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let input = upload(device, "rays", bytemuck::cast_slice(&data));
        let bytes = rays.len() as u64 * 32;
        let output = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("hits"),
            size: bytes,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("rays"),
            layout: &self.rays_bgl,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: count.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: input.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: output.as_entire_binding(),
                },
            ],
        });
        let mut enc = device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &self.scene_group, &[]);
            pass.set_bind_group(1, &group, &[]);
            pass.set_bind_group(2, &self.bvh_group, &[]);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        self.queue.submit([enc.finish()]);
        let data = map_copy(device, &self.queue, &output, bytes)?;
        Ok(bytemuck::pod_collect_to_vec(&data))
    }

    /// The closest hit of each ray within its `t_max`:
    /// [`lightmesh_core::accel::Accelerator::intersect`] on the GPU.
    pub fn intersect(&self, rays: &[(Ray, f32)]) -> Result<Vec<Option<Hit>>, GpuError> {
        let words = self.run(&self.closest, rays)?;
        Ok(words
            .chunks_exact(2)
            .map(|w| {
                (w[0][2] != u32::MAX).then(|| Hit {
                    t: f32::from_bits(w[0][0]),
                    instance: w[0][1],
                    prim: w[0][2],
                    b1: f32::from_bits(w[0][3]),
                    b2: f32::from_bits(w[1][0]),
                })
            })
            .collect())
    }

    /// Whether anything meets each ray within its `t_max`:
    /// [`lightmesh_core::accel::Accelerator::occluded`] on the GPU.
    pub fn occluded(&self, rays: &[(Ray, f32)]) -> Result<Vec<bool>, GpuError> {
        let words = self.run(&self.any, rays)?;
        Ok(words.chunks_exact(2).map(|w| w[0][0] != 0).collect())
    }
}
