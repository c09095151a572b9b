//! The frame's GPU passes, one function each, in the order `draw` records
//! them: the G-buffer, the retrace of carried masks, touch, per batch the
//! depth maps and the fill, shade.

use lightmesh_core::scene::Scene;

use super::pipelines::TracedEntry;
use super::resources::BindGroups;
use super::timing::{PassTimer, Phase};
use super::{GpuRenderer, Plan};
use crate::geometry::DrawLists;
use crate::layout;

/// Workgroups along x of a dispatch over bricks; more go along y
/// (`DISPATCH_X` in `shaders/lmm1.wgsl`).
const DISPATCH_X: u32 = 32768;

impl GpuRenderer {
    /// The draws of view `v`: one indirect call where the device draws
    /// instances from any first instance, else one call per draw.
    fn draw_view(&self, pass: &mut wgpu::RenderPass<'_>, lists: &DrawLists, v: usize) {
        let b = &self.buffers;
        let multi = self.multi_draw;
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
    }

    /// 1. The visibility buffer.
    pub(super) fn gbuffer_pass(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer<'_>,
        bg: &BindGroups,
        lists: &DrawLists,
        plan: &Plan,
        views: &[layout::View],
    ) {
        let p = &self.pipelines;
        let targets = self
            .targets
            .as_ref()
            .expect("made by ensure_targets and ensure_depth_maps before the passes");
        let q = timer.begin(Phase::GBuffer);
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
            timestamp_writes: timer.render_writes(Some(q), Some(q + 1)),
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&p.gbuffer);
        pass.set_bind_group(0, &bg.raster, &[]);
        let camera = (views.len() as u64 - 1) * plan.view_stride;
        pass.set_bind_group(1, &bg.view, &[camera as u32]);
        self.draw_view(&mut pass, lists, views.len() - 1);
    }

    /// 2. Steps 1-2 and brick allocation.
    pub(super) fn touch_pass(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer<'_>,
        bg: &BindGroups,
        plan: &Plan,
    ) {
        let p = &self.pipelines;
        let q = timer.begin(Phase::Fill);
        let mut pass = self.rays_pass(
            encoder,
            "touch",
            timer.compute_writes(Some(q), Some(q + 1)),
            bg,
        );
        pass.set_pipeline(if plan.traced {
            p.traced.get(&self.device, TracedEntry::Touch)
        } else {
            &p.touch
        });
        pass.dispatch_workgroups(plan.width.div_ceil(8), plan.height.div_ceil(8), 1);
        pass.set_bind_group(2, &bg.batch, &[0]);
        pass.set_pipeline(&p.args);
        pass.set_bind_group(3, &bg.args, &[]);
        pass.dispatch_workgroups(1, 1, 1);
    }

    /// 3a. Batch `k`'s depth maps: one pass per face (one per directional
    /// light), timed as one phase from the first face to the last.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn depth_map_passes(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer<'_>,
        scene: &Scene,
        bg: &BindGroups,
        lists: &DrawLists,
        plan: &Plan,
        k: u32,
    ) {
        let p = &self.pipelines;
        let maps = self
            .depth_maps
            .as_ref()
            .expect("made by ensure_targets and ensure_depth_maps before the passes");
        let first = k * plan.batch;
        let count = plan.batch.min(plan.lights - first);
        let q = timer.begin(Phase::Maps);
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
                timestamp_writes: timer.render_writes(begin, end),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&p.shadow);
            pass.set_bind_group(0, &bg.raster, &[]);
            let at = (6 * li + f) as u64 * plan.view_stride;
            pass.set_bind_group(1, &bg.view, &[at as u32]);
            self.draw_view(&mut pass, lists, (6 * li + f) as usize);
        }
    }

    /// 3b. Batch `k`'s fill: the allocated bricks, then the fallback points.
    pub(super) fn fill_pass(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer<'_>,
        bg: &BindGroups,
        plan: &Plan,
        k: u32,
    ) {
        let p = &self.pipelines;
        let b = &self.buffers;
        let q = timer.begin(Phase::Fill);
        let offset = (k as u64 * plan.batch_stride) as u32;
        let mut pass = compute_pass(
            encoder,
            "fill",
            timer.compute_writes(Some(q), Some(q + 1)),
            bg.compute(),
            offset,
        );
        pass.set_pipeline(&p.fill_bricks);
        pass.dispatch_workgroups_indirect(b.args.buffer(), 0);
        pass.set_pipeline(&p.fill_fallback);
        pass.dispatch_workgroups_indirect(b.args.buffer(), 16);
    }

    /// 4. Formula (2), or (1) where m = 0.
    pub(super) fn shade_pass(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer<'_>,
        bg: &BindGroups,
        plan: &Plan,
    ) {
        let p = &self.pipelines;
        let q = timer.begin(Phase::Shade);
        let mut pass = self.rays_pass(
            encoder,
            "shade",
            timer.compute_writes(Some(q), Some(q + 1)),
            bg,
        );
        pass.set_pipeline(if plan.traced {
            p.traced.get(&self.device, TracedEntry::Shade)
        } else {
            &p.shade
        });
        pass.dispatch_workgroups(plan.width.div_ceil(8), plan.height.div_ceil(8), 1);
    }

    /// The BVH's bind group: the scene's, or an empty one where the frame
    /// traces no ray.
    fn bvh_group(&self) -> &wgpu::BindGroup {
        self.rays.as_ref().map_or(&self.no_rays, |r| r.group())
    }

    /// A compute pass with the scene, frame and BVH bind groups bound: the
    /// passes that may trace rays (touch, fill by rays, shade, RRTA).
    fn rays_pass<'e>(
        &self,
        encoder: &'e mut wgpu::CommandEncoder,
        label: &str,
        timestamp_writes: Option<wgpu::ComputePassTimestampWrites<'_>>,
        bg: &BindGroups,
    ) -> wgpu::ComputePass<'e> {
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(label),
            timestamp_writes,
        });
        pass.set_bind_group(0, &bg.scene, &[]);
        pass.set_bind_group(1, &bg.frame, &[]);
        pass.set_bind_group(2, self.bvh_group(), &[]);
        pass
    }

    /// 3 (`Masks::Rays`): every allocated brick's masks by shadow segments.
    pub(super) fn fill_rays_pass(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer<'_>,
        bg: &BindGroups,
    ) {
        let q = timer.begin(Phase::Fill);
        let mut pass = self.rays_pass(
            encoder,
            "fill by rays",
            timer.compute_writes(Some(q), Some(q + 1)),
            bg,
        );
        pass.set_pipeline(
            self.pipelines
                .traced
                .get(&self.device, TracedEntry::FillBricks),
        );
        pass.dispatch_workgroups_indirect(self.buffers.args.buffer(), 0);
    }

    /// 2a (masks carried from the last frame): the `bricks` kept bricks'
    /// bits that moved lights and objects may have changed, traced again.
    pub(super) fn retrace_pass(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer<'_>,
        bg: &BindGroups,
        bricks: u32,
    ) {
        let q = timer.begin(Phase::Fill);
        let mut pass = self.rays_pass(
            encoder,
            "retrace",
            timer.compute_writes(Some(q), Some(q + 1)),
            bg,
        );
        pass.set_bind_group(3, &bg.changes, &[]);
        pass.set_pipeline(
            self.pipelines
                .traced
                .get(&self.device, TracedEntry::Retrace),
        );
        let x = bricks.min(DISPATCH_X);
        pass.dispatch_workgroups(x, bricks.div_ceil(x), 1);
    }

    /// RRTA: camera rays, shadow segments and mirrors through the BVH.
    pub(super) fn rrta_pass(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer<'_>,
        bg: &BindGroups,
        plan: &Plan,
    ) {
        let q = timer.begin(Phase::Shade);
        let mut pass = self.rays_pass(
            encoder,
            "rrta",
            timer.compute_writes(Some(q), Some(q + 1)),
            bg,
        );
        pass.set_pipeline(self.pipelines.traced.get(&self.device, TracedEntry::Rrta));
        pass.dispatch_workgroups(plan.width.div_ceil(8), plan.height.div_ceil(8), 1);
    }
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
