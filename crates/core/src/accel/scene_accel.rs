//! The two-level structure over a whole scene: a top-level BVH over the
//! instances' subtrees, traversed with the SIMD lanes the CPU has.

use glam::Affine3A;

use crate::bvh::build::LeafKind;
use crate::bvh::{Bvh, LeafSink};
use crate::geometry::{Aabb, Ray};
use crate::scene::Scene;
use crate::simd::{Simd, Sse, simd_dispatch};

use super::hint::{NO_HINT, hints_apply};
use super::{
    Accelerator, Blas, Hit, Instance, Placement, RayPre, ShadowHint, build_blas, ray_is_finite,
};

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
