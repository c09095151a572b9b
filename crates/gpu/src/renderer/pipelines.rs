//! The bind-group layouts and the render and compute pipelines, built once
//! per device.

use std::borrow::Cow;

use crate::{LMM1_WGSL, RASTER_WGSL};

pub(super) struct Pipelines {
    pub(super) raster_bgl: wgpu::BindGroupLayout,
    pub(super) view_bgl: wgpu::BindGroupLayout,
    pub(super) scene_bgl: wgpu::BindGroupLayout,
    pub(super) frame_bgl: wgpu::BindGroupLayout,
    pub(super) batch_bgl: wgpu::BindGroupLayout,
    pub(super) args_bgl: wgpu::BindGroupLayout,
    pub(super) bvh_bgl: wgpu::BindGroupLayout,
    /// The retrace pass's changes (`shaders/masks.wgsl`).
    pub(super) changes_bgl: wgpu::BindGroupLayout,
    pub(super) gbuffer: wgpu::RenderPipeline,
    pub(super) shadow: wgpu::RenderPipeline,
    pub(super) touch: wgpu::ComputePipeline,
    pub(super) args: wgpu::ComputePipeline,
    pub(super) fill_bricks: wgpu::ComputePipeline,
    pub(super) fill_fallback: wgpu::ComputePipeline,
    pub(super) shade: wgpu::ComputePipeline,
    /// The pipelines that trace rays, compiled on first use.
    pub(super) traced: Traced,
}

/// A pipeline that traces rays through the BVH.
#[derive(Clone, Copy)]
pub(super) enum TracedEntry {
    /// Touch, following mirrors and camera rays through the BVH.
    Touch,
    /// Shade, following mirrors, fallback points lit by shadow segments.
    Shade,
    /// The bricks' masks by rays (`Masks::Rays`).
    FillBricks,
    /// RRTA: camera rays, shadow segments and mirrors.
    Rrta,
    /// The carried bricks' bits that moved lights and objects may have
    /// changed, traced again (binds the changes as group 3).
    Retrace,
}

/// The pipelines that trace rays, each compiled when a frame first needs
/// it: with the traversal inlined they are large (lavapipe spends seconds
/// compiling each), and a frame of LMM1 by depth maps without mirrors needs
/// none of them.
pub(super) struct Traced {
    module: wgpu::ShaderModule,
    layout: wgpu::PipelineLayout,
    /// `layout` and the changes.
    retrace_layout: wgpu::PipelineLayout,
    cells: [std::cell::OnceCell<wgpu::ComputePipeline>; 5],
}

impl Traced {
    /// The pipeline of `entry`, compiled now if it was not yet.
    pub(super) fn get(&self, device: &wgpu::Device, entry: TracedEntry) -> &wgpu::ComputePipeline {
        let name = match entry {
            TracedEntry::Touch => "touch",
            TracedEntry::Shade => "shade",
            TracedEntry::FillBricks => "fill_bricks_rays",
            TracedEntry::Rrta => "rrta",
            TracedEntry::Retrace => "retrace_bricks",
        };
        let layout = match entry {
            TracedEntry::Retrace => &self.retrace_layout,
            _ => &self.layout,
        };
        self.cells[entry as usize].get_or_init(|| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(name),
                layout: Some(layout),
                module: &self.module,
                entry_point: Some(name),
                compilation_options: Default::default(),
                cache: None,
            })
        })
    }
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

impl Pipelines {
    pub(super) fn new(device: &wgpu::Device) -> Self {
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
        let bvh_bgl = crate::tracer::bvh_layout(device);
        let rays_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("rrta"),
            bind_group_layouts: &[Some(&scene_bgl), Some(&frame_bgl), Some(&bvh_bgl)],
            immediate_size: 0,
        });
        let changes_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("changes"),
            entries: &[storage(1, true, S::COMPUTE)],
        });
        let retrace_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("retrace"),
            bind_group_layouts: &[
                Some(&scene_bgl),
                Some(&frame_bgl),
                Some(&bvh_bgl),
                Some(&changes_bgl),
            ],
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
        // The untraced variants: TRACE_RAYS off (touch and shade).
        let untraced = [("TRACE_RAYS", 0.0)];
        let compute = |entry: &str, layout| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(layout),
                module: &lmm1,
                entry_point: Some(entry),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &untraced,
                    ..Default::default()
                },
                cache: None,
            })
        };
        Self {
            // Touch and shade bind the BVH (an empty one here: their traced
            // variants are in `traced`).
            touch: compute("touch", &rays_layout),
            args: compute("dispatch_args", &args_layout),
            fill_bricks: compute("fill_bricks", &compute_layout),
            fill_fallback: compute("fill_fallback", &compute_layout),
            shade: compute("shade", &rays_layout),
            traced: Traced {
                module: lmm1.clone(),
                layout: rays_layout.clone(),
                retrace_layout,
                cells: Default::default(),
            },
            raster_bgl,
            view_bgl,
            scene_bgl,
            frame_bgl,
            batch_bgl,
            args_bgl,
            bvh_bgl,
            changes_bgl,
            gbuffer,
            shadow,
        }
    }
}
