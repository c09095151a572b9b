//! The scene's two-level acceleration structure.
//!
//! Bottom level: one [`MeshBvh`] per distinct triangle mesh (shared meshes are
//! built once) and analytic spheres. Top level: a [`Bvh`] over the children of
//! every instance's root, with their boxes in world space (an instance is an
//! object-space structure plus a transform; traversal of it starts at the
//! child that the top level reached).
//! Moving an object changes only its instance transform and the top level
//! ([`SceneAccel::set_transform`]); no bottom-level structure is rebuilt.

use std::sync::Arc;

use glam::{Affine3A, Mat3A, Vec2, Vec3};

use crate::bvh::build::LeafKind;
use crate::bvh::{Bvh, LeafSink, RayBoxes};
use crate::geometry::{Aabb, Ray};
use crate::scene::{Object, Scene, Shape};
use crate::shape::{RayShear, Sphere, TriangleMesh, edges_f64, intersect_triangle};
use crate::simd::{Lanes, Simd, Sse, simd_dispatch};

pub use crate::integrator::shading::surface_at;

/// A ray with its per-ray constants (box test and triangle shear), computed
/// once and shared by every structure the ray visits in the same space.
#[derive(Clone, Copy)]
pub(crate) struct RayPre<S: Simd> {
    ray: Ray,
    boxes: RayBoxes<S>,
    shear: RayShear,
}

impl<S: Simd> RayPre<S> {
    #[inline(always)]
    pub(crate) fn new(s: S, ray: &Ray) -> Self {
        Self {
            ray: *ray,
            boxes: RayBoxes::new(s, ray),
            shear: RayShear::new(ray.d),
        }
    }
}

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

/// Triangles per leaf block: one 8-lane AVX test, or two 4-lane SSE tests.
pub const BLOCK: usize = crate::bvh::build::MAX_LEAF;

/// Up to [`BLOCK`] triangles in structure-of-arrays layout: `p[vertex][axis][lane]`.
/// Unused lanes hold NaN vertices, which never pass the tests.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct TriBlock {
    /// Vertex coordinates, `p[vertex][axis][lane]`.
    pub p: [[[f32; BLOCK]; 3]; 3],
    /// Each lane's triangle index in the mesh.
    pub prim: [u32; BLOCK],
}

const _: () = assert!(std::mem::size_of::<TriBlock>() == 320);
// Traversal prefetches this many bytes of a leaf it pushes: the whole block.
const _: () = assert!(std::mem::size_of::<TriBlock>() <= crate::bvh::PREFETCH_BYTES);

/// Lane-wise outcome of a block test, before any division.
struct BlockTest {
    e1: [f32; BLOCK],
    e2: [f32; BLOCK],
    det: [f32; BLOCK],
    t_scaled: [f32; BLOCK],
    /// Lanes that hit within `(0, t_max)`.
    valid: u32,
}

impl BlockTest {
    /// The nearest valid lane: `(t, lane, b1, b2)`. Only called when `valid != 0`;
    /// the divisions happen here, for the hit lanes only.
    #[inline(always)]
    fn nearest(&self) -> (f32, usize, f32, f32) {
        let mut best = (f32::INFINITY, 0usize);
        let mut m = self.valid;
        while m != 0 {
            let k = m.trailing_zeros() as usize;
            m &= m - 1;
            let t = self.t_scaled[k] / self.det[k];
            if t < best.0 {
                best = (t, k);
            }
        }
        let (t, k) = best;
        let inv = 1.0 / self.det[k];
        (t, k, self.e1[k] * inv, self.e2[k] * inv)
    }
}

