//! The same scenes and rays through Embree 3 (Debian's `libembree-dev`, via the
//! `embree3` crate), for a side-by-side throughput comparison, in two layouts:
//! [`Embree::build`] flattens every object into world space (a single-level
//! scene, the most favourable layout for Embree), [`Embree::build_instanced`]
//! gives Embree the same two levels as lightmesh (one instance per object over
//! one scene per distinct mesh).

use embree3::{
    BufferUsage, BuildQuality, Device, Format, GeometryKind, IntersectContext, Ray as ERay, RayHit,
    Scene as EScene,
};
use lightmesh_core::glam::Mat4;
use lightmesh_core::prelude::*;

pub struct Embree {
    scene: EScene<'static>,
    /// Scenes instanced by `scene` (two-level layout); kept alive with it.
    _children: Vec<EScene<'static>>,
}

/// A mesh's triangles, with vertices mapped by `m`.
fn mesh_geometry(device: &Device, mesh: &TriangleMesh, m: Affine3A) -> embree3::Geometry<'static> {
    let mut g = device
        .create_geometry(GeometryKind::TRIANGLE)
        .expect("geometry");
    let verts: Vec<[f32; 3]> = mesh
        .positions
        .iter()
        .map(|p| m.transform_point3(*p).to_array())
        .collect();
    g.set_new_buffer::<[f32; 3]>(BufferUsage::VERTEX, 0, Format::FLOAT3, 12, verts.len())
        .expect("vertex buffer")
        .copy_from_slice(&verts);
    g.set_new_buffer::<[u32; 3]>(BufferUsage::INDEX, 0, Format::UINT3, 12, mesh.indices.len())
        .expect("index buffer")
        .copy_from_slice(&mesh.indices);
    g.commit()
}

fn sphere_geometry(device: &Device, c: Vec3, r: f32) -> embree3::Geometry<'static> {
    let mut g = device
        .create_geometry(GeometryKind::SPHERE_POINT)
        .expect("geometry");
    g.set_new_buffer::<[f32; 4]>(BufferUsage::VERTEX, 0, Format::FLOAT4, 16, 1)
        .expect("sphere buffer")
        .copy_from_slice(&[[c.x, c.y, c.z, r]]);
    g.commit()
}

impl Embree {
    /// Two levels, like lightmesh's `SceneAccel`: one Embree scene per distinct
    /// mesh (shared meshes once), one instance per object with its transform.
    pub fn build_instanced(scene: &Scene) -> Embree {
        let device = Device::new().expect("Embree device");
        let mut top = device.create_scene().expect("Embree scene");
        top.set_build_quality(BuildQuality::HIGH);
        let (meshes, slot_of) = lightmesh_core::accel::distinct_meshes(&scene.objects);
        // One child scene per distinct mesh, then one per sphere.
        let mut children: Vec<EScene<'static>> = meshes
            .iter()
            .map(|mesh| {
                let mut s = device.create_scene().expect("Embree scene");
                s.set_build_quality(BuildQuality::HIGH);
                if !mesh.indices.is_empty() {
                    s.attach_geometry(&mesh_geometry(&device, mesh, Affine3A::IDENTITY));
                }
                s.commit();
                s
            })
            .collect();
        for (o, slot) in scene.objects.iter().zip(slot_of) {
            let child = match (&o.shape, slot) {
                (Shape::Mesh(mesh), _) if mesh.indices.is_empty() => continue,
                (Shape::Mesh(_), Some(i)) => i,
                (Shape::Mesh(_), None) => unreachable!("every mesh object has a slot"),
                (Shape::Sphere(sp), _) => {
                    let mut s = device.create_scene().expect("Embree scene");
                    s.attach_geometry(&sphere_geometry(&device, sp.center, sp.radius));
                    s.commit();
                    children.push(s);
                    children.len() - 1
                }
            };
            let mut inst = device
                .create_geometry(GeometryKind::INSTANCE)
                .expect("instance");
            inst.set_instanced_scene(&children[child]);
            inst.set_transform(0, &Mat4::from(o.world_from_object).to_cols_array());
            let inst = inst.commit();
            top.attach_geometry(&inst);
        }
        top.commit();
        Embree {
            scene: top,
            _children: children,
        }
    }

    /// Every object flattened into world space: one level.
    pub fn build(scene: &Scene) -> Embree {
        let device = Device::new().expect("Embree device");
        let mut es = device.create_scene().expect("Embree scene");
        es.set_build_quality(BuildQuality::HIGH);
        for o in &scene.objects {
            let m = o.world_from_object;
            match &o.shape {
                Shape::Mesh(mesh) if mesh.indices.is_empty() => {}
                Shape::Mesh(mesh) => {
                    es.attach_geometry(&mesh_geometry(&device, mesh, m));
                }
                Shape::Sphere(s) => {
                    let r = s.radius * m.matrix3.x_axis.length();
                    es.attach_geometry(&sphere_geometry(&device, m.transform_point3(s.center), r));
                }
            }
        }
        es.commit();
        Embree {
            scene: es,
            _children: Vec::new(),
        }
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
