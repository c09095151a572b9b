//! Objects placed in the world: each one's bottom-level structure
//! ([`Blas`]) and transform ([`Placement`]), and the meshes that objects share.

use std::sync::Arc;

use glam::{Affine3A, Mat3A, Vec3};

use super::{MeshBvh, RayPre};
use crate::geometry::{Aabb, Ray};
use crate::scene::{Object, Shape};
use crate::shape::{Sphere, TriangleMesh};
use crate::simd::Simd;

/// Bottom-level structure of one object.
#[derive(Clone, Debug)]
pub enum Blas {
    /// A mesh's tree, shared by every object placing that mesh.
    Mesh(Arc<MeshBvh>),
    /// A sphere, in object space, tested exactly.
    Sphere(Sphere),
}

/// Where an object sits: its transform, the inverse, and the normal matrix.
#[derive(Clone, Copy, Debug)]
pub struct Placement {
    /// Object space to world space.
    pub world_from_object: Affine3A,
    /// Its inverse: world rays into the object's space.
    pub object_from_world: Affine3A,
    /// Inverse transpose of the linear part: maps object normals to world normals.
    pub normal_world_from_object: Mat3A,
    /// Rays need no transform.
    pub identity: bool,
}

impl Placement {
    /// The placement of `world_from_object` (which must be invertible).
    pub fn new(world_from_object: Affine3A) -> Self {
        Self {
            world_from_object,
            object_from_world: world_from_object.inverse(),
            normal_world_from_object: world_from_object.matrix3.inverse().transpose(),
            identity: world_from_object == Affine3A::IDENTITY,
        }
    }

    /// `ray` in the object's space (the ray itself for the identity).
    #[inline(always)]
    pub fn object_ray(&self, ray: &Ray) -> Ray {
        if self.identity {
            *ray
        } else {
            ray.transformed(&self.object_from_world)
        }
    }
}

/// An object placed in the world: its bottom-level structure and placement.
#[derive(Clone, Debug)]
pub struct Instance {
    /// The object's structure, in object space.
    pub blas: Blas,
    /// Where it sits.
    pub placement: Placement,
    /// Its box in world space (for a mesh, the union of its root's children,
    /// each placed: tighter than the placed box of the whole mesh).
    pub world_bounds: Aabb,
}

impl Instance {
    /// `blas` placed by `world_from_object`.
    pub fn new(blas: Blas, world_from_object: Affine3A) -> Self {
        let mut inst = Self {
            blas,
            placement: Placement::new(Affine3A::IDENTITY),
            world_bounds: Aabb::EMPTY,
        };
        inst.set_transform(world_from_object);
        inst
    }

    /// Moves the instance: a new placement and world box (the top level
    /// must then be rebuilt, which [`SceneAccel::set_transform`](super::SceneAccel::set_transform) does).
    pub fn set_transform(&mut self, world_from_object: Affine3A) {
        self.placement = Placement::new(world_from_object);
        // The union of the root's children in world space is at least as tight
        // as the transformed box of the whole mesh.
        self.world_bounds = self
            .top_entries()
            .iter()
            .fold(Aabb::EMPTY, |b, (_, e)| b.union(*e));
    }

    /// Equal for instances that are the same structure at the same
    /// placement, bit for bit (see [`SceneAccel::rebuild_top`]).
    pub(super) fn coincidence_key(&self) -> (usize, [u32; 4], [u32; 12]) {
        let shape = match &self.blas {
            Blas::Mesh(m) => (Arc::as_ptr(m) as usize, [0; 4]),
            Blas::Sphere(s) => (
                0,
                [s.center.x, s.center.y, s.center.z, s.radius].map(f32::to_bits),
            ),
        };
        let place = self
            .placement
            .world_from_object
            .to_cols_array()
            .map(f32::to_bits);
        (shape.0, shape.1, place)
    }

    /// What the top level holds for this instance: each child of its BVH's root,
    /// with the child's box in world space, or the whole shape (`start` 0).
    /// Most segments that enter an instance's box miss every child of the root
    /// (78 % of entries on `street`); with the children in the top level they
    /// are culled there, before any ray is transformed.
    pub fn top_entries(&self) -> Vec<(u32, Aabb)> {
        let m = &self.placement.world_from_object;
        let world = |b: Aabb| {
            if self.placement.identity {
                b
            } else {
                // Grown by a relative margin: the corners are transformed
                // with rounding while the instance's hits are found on the
                // object-space ray, so a grazing hit could lie just outside
                // the box as transformed (1.1 % of rays aimed a hair past
                // transformed objects' edges were missed: see the test
                // `grazing_rays_along_transformed_objects_edges_match_brute_force`).
                let w = b.transformed(m);
                let scale = w.extent().max_element() + w.min.abs().max(w.max.abs()).max_element();
                let pad = Vec3::splat(1e-5 * scale);
                Aabb::new(w.min - pad, w.max + pad)
            }
        };
        match &self.blas {
            Blas::Mesh(mesh) => match mesh.bvh.nodes.first() {
                Some(root) => (0..crate::bvh::WIDTH)
                    .filter(|&k| root.child[k] != crate::bvh::EMPTY_CHILD)
                    .map(|k| (root.child[k], world(root.child_bounds(k))))
                    .collect(),
                None => Vec::new(),
            },
            Blas::Sphere(s) => vec![(0, world(s.bounds()))],
        }
    }

