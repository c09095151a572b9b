//! The bottom level of a mesh: its triangles in blocks of [`BLOCK`] lanes
//! (`TriBlock`, tested 8 or 4 at a time) under a wide BVH ([`MeshBvh`]).

use super::ray_is_finite;
use crate::bvh::build::LeafKind;
use crate::bvh::{Bvh, LeafSink, RayBoxes};
use crate::geometry::{Aabb, Ray};
use crate::shape::{RayShear, TriangleMesh, edges_f64};
use crate::simd::{Lanes, Simd, simd_dispatch};

/// A ray with its per-ray constants (box test and triangle shear), computed
/// once and shared by every structure the ray visits in the same space.
#[derive(Clone, Copy)]
pub(crate) struct RayPre<S: Simd> {
    pub(super) ray: Ray,
    pub(super) boxes: RayBoxes<S>,
    pub(super) shear: RayShear,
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
    pub(super) fn intersect_pre<S: Simd>(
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
    pub(super) fn occluded_pre<S: Simd>(&self, pre: &RayPre<S>, start: u32, t_max: f32) -> bool {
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
