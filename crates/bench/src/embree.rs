//! The same scenes and rays through Embree 3 (Debian's `libembree-dev`, via the
//! `embree3` crate), for a side-by-side throughput comparison. Every object is
//! flattened into world space: Embree gets a single-level scene, the most
//! favourable layout for it.

use embree3::{
    BufferUsage, BuildQuality, Device, Format, GeometryKind, IntersectContext, Ray as ERay, RayHit,
    Scene as EScene,
};
use lightmesh_core::prelude::*;

pub struct Embree {
    scene: EScene<'static>,
}

impl Embree {
    pub fn build(scene: &Scene) -> Embree {
        let device = Device::new().expect("Embree device");
        let mut es = device.create_scene().expect("Embree scene");
        es.set_build_quality(BuildQuality::HIGH);
        for o in &scene.objects {
            let m = o.world_from_object;
            match &o.shape {
                Shape::Mesh(mesh) => {
                    if mesh.indices.is_empty() {
                        continue;
                    }
                    let mut g = device
                        .create_geometry(GeometryKind::TRIANGLE)
                        .expect("geometry");
                    let verts: Vec<[f32; 3]> = mesh
                        .positions
                        .iter()
                        .map(|p| m.transform_point3(*p).to_array())
                        .collect();
                    g.set_new_buffer::<[f32; 3]>(
                        BufferUsage::VERTEX,
                        0,
                        Format::FLOAT3,
                        12,
                        verts.len(),
                    )
                    .expect("vertex buffer")
                    .copy_from_slice(&verts);
                    g.set_new_buffer::<[u32; 3]>(
                        BufferUsage::INDEX,
                        0,
                        Format::UINT3,
                        12,
                        mesh.indices.len(),
                    )
                    .expect("index buffer")
                    .copy_from_slice(&mesh.indices);
                    let g = g.commit();
                    es.attach_geometry(&g);
                }
                Shape::Sphere(s) => {
                    let mut g = device
                        .create_geometry(GeometryKind::SPHERE_POINT)
                        .expect("geometry");
                    let c = m.transform_point3(s.center);
                    let r = s.radius * m.matrix3.x_axis.length();
                    g.set_new_buffer::<[f32; 4]>(BufferUsage::VERTEX, 0, Format::FLOAT4, 16, 1)
                        .expect("sphere buffer")
                        .copy_from_slice(&[[c.x, c.y, c.z, r]]);
                    let g = g.commit();
                    es.attach_geometry(&g);
                }
            }
        }
        es.commit();
        Embree { scene: es }
    }

    #[inline]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<f32> {
        let mut ctx = IntersectContext::incoherent();
        let mut rh = RayHit::from(ERay::segment(
            ray.o.to_array(),
            ray.d.to_array(),
            0.0,
            t_max,
        ));
        self.scene.intersect(&mut ctx, &mut rh);
        rh.hit.is_valid().then_some(rh.ray.tfar)
    }

    #[inline]
    pub fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        let mut ctx = IntersectContext::incoherent();
        let mut r = ERay::segment(ray.o.to_array(), ray.d.to_array(), 0.0, t_max);
        self.scene.occluded(&mut ctx, &mut r)
    }
}