    /// Nearest hit in object space, `(t, prim, b1, b2)`, within the subtree
    /// `start` of its BVH. `pre` is the world-space ray; an identity instance
    /// reuses its constants.
    #[inline(always)]
    pub(super) fn intersect_with<S: Simd>(
        &self,
        pre: &RayPre<S>,
        start: u32,
        t_max: f32,
    ) -> Option<(f32, u32, f32, f32)> {
        match &self.blas {
            Blas::Mesh(m) => {
                let mut local = None;
                m.intersect_pre(self.local_pre(pre, &mut local), start, t_max)
            }
            Blas::Sphere(s) => s
                .intersect(&self.placement.object_ray(&pre.ray), t_max)
                .map(|t| (t, 0, 0.0, 0.0)),
        }
    }

    #[inline(always)]
    pub(super) fn occluded_with<S: Simd>(&self, pre: &RayPre<S>, start: u32, t_max: f32) -> bool {
        match &self.blas {
            Blas::Mesh(m) => {
                let mut local = None;
                m.occluded_pre(self.local_pre(pre, &mut local), start, t_max)
            }
            Blas::Sphere(s) => s
                .intersect(&self.placement.object_ray(&pre.ray), t_max)
                .is_some(),
        }
    }

    /// The ray's constants in this instance's object space: the world ones for
    /// an identity placement (no copy), else computed into `local`.
    #[inline(always)]
    fn local_pre<'a, S: Simd>(
        &self,
        pre: &'a RayPre<S>,
        local: &'a mut Option<RayPre<S>>,
    ) -> &'a RayPre<S> {
        if self.placement.identity {
            pre
        } else {
            local.insert(RayPre::new(
                pre.boxes.set(),
                &self.placement.object_ray(&pre.ray),
            ))
        }
    }
}

/// Bottom-level structures for a scene's objects, with meshes shared between
/// objects (the same `Arc`) built once.
pub fn build_blas(objects: &[Object]) -> Vec<Blas> {
    use rayon::prelude::*;
    let (meshes, slot_of) = distinct_meshes(objects);
    let built: Vec<Arc<MeshBvh>> = meshes
        .par_iter()
        .map(|m| Arc::new(MeshBvh::build(m)))
        .collect();
    objects
        .iter()
        .zip(slot_of)
        .map(|(o, slot)| match (&o.shape, slot) {
            (Shape::Mesh(_), Some(i)) => Blas::Mesh(built[i].clone()),
            (Shape::Sphere(s), _) => Blas::Sphere(*s),
            (Shape::Mesh(_), None) => unreachable!("every mesh object has a slot"),
        })
        .collect()
}

/// The distinct meshes of `objects` (in first-use order) and, for each
/// object, the index of its mesh among them (`None` for spheres). Meshes are
/// told apart by `Arc` and then by content: meshes equal in every array (an
/// OBJ's groups drawn over one another, copies of one mesh in a file) share
/// one entry, so one structure.
pub fn distinct_meshes(objects: &[Object]) -> (Vec<Arc<TriangleMesh>>, Vec<Option<usize>>) {
    use std::collections::HashMap;
    let mut by_arc: HashMap<*const TriangleMesh, usize> = HashMap::new();
    let mut by_content: HashMap<u64, Vec<usize>> = HashMap::new();
    let mut meshes: Vec<Arc<TriangleMesh>> = Vec::new();
    let slots = objects
        .iter()
        .map(|o| match &o.shape {
            Shape::Mesh(m) => {
                if let Some(&i) = by_arc.get(&Arc::as_ptr(m)) {
                    return Some(i);
                }
                let same = by_content.entry(m.content_hash()).or_default();
                let i = match same.iter().find(|&&i| *meshes[i] == **m) {
                    Some(&i) => i,
                    None => {
                        meshes.push(m.clone());
                        same.push(meshes.len() - 1);
                        meshes.len() - 1
                    }
                };
                by_arc.insert(Arc::as_ptr(m), i);
                Some(i)
            }
            Shape::Sphere(_) => None,
        })
        .collect();
    (meshes, slots)
}