impl TriBlock {
    /// The watertight test of [`intersect_triangle`] on a whole block, `S::N`
    /// lanes at a time; the double-precision fallback for edge functions that
    /// are exactly zero runs lane by lane through the same scalar code. The
    /// distance test avoids the division (pbrt-v4's sign-corrected comparison
    /// `0 < T < t_max det`). With `want_hit = false` (occlusion) it stops at the
    /// first chunk with a hit and fills in only `valid`.
    #[inline(always)]
    fn test<S: Simd>(
        &self,
        s: S,
        ray: &Ray,
        sh: &RayShear,
        t_max: f32,
        want_hit: bool,
    ) -> BlockTest {
        let [kx, ky, kz] = sh.k;
        let (sx, sy, sz) = (s.splat(sh.s[0]), s.splat(sh.s[1]), s.splat(sh.s[2]));
        // Through an array: `Vec3`'s index is a `match`, a branch that
        // mispredicts whenever the ray's dominant axis changes.
        let o = ray.o.to_array();
        let (ox, oy, oz) = (s.splat(o[kx]), s.splat(o[ky]), s.splat(o[kz]));
        let zero = s.splat(0.0);
        let t_max_v = s.splat(t_max);
        let mut out = BlockTest {
            e1: [0.0; BLOCK],
            e2: [0.0; BLOCK],
            det: [0.0; BLOCK],
            t_scaled: [0.0; BLOCK],
            valid: 0,
        };
        // No closures in here: a closure does not inherit the caller's
        // `target_feature`, and its AVX intrinsics would then not inline.
        #[inline(always)]
        fn rel<S: Simd>(
            s: S,
            p: &[[f32; BLOCK]; 3],
            k: [usize; 3],
            c: usize,
            o: [S::V; 3],
            sxy: [S::V; 2],
        ) -> (S::V, S::V, S::V) {
            let z = s.load(&p[k[2]][c..]).sub(o[2]);
            let x = s.load(&p[k[0]][c..]).sub(o[0]).add(sxy[0].mul(z));
            let y = s.load(&p[k[1]][c..]).sub(o[1]).add(sxy[1].mul(z));
            (x, y, z)
        }
        let mut c = 0;
        while c < BLOCK {
            let (ax, ay, az) = rel(s, &self.p[0], sh.k, c, [ox, oy, oz], [sx, sy]);
            let (bx, by, bz) = rel(s, &self.p[1], sh.k, c, [ox, oy, oz], [sx, sy]);
            let (cx, cy, cz) = rel(s, &self.p[2], sh.k, c, [ox, oy, oz], [sx, sy]);
            let mut e0 = bx.mul(cy).sub(by.mul(cx));
            let mut e1 = cx.mul(ay).sub(cy.mul(ax));
            let mut e2 = ax.mul(by).sub(ay.mul(bx));
            let zero_lanes = e0.eq_mask(zero) | e1.eq_mask(zero) | e2.eq_mask(zero);
            if zero_lanes != 0 {
                let mut buf = [[0f32; BLOCK]; 9];
                for (slot, v) in [ax, ay, bx, by, cx, cy, e0, e1, e2].into_iter().enumerate() {
                    v.store(&mut buf[slot]);
                }
                let mut m = zero_lanes;
                while m != 0 {
                    let k = m.trailing_zeros() as usize;
                    m &= m - 1;
                    let f = edges_f64(
                        [buf[0][k], buf[1][k]],
                        [buf[2][k], buf[3][k]],
                        [buf[4][k], buf[5][k]],
                    );
                    buf[6][k] = f[0];
                    buf[7][k] = f[1];
                    buf[8][k] = f[2];
                }
                e0 = s.load(&buf[6]);
                e1 = s.load(&buf[7]);
                e2 = s.load(&buf[8]);
            }
            let neg = e0.lt_mask(zero) | e1.lt_mask(zero) | e2.lt_mask(zero);
            let pos = e0.gt_mask(zero) | e1.gt_mask(zero) | e2.gt_mask(zero);
            let lane_bits = (1u32 << S::N) - 1;
            let inside = !(neg & pos) & lane_bits;
            if inside != 0 {
                let det = e0.add(e1).add(e2);
                let t_scaled = e0
                    .mul(az.mul(sz))
                    .add(e1.mul(bz.mul(sz)))
                    .add(e2.mul(cz.mul(sz)));
                // Flip both to the sign of a positive determinant, then compare.
                let t_pos = t_scaled.xor(det.sign_bits());
                let in_range = t_pos.gt_mask(zero) & t_pos.lt_mask(det.abs().mul(t_max_v));
                let valid = inside & !det.eq_mask(zero) & in_range;
                if valid != 0 {
                    out.valid |= valid << c;
                    if !want_hit {
                        return out;
                    }
                    e1.store(&mut out.e1[c..]);
                    e2.store(&mut out.e2[c..]);
                    det.store(&mut out.det[c..]);
                    t_scaled.store(&mut out.t_scaled[c..]);
                }
            }
            c += S::N;
        }
        out
    }
}

