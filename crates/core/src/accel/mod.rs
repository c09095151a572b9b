//! The scene's two-level acceleration structure.
//!
//! Bottom level: one [`MeshBvh`] per distinct triangle mesh (shared meshes are
//! built once) and analytic spheres. Top level: a [`Bvh`](crate::bvh::Bvh) over the children of
//! every instance's root, with their boxes in world space (an instance is an
//! object-space structure plus a transform; traversal of it starts at the
//! child that the top level reached).
//! Moving an object changes only its instance transform and the top level
//! ([`SceneAccel::set_transform`]); no bottom-level structure is rebuilt.

mod brute;
mod hint;
mod instance;
mod mesh;
mod scene_accel;

use glam::{Vec2, Vec3};

use crate::geometry::Ray;

pub use brute::BruteForce;
pub use hint::ShadowHint;
pub use instance::{Blas, Instance, Placement, build_blas, distinct_meshes};
pub(crate) use mesh::RayPre;
pub use mesh::{BLOCK, MeshBvh, TriBlock};
pub use scene_accel::SceneAccel;

pub use crate::integrator::shading::surface_at;

/// A ray-scene intersection, enough to rebuild the surface point on demand.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit: the distance for a unit direction.
    pub t: f32,
    /// Index of the instance (= scene object) that was hit.
    pub instance: u32,
    /// Triangle index within the object's mesh (0 for spheres).
    pub prim: u32,
    /// Barycentric weights of the triangle's second and third vertices.
    pub b1: f32,
    /// See `b1`.
    pub b2: f32,
}

/// The pair of queries every accelerator answers (pbrt's `Intersect` / `IntersectP`).
///
/// Rays should have unit directions if `t` is to be read as a distance.
pub trait Accelerator: Sync {
    /// Nearest hit with `0 < t < t_max`.
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit>;
    /// Whether anything lies on the segment `0 < t < t_max`; cheaper than
    /// `intersect` because it stops at the first hit.
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool;
    /// [`Accelerator::occluded`], trying first what blocked an earlier
    /// segment: `hint` is where the previous call with it left it (start
    /// from [`ShadowHint::default`]). Segments to one light from nearby points are often
    /// blocked by the same object, so a hint per light and per worker skips
    /// most of the search for them (the "shadow cache" of Haines and
    /// Greenberg, 1986). The answer does not depend on the hint (see
    /// [`SceneAccel`]'s implementation for why).
    fn occluded_hinted(&self, ray: &Ray, t_max: f32, hint: &mut ShadowHint) -> bool {
        let _ = hint;
        self.occluded(ray, t_max)
    }
    /// Where object `object` is placed *in this structure*. Shading takes
    /// placements from here, so a structure whose objects were moved
    /// ([`SceneAccel::set_transform`]) shades them where they now are.
    fn placement(&self, object: u32) -> Placement;
}

/// World-space surface data at a hit.
#[derive(Clone, Copy, Debug)]
pub struct Surface {
    /// The hit point, world space.
    pub p: Vec3,
    /// Geometric normal (unit, not yet flipped towards the ray).
    pub n_geom: Vec3,
    /// Shading normal (unit, same hemisphere as `n_geom`).
    pub n_shading: Vec3,
    /// Largest world-space coordinate magnitude that `p` was computed from (the
    /// triangle's vertices; the sphere's centre plus radius): the scale of its
    /// rounding error, which the ray offset must exceed.
    pub offset_scale: f32,
    /// Texture coordinates (interpolated per vertex; zero where the shape
    /// has none).
    pub uv: Vec2,
}

/// Whether `ray` and `t_max` are numbers the traversal is defined for: a
/// finite origin and direction, `t_max` not NaN (infinite is a ray).
#[inline(always)]
pub(crate) fn ray_is_finite(ray: &Ray, t_max: f32) -> bool {
    ray.o.is_finite() && ray.d.is_finite() && !t_max.is_nan()
}
