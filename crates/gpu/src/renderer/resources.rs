//! The GPU's memory for a frame: growable buffers, the static geometry, the
//! size-dependent targets and depth maps, the frame's uploads and bind groups.

use std::num::NonZeroU64;

use lightmesh_core::scene::Scene;
use wgpu::util::DeviceExt;

use super::records::v4;
use super::{COUNTER_BYTES, FrameInput, GpuRenderer, Plan};
use crate::geometry::{self, DrawLists, SceneGeometry};
use crate::{GpuError, layout};

/// A buffer that is recreated when a larger one is needed.
pub(super) struct Grow {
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
    pub(super) fn get(&mut self, device: &wgpu::Device, size: u64) -> &wgpu::Buffer {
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

    /// [`Grow::get`], a new buffer starting with the old one's bytes.
    pub(super) fn get_keeping(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        size: u64,
    ) -> &wgpu::Buffer {
        let old = self.buffer.take();
        self.buffer = old.clone();
        let new = self.get(device, size);
        if let Some(old) = old.filter(|o| o != new) {
            let mut copy = device.create_command_encoder(&Default::default());
            copy.copy_buffer_to_buffer(&old, 0, new, 0, old.size());
            queue.submit([copy.finish()]);
        }
        self.buffer.as_ref().expect("just made")
    }

    /// The buffer, at least `data.len()` bytes, holding `data`.
    pub(super) fn write(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        data: &[u8],
    ) -> &wgpu::Buffer {
        let b = self.get(device, data.len() as u64);
        if !data.is_empty() {
            queue.write_buffer(b, 0, data);
        }
        b
    }

    pub(super) fn buffer(&self) -> &wgpu::Buffer {
        self.buffer.as_ref().expect("created this frame")
    }
}

/// The static scene data on the GPU.
pub(super) struct GeometryBuffers {
    pub(super) geometry: SceneGeometry,
    positions: wgpu::Buffer,
    attributes: wgpu::Buffer,
    indices: wgpu::Buffer,
    texels: wgpu::Buffer,
}

/// Targets that depend on the image size.
pub(super) struct Targets {
    width: u32,
    height: u32,
    pub(super) vis: wgpu::TextureView,
    pub(super) depth: wgpu::TextureView,
}

/// The batch's depth maps: `6 * lights` layers.
pub(super) struct DepthMaps {
    resolution: u32,
    layers: u32,
    sampled: wgpu::TextureView,
    pub(super) faces: Vec<wgpu::TextureView>,
}

/// Everything a frame binds beyond the static geometry.
pub(super) struct Buffers {
    frame: Grow,
    objects: Grow,
    materials: Grow,
    lights: Grow,
    levels: Grow,
    views: Grow,
    view_uniforms: Grow,
    batches: Grow,
    pub(super) table: Grow,
    pub(super) pool: Grow,
    pub(super) brick_info: Grow,
    pub(super) counters: Grow,
    pub(super) args: Grow,
    fb_slot: Grow,
    fb_points: Grow,
    fb_masks: Grow,
    pub(super) film: Grow,
    instances: Grow,
    pub(super) draws: Grow,
    pub(super) readback: Grow,
    pub(super) query_resolve: Grow,
    changes: Grow,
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

pub(crate) fn upload(device: &wgpu::Device, label: &str, data: &[u8]) -> wgpu::Buffer {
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
    pub(super) fn new(
        device: &wgpu::Device,
        scene: &Scene,
        limits: &wgpu::Limits,
    ) -> Result<Self, GpuError> {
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
    pub(super) fn new() -> Self {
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
            changes: Grow::new("changes", st),
        }
    }
}

/// The bind groups of one frame.
pub(super) struct BindGroups {
    pub(super) raster: wgpu::BindGroup,
    pub(super) view: wgpu::BindGroup,
    pub(super) scene: wgpu::BindGroup,
    pub(super) frame: wgpu::BindGroup,
    pub(super) args: wgpu::BindGroup,
    pub(super) batch: wgpu::BindGroup,
    /// The retrace pass's changes (group 3).
    pub(super) changes: wgpu::BindGroup,
}

impl BindGroups {
    /// The scene, frame and batch groups that every compute pass binds.
    pub(super) fn compute(&self) -> [&wgpu::BindGroup; 3] {
        [&self.scene, &self.frame, &self.batch]
    }
}

impl GpuRenderer {
    pub(super) fn ensure_targets(&mut self, width: u32, height: u32) {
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

    pub(super) fn ensure_depth_maps(&mut self, resolution: u32, lights: u32) {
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

    /// Writes the frame's records (frame, objects, materials, lights, levels,
    /// views, batches, draw lists) and sizes its buffers; returns the film's
    /// bytes and the draw lists.
    pub(super) fn upload_frame(
        &mut self,
        scene: &Scene,
        plan: &Plan,
        input: &FrameInput,
    ) -> (u64, DrawLists) {
        let FrameInput {
            levels,
            lights,
            views,
            objects,
            carry,
        } = *input;
        let res = self.settings.cube_resolution;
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
                if self.settings.shadow_maps_only {
                    1
                } else if self.settings.masks == crate::Masks::Rays {
                    2
                } else {
                    0
                },
            ],
            cube: [
                res,
                plan.batch,
                plan.depth,
                (self.settings.method == crate::GpuMethod::Lmm) as u32,
            ],
            reference: match self.settings.method {
                crate::GpuMethod::Reference { samples } => {
                    let (su, sv) = lightmesh_core::integrator::sample_grid(samples);
                    [1, su, sv, 0]
                }
                _ => [0; 4],
            },
            carry: carry.map_or([0; 4], |c| [c.bricks, c.boxes, 0, 0]),
        };
        let materials = geometry::material_records(scene, &self.geometry.geometry);
        b.frame.write(device, queue, bytemuck::bytes_of(&frame));
        b.objects
            .write(device, queue, bytemuck::cast_slice(objects));
        b.changes.write(
            device,
            queue,
            bytemuck::cast_slice(carry.map_or(&[0u32][..], |c| &c.data)),
        );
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
        let (pool_bytes, info_bytes) = (
            plan.capacity as u64 * 64 * plan.words as u64 * 4,
            plan.capacity as u64 * 16,
        );
        if carry.is_some() {
            // The kept bricks stay where the table says they are.
            b.pool.get_keeping(device, queue, pool_bytes);
            b.brick_info.get_keeping(device, queue, info_bytes);
        } else {
            b.pool.get(device, pool_bytes);
            b.brick_info.get(device, info_bytes);
        }
        b.counters.get(device, COUNTER_BYTES);
        b.args.get(device, 32);
        b.fb_slot.get(device, pixels * plan.depth as u64 * 4);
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
        (film_bytes, lists)
    }

    /// The frame's bind groups over the buffers `upload_frame` sized.
    pub(super) fn bind_groups(&self) -> BindGroups {
        let device = &self.device;
        let b = &self.buffers;
        let g = &self.geometry;
        let p = &self.pipelines;
        let targets = self
            .targets
            .as_ref()
            .expect("made by ensure_targets and ensure_depth_maps before the passes");
        let maps = self
            .depth_maps
            .as_ref()
            .expect("made by ensure_targets and ensure_depth_maps before the passes");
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
        let changes_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("changes"),
            layout: &p.changes_bgl,
            entries: &[wgpu::BindGroupEntry {
                binding: 1,
                resource: b.changes.buffer().as_entire_binding(),
            }],
        });
        BindGroups {
            changes: changes_bg,
            raster: raster_bg,
            view: view_bg,
            scene: scene_bg,
            frame: frame_bg,
            args: args_bg,
            batch: batch_bg,
        }
    }
}
