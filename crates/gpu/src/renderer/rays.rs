//! The scene's BVH for the passes that trace rays: built on the CPU by
//! `SceneAccel` as the CPU renderer builds it, uploaded once; on frames that
//! move objects only the top level is rebuilt, and written over the old one
//! in place.

use glam::Affine3A;
use lightmesh_core::accel::SceneAccel;
use lightmesh_core::scene::{Scene, Shape};

use super::GpuRenderer;
use crate::GpuError;
use crate::bvh::{BvhUpload, TopUpload};
use crate::tracer::BvhBuffers;

/// What identifies the bottom level: each object's mesh (by address) or
/// sphere (by its numbers).
fn shapes(scene: &Scene) -> Vec<(usize, [u32; 4])> {
    scene
        .objects
        .iter()
        .map(|o| match &o.shape {
            Shape::Mesh(m) => (std::sync::Arc::as_ptr(m) as usize, [0; 4]),
            Shape::Sphere(s) => (
                0,
                [s.center.x, s.center.y, s.center.z, s.radius].map(f32::to_bits),
            ),
        })
        .collect()
}

/// The uploaded BVH and what it was built from.
pub(super) struct RayScene {
    accel: SceneAccel,
    shapes: Vec<(usize, [u32; 4])>,
    placements: Vec<Affine3A>,
    /// Where the top level's nodes start.
    mesh_nodes: u32,
    buffers: BvhBuffers,
}

impl RayScene {
    pub(super) fn group(&self) -> &wgpu::BindGroup {
        &self.buffers.group
    }
}

impl GpuRenderer {
    /// The BVH of `scene` on the GPU, built or brought up to date: where
    /// only placements changed, the top level is rebuilt and written over
    /// the old one in place (the meshes' trees stay); returns the bytes
    /// uploaded.
    pub(super) fn ensure_rays(&mut self, scene: &Scene) -> Result<u64, GpuError> {
        let shapes = shapes(scene);
        let placements: Vec<Affine3A> = scene.objects.iter().map(|o| o.world_from_object).collect();
        let accel = match self.rays.take() {
            Some(r) if r.shapes == shapes && r.placements == placements => {
                self.rays = Some(r);
                return Ok(0);
            }
            Some(mut r) if r.shapes == shapes => {
                let moves: Vec<(usize, Affine3A)> = placements
                    .iter()
                    .enumerate()
                    .filter(|&(i, p)| r.placements[i] != *p)
                    .map(|(i, p)| (i, *p))
                    .collect();
                r.accel.set_transforms(&moves);
                let top = TopUpload::new(&r.accel, r.mesh_nodes)?;
                if let Some(bytes) = r.buffers.write_top(&self.queue, r.mesh_nodes, &top) {
                    r.placements = placements;
                    self.rays = Some(r);
                    return Ok(bytes);
                }
                r.accel
            }
            _ => SceneAccel::build(scene),
        };
        let first = self.geometry.geometry.first_triangles(scene.objects.len());
        let up = BvhUpload::new(&accel, &first)?;
        let max_binding = self
            .limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size);
        up.check_fits(max_binding)?;
        let buffers = BvhBuffers::new(&self.device, &self.pipelines.bvh_bgl, &up, max_binding);
        self.rays = Some(RayScene {
            accel,
            shapes,
            placements,
            mesh_nodes: up.mesh_nodes,
            buffers,
        });
        Ok(up.bytes())
    }
}