/// A wide BVH over one triangle mesh, in the mesh's object space.
#[derive(Clone, Debug, Default)]
pub struct MeshBvh {
    /// The 8-wide tree; its leaves name ranges of `blocks`.
    pub bvh: Bvh,
    /// The mesh's triangles in leaf order, [`BLOCK`] to a block.
    pub blocks: Vec<TriBlock>,
}

struct TriSink<'a> {
    mesh: &'a TriangleMesh,
    order: &'a [u32],
    blocks: Vec<TriBlock>,
}

impl LeafSink for TriSink<'_> {
    fn leaf(&mut self, first: u32, count: u32) -> (u32, u32) {
        let mut block = TriBlock {
            p: [[[f32::NAN; BLOCK]; 3]; 3],
            prim: [u32::MAX; BLOCK],
        };
        for lane in 0..count as usize {
            let prim = self.order[first as usize + lane];
            let v = self.mesh.triangle(prim);
            for (vi, p) in v.iter().enumerate() {
                for axis in 0..3 {
                    block.p[vi][axis][lane] = p[axis];
                }
            }
            block.prim[lane] = prim;
        }
        self.blocks.push(block);
        ((self.blocks.len() - 1) as u32, 1)
    }
}

impl MeshBvh {
    /// Builds the tree over `mesh` (binned SAH, collapsed to 8-wide nodes),
    /// in parallel on the current rayon pool.
    pub fn build(mesh: &TriangleMesh) -> Self {
        use rayon::prelude::*;
        let bounds: Vec<Aabb> = (0..mesh.indices.len() as u32)
            .into_par_iter()
            .map(|i| mesh.triangle_bounds(i))
            .collect();
        // The leaf ranges refer to the primitive order, which is only known after
        // the binary build; build it first, then let the sink read the order.
        let (root, order) = crate::bvh::build::build_binary(&bounds, LeafKind::Blocks);
        let mut sink = TriSink {
            mesh,
            order: &order,
            blocks: Vec::new(),
        };
        let bvh = match root {
            Some(root) => Bvh::from_binary(&root, &mut sink),
            None => Bvh::default(),
        };
        Self {
            bvh,
            blocks: sink.blocks,
        }
    }

    simd_dispatch!(
        /// Nearest hit `(t, prim, b1, b2)` with `0 < t < t_max`.
        pub fn intersect / intersect_avx2(&self, ray: &Ray, t_max: f32)
            -> Option<(f32, u32, f32, f32)> => intersect_with
    );
    simd_dispatch!(
        /// Whether a triangle lies on the segment `0 < t < t_max`.
        pub fn occluded / occluded_avx2(&self, ray: &Ray, t_max: f32) -> bool => occluded_with
    );

    #[inline(always)]
    fn intersect_with<S: Simd>(&self, s: S, ray: &Ray, t_max: f32) -> Option<(f32, u32, f32, f32)> {
        if !ray_is_finite(ray, t_max) {
            return None;
        }
        self.intersect_pre(&RayPre::new(s, ray), 0, t_max)
    }

    /// Nearest hit in the subtree `start` (0 = the whole tree).
    #[inline(always)]
    fn intersect_pre<S: Simd>(
        &self,
        pre: &RayPre<S>,
        start: u32,
        t_max: f32,
    ) -> Option<(f32, u32, f32, f32)> {
        let (ray, sh, s) = (&pre.ray, &pre.shear, pre.boxes.set());
        let mut best = None;
        self.bvh.traverse_closest(
            &pre.boxes,
            start,
            t_max,
            #[inline(always)]
            |first, _, t_max| {
                let block = &self.blocks[first as usize];
                let r = block.test(s, ray, sh, t_max, true);
                if r.valid == 0 {
                    return None;
                }
                let (t, k, b1, b2) = r.nearest();
                // The division can round past t_max by an ulp; keep the query's bound.
                if t >= t_max {
                    return None;
                }
                best = Some((t, block.prim[k], b1, b2));
                Some(t)
            },
            #[inline(always)]
            |first| self.block_addr(first),
        );
        best
    }

    /// Where leaf `first`'s block starts, for the traversal's prefetch.
    #[inline(always)]
    fn block_addr(&self, first: u32) -> *const u8 {
        self.blocks.as_ptr().wrapping_add(first as usize) as *const u8
    }

    #[inline(always)]
    fn occluded_with<S: Simd>(&self, s: S, ray: &Ray, t_max: f32) -> bool {
        if !ray_is_finite(ray, t_max) {
            return false;
        }
        self.occluded_pre(&RayPre::new(s, ray), 0, t_max)
    }

    /// Whether anything in the subtree `start` (0 = the whole tree) blocks the segment.
    #[inline(always)]
    fn occluded_pre<S: Simd>(&self, pre: &RayPre<S>, start: u32, t_max: f32) -> bool {
        let (ray, sh, s) = (&pre.ray, &pre.shear, pre.boxes.set());
        self.bvh.traverse_any(
            &pre.boxes,
            start,
            t_max,
            #[inline(always)]
            |first, _| {
                self.blocks[first as usize]
                    .test(s, ray, sh, t_max, false)
                    .valid
                    != 0
            },
            #[inline(always)]
            |first| self.block_addr(first),
        )
    }
}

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
    /// must then be rebuilt, which [`SceneAccel::set_transform`] does).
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
    fn coincidence_key(&self) -> (usize, [u32; 4], [u32; 12]) {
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
    fn intersect_with<S: Simd>(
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
    fn occluded_with<S: Simd>(&self, pre: &RayPre<S>, start: u32, t_max: f32) -> bool {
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

struct RangeSink;

impl LeafSink for RangeSink {
    fn leaf(&mut self, first: u32, count: u32) -> (u32, u32) {
        (first, count)
    }
}

/// The two-level structure over a whole scene.
#[derive(Clone, Debug)]
pub struct SceneAccel {
    /// One per scene object, in the scene's order.
    pub instances: Vec<Instance>,
    top: Bvh,
    /// The top level's items in leaf order: `(instance, start)`, where `start`
    /// is the subtree of the instance's BVH (a child of its root) or 0 for the
    /// whole shape. See [`Instance::top_entries`].
    top_order: Vec<(u32, u32)>,
    /// For each of `top_order`'s items, the top-level node and child slot of
    /// the leaf that holds it (for [`Accelerator::occluded_hinted`]).
    top_slots: Vec<(u32, u8)>,
}

/// What blocked the last segments of one light, for
/// [`Accelerator::occluded_hinted`]: two items of the structure, the most
/// recent first (a building's walls and its trim take turns), tried only
/// while the light's segments are being blocked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShadowHint {
    first: u32,
    second: u32,
    /// Whether the last segment was blocked.
    armed: bool,
}

/// Whether [`Accelerator::occluded_hinted`] may try a hint for `ray`: then
/// a box that passes the box test lies only inside boxes that pass it too,
/// so a hinted item is one that traversal reaches. That needs a finite
/// origin and every reciprocal of the direction finite and non-zero: with a
/// component of 0 (or subnormal) the reciprocal is infinite, a plane through
/// the origin gives `0 * inf = NaN`, and the box test drops that plane and
/// the one before it in its chain, so a box can pass where the box holding
/// it fails. (Found by a review's fuzzing: 9 hinted answers in 1.5e8 that
/// traversal did not give, all with a zero direction component.)
#[inline(always)]
fn hints_apply(ray: &Ray) -> bool {
    let ok = |v: f32| (f32::MIN_POSITIVE..=f32::MAX).contains(&v.abs());
    ok(ray.d.x) && ok(ray.d.y) && ok(ray.d.z) && ray.o.is_finite()
}

impl ShadowHint {
    /// A hint naming top-level item `item`, ready to be tried: for tests
    /// that aim a hint at every item in turn.
    #[doc(hidden)]
    pub fn naming(item: u32) -> Self {
        Self {
            first: item,
            second: NO_HINT,
            armed: true,
        }
    }

    /// The top-level item that blocked the most recent blocked segment.
    pub fn blocker(&self) -> Option<u32> {
        (self.first != NO_HINT).then_some(self.first)
    }
}

/// A hint that names nothing.
const NO_HINT: u32 = u32::MAX;

impl Default for ShadowHint {
    fn default() -> Self {
        Self {
            first: NO_HINT,
            second: NO_HINT,
            armed: false,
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

impl SceneAccel {
    /// Builds both levels for `scene` (bottom level in parallel).
    pub fn build(scene: &Scene) -> Self {
        let blas = build_blas(&scene.objects);
        let instances = blas
            .into_iter()
            .zip(&scene.objects)
            .map(|(b, o)| Instance::new(b, o.world_from_object))
            .collect();
        Self::from_instances(instances)
    }

    /// The structure over `instances` (object `i` of the scene is
    /// `instances[i]`): the top level is built over them.
    pub fn from_instances(instances: Vec<Instance>) -> Self {
        let mut accel = Self {
            instances,
            top: Bvh::default(),
            top_order: Vec::new(),
            top_slots: Vec::new(),
        };
        accel.rebuild_top();
        accel
    }

    /// Rebuilds the top level from the instances' current world bounds.
    ///
    /// An instance that coincides exactly with an earlier one (the same
    /// bottom-level structure at the same placement, bit for bit) is left
    /// out: every hit on it would be the same hit, at the same distance, as
    /// on the earlier one. So n objects drawn over one another cost one per
    /// ray, not n, and the first of them (in scene order) is the one seen.
    pub fn rebuild_top(&mut self) {
        let mut items = Vec::with_capacity(self.instances.len());
        let mut bounds = Vec::with_capacity(self.instances.len());
        let mut seen = std::collections::HashSet::with_capacity(self.instances.len());
        for (i, inst) in self.instances.iter().enumerate() {
            if !seen.insert(inst.coincidence_key()) {
                continue;
            }
            for (start, b) in inst.top_entries() {
                items.push((i as u32, start));
                bounds.push(b);
            }
        }
        let (top, order) = Bvh::build(&bounds, LeafKind::Single, &mut RangeSink);
        self.top = top;
        self.top_order = order.iter().map(|&k| items[k as usize]).collect();
        self.top_slots = vec![(0, 0); self.top_order.len()];
        for (n, node) in self.top.nodes.iter().enumerate() {
            for (slot, &child) in node.child.iter().enumerate() {
                if child != crate::bvh::EMPTY_CHILD && child & crate::bvh::LEAF_BIT != 0 {
                    let (first, count) = crate::bvh::leaf_range(child);
                    for k in first..first + count {
                        self.top_slots[k as usize] = (n as u32, slot as u8);
                    }
                }
            }
        }
    }

    /// Moves one object (instance `instance` is scene object `instance`) and
    /// rebuilds only the top level; no bottom-level structure is touched.
    /// Shading follows, since it takes placements from [`Accelerator::placement`].
    pub fn set_transform(&mut self, instance: usize, world_from_object: Affine3A) {
        self.set_transforms(&[(instance, world_from_object)]);
    }

    /// Moves several objects and rebuilds the top level once.
    pub fn set_transforms(&mut self, moves: &[(usize, Affine3A)]) {
        for &(i, m) in moves {
            self.instances[i].set_transform(m);
        }
        self.rebuild_top();
    }

    /// World bounds of everything in the structure.
    pub fn bounds(&self) -> Aabb {
        self.top.bounds
    }

    /// The top level as built: its tree, and for each leaf index the item
    /// `(instance, start)`, where `start` is the child of the instance's
    /// root it stands for (or 0: the whole shape). With one instance,
    /// traversal goes to it directly. For uploads, such as the GPU's
    /// traversal (`lightmesh-gpu`).
    pub fn top_level(&self) -> (&crate::bvh::Bvh, &[(u32, u32)]) {
        (&self.top, &self.top_order)
    }

    /// Entries of the top level (an instance's root children, or one per
    /// sphere; coincident instances once), for tests and statistics.
    pub fn top_len(&self) -> usize {
        self.top_order.len()
    }

    /// Validates both levels (see [`Bvh::validate`]) and that every triangle and
    /// instance sits in exactly one leaf.
    pub fn validate(&self) -> Result<(), String> {
        let mut seen = vec![0u32; self.instances.len()];
        self.top.validate(|first, count| {
            for k in first..first + count {
                seen[self.top_order[k as usize].0 as usize] += 1;
            }
        })?;
        let mut keys = std::collections::HashSet::new();
        for (i, (inst, n)) in self.instances.iter().zip(&seen).enumerate() {
            // One entry per child of the root (or one for a sphere); the build
            // leaves out entries whose bounds are empty or not finite, and
            // instances that coincide with an earlier one.
            let first = keys.insert(inst.coincidence_key());
            let expected = inst
                .top_entries()
                .iter()
                .filter(|(_, b)| first && !b.is_empty() && b.min.is_finite() && b.max.is_finite())
                .count() as u32;
            if *n != expected {
                return Err(format!(
                    "instance {i} is in {n} top-level leaves, not {expected}"
                ));
            }
            if let Blas::Mesh(m) = &inst.blas {
                let mut blocks = vec![0u32; m.blocks.len()];
                m.bvh.validate(|first, _| blocks[first as usize] += 1)?;
                if let Some(b) = blocks.iter().position(|&c| c != 1) {
                    return Err(format!(
                        "instance {i}: block {b} is not in exactly one leaf"
                    ));
                }
            }
        }
        Ok(())
    }
}

impl Accelerator for SceneAccel {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        self.intersect_dispatch(ray, t_max)
    }

    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.occluded_dispatch(ray, t_max)
    }

    /// The hints, then the traversal, in two functions compiled apart: with
    /// the hint test inlined before it, the traversal compiled less tightly
    /// and `street`'s RRTA lost most of what the hints save (12-15 % in wall
    /// time, with the same hits).
    fn occluded_hinted(&self, ray: &Ray, t_max: f32, hint: &mut ShadowHint) -> bool {
        if self.instances.len() == 1 {
            return self.occluded_dispatch(ray, t_max);
        }
        // Only after a blocked segment (a hint tried on segments that the
        // light reaches would only add a test to each of them), and only for
        // rays whose box tests keep containment.
        if hint.armed && hints_apply(ray) {
            let blocker = self.hinted_blocker_dispatch(ray, t_max, hint);
            if blocker != NO_HINT {
                if blocker == hint.second {
                    std::mem::swap(&mut hint.first, &mut hint.second);
                }
                return true;
            }
        }
        let found = self.blocker_dispatch(ray, t_max);
        let blocked = found != NO_HINT;
        if blocked && found != hint.first {
            hint.second = hint.first;
            hint.first = found;
        }
        hint.armed = blocked;
        blocked
    }

    fn placement(&self, object: u32) -> Placement {
        self.instances[object as usize].placement
    }
}

/// Whether `ray` and `t_max` are numbers the traversal is defined for: a
/// finite origin and direction, `t_max` not NaN (infinite is a ray).
#[inline(always)]
fn ray_is_finite(ray: &Ray, t_max: f32) -> bool {
    ray.o.is_finite() && ray.d.is_finite() && !t_max.is_nan()
}

impl SceneAccel {
    /// [`Accelerator::intersect`] through the 4-lane SSE (or portable) traversal
    /// whatever the CPU: the path that CPUs without AVX2 run. Tests compare it
    /// with the dispatched path, which must give the same result bit for bit.
    pub fn intersect_portable(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        self.intersect_with(Sse, ray, t_max)
    }

    /// [`Accelerator::occluded`] through the 4-lane SSE (or portable) traversal.
    pub fn occluded_portable(&self, ray: &Ray, t_max: f32) -> bool {
        self.occluded_with(Sse, ray, t_max)
    }

    /// Where top-level leaf `first`'s entry lies, for the traversal's prefetch.
    #[inline(always)]
    fn top_leaf_addr(&self, first: u32) -> *const u8 {
        self.top_order.as_ptr().wrapping_add(first as usize) as *const u8
    }

    simd_dispatch!(
        fn intersect_dispatch / intersect_avx2(&self, ray: &Ray, t_max: f32) -> Option<Hit>
            => intersect_with
    );
    simd_dispatch!(
        fn occluded_dispatch / occluded_avx2(&self, ray: &Ray, t_max: f32) -> bool => occluded_with
    );

    #[inline(always)]
    fn intersect_with<S: Simd>(&self, s: S, ray: &Ray, t_max: f32) -> Option<Hit> {
        // A NaN or infinite ray meets nothing (the traversal's box tests
        // are not defined for it).
        if !ray_is_finite(ray, t_max) {
            return None;
        }
        let pre = RayPre::new(s, ray);
        if let [only] = self.instances.as_slice() {
            // One object: its own structure is the whole scene.
            return only
                .intersect_with(&pre, 0, t_max)
                .map(|(t, prim, b1, b2)| Hit {
                    t,
                    instance: 0,
                    prim,
                    b1,
                    b2,
                });
        }
        let mut best = None;
        self.top.traverse_closest(
            &pre.boxes,
            0,
            t_max,
            #[inline(always)]
            |first, count, t_max| {
                let mut t_best = t_max;
                let mut found = false;
                for k in first..first + count {
                    let (i, start) = self.top_order[k as usize];
                    if let Some((t, prim, b1, b2)) =
                        self.instances[i as usize].intersect_with(&pre, start, t_best)
                    {
                        t_best = t;
                        found = true;
                        best = Some(Hit {
                            t,
                            instance: i,
                            prim,
                            b1,
                            b2,
                        });
                    }
                }
                found.then_some(t_best)
            },
            #[inline(always)]
            |first| self.top_leaf_addr(first),
        );
        best
    }

    #[inline(always)]
    fn occluded_with<S: Simd>(&self, s: S, ray: &Ray, t_max: f32) -> bool {
        if !ray_is_finite(ray, t_max) {
            return false;
        }
        let pre = RayPre::new(s, ray);
        if let [only] = self.instances.as_slice() {
            return only.occluded_with(&pre, 0, t_max);
        }
        self.top.traverse_any(
            &pre.boxes,
            0,
            t_max,
            #[inline(always)]
            |first, count| {
                // A plain loop: an iterator adaptor's closure would not inherit
                // the AVX target feature, and its intrinsics would not inline.
                for k in first..first + count {
                    let (i, start) = self.top_order[k as usize];
                    if self.instances[i as usize].occluded_with(&pre, start, t_max) {
                        return true;
                    }
                }
                false
            },
            #[inline(always)]
            |first| self.top_leaf_addr(first),
        )
    }
}

impl SceneAccel {
    simd_dispatch!(
        fn hinted_blocker_dispatch / hinted_blocker_avx2(
            &self,
            ray: &Ray,
            t_max: f32,
            hint: &ShadowHint,
        ) -> u32 => hinted_blocker_with
    );

    /// The item of `hint` that blocks the segment, or [`NO_HINT`]: each is
    /// tested as traversal would test it on reaching it, the box test of its
    /// leaf in its node, then the instance. For rays with finite, non-zero
    /// reciprocals ([`hints_apply`], which the caller checks) the slab
    /// arithmetic is monotone: a box passed by the test lies only inside
    /// boxes passed by it, so traversal reaches that item too, and a hit
    /// there is one that traversal finds. So [`Accelerator::occluded_hinted`]
    /// answers as [`Accelerator::occluded`] does.
    #[inline(always)]
    fn hinted_blocker_with<S: Simd>(&self, s: S, ray: &Ray, t_max: f32, hint: &ShadowHint) -> u32 {
        let pre = RayPre::new(s, ray);
        for h in [hint.first, hint.second] {
            let k = h as usize;
            if let (Some(&(i, start)), Some(&(node, slot))) =
                (self.top_order.get(k), self.top_slots.get(k))
            {
                let (_, mask) = pre.boxes.test(&self.top.nodes[node as usize], t_max);
                if mask >> slot & 1 != 0
                    && self.instances[i as usize].occluded_with(&pre, start, t_max)
                {
                    return h;
                }
            }
        }
        NO_HINT
    }

    simd_dispatch!(
        fn blocker_dispatch / blocker_avx2(&self, ray: &Ray, t_max: f32) -> u32 => blocker_with
    );

    /// `occluded_with`'s traversal, also noting the top-level item that
    /// blocked the segment ([`NO_HINT`] if none did). Written out again on
    /// purpose: one helper serving both made the traversal compile less
    /// tightly (12 % more instructions on `street`, cachegrind).
    #[inline(always)]
    fn blocker_with<S: Simd>(&self, s: S, ray: &Ray, t_max: f32) -> u32 {
        let pre = RayPre::new(s, ray);
        let mut found = NO_HINT;
        self.top.traverse_any(
            &pre.boxes,
            0,
            t_max,
            #[inline(always)]
            |first, count| {
                for k in first..first + count {
                    let (i, start) = self.top_order[k as usize];
                    if self.instances[i as usize].occluded_with(&pre, start, t_max) {
                        found = k;
                        return true;
                    }
                }
                false
            },
            #[inline(always)]
            |first| self.top_leaf_addr(first),
        );
        found
    }
}

/// Tests every primitive of every object: the oracle that the BVH is checked against.
pub struct BruteForce<'a> {
    /// The scene whose every primitive is tested.
    pub scene: &'a Scene,
}

impl BruteForce<'_> {
    fn each_hit(&self, ray: &Ray, t_max: f32, mut f: impl FnMut(u32, u32, f32, f32, f32) -> f32) {
        let mut t_max = t_max;
        for (i, o) in self.scene.objects.iter().enumerate() {
            let r = Placement::new(o.world_from_object).object_ray(ray);
            match &o.shape {
                Shape::Sphere(s) => {
                    if let Some(t) = s.intersect(&r, t_max) {
                        t_max = f(i as u32, 0, t, 0.0, 0.0);
                    }
                }
                Shape::Mesh(m) => {
                    let sh = RayShear::new(r.d);
                    for p in 0..m.indices.len() as u32 {
                        if let Some(h) = intersect_triangle(&r, &sh, m.triangle(p), t_max) {
                            t_max = f(i as u32, p, h.t, h.b1, h.b2);
                        }
                    }
                }
            }
        }
    }
}

impl Accelerator for BruteForce<'_> {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        let mut best = None;
        self.each_hit(ray, t_max, |instance, prim, t, b1, b2| {
            best = Some(Hit {
                t,
                instance,
                prim,
                b1,
                b2,
            });
            t
        });
        best
    }

    fn placement(&self, object: u32) -> Placement {
        Placement::new(self.scene.objects[object as usize].world_from_object)
    }

    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        let mut any = false;
        self.each_hit(ray, t_max, |_, _, t, _, _| {
            any = true;
            t.min(0.0) // nothing nearer than 0 can follow: stop accepting hits
        });
        any
    }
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
