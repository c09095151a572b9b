//! Masks carried from one frame to the next (the paper's "Dynamic scenes",
//! as the CPU's `LightMesh::next_frame` does it), for masks by rays: the
//! brick table and pool stay on the GPU, the next frame allocates its new
//! bricks after the kept ones, and `retrace_bricks` (`shaders/masks.wgsl`)
//! traces again only the kept bits a moved light or a moved object may
//! have changed. A bit left alone has a segment no moved object came near,
//! and a retraced bit is traced by the function that fills new bricks, so
//! a frame after others is, bit for bit, the frame rendered alone.
//!
//! Depth-map masks are not carried: a cube map's texel holds the nearest
//! surface along its whole direction, so where anything moved in a light's
//! view a bit can change with no moved object near its segment.

use glam::{Affine3A, Vec3};
use lightmesh_core::animation::object_bounds;
use lightmesh_core::geometry::Aabb;
use lightmesh_core::lightmesh::SWEPT_MARGIN;
use lightmesh_core::scene::{Scene, Shape};

use crate::layout;

/// What the last frame left in the pool, and what it was filled for.
pub(super) struct Carried {
    pub(super) levels: Vec<layout::Level>,
    /// Each light's `origin` (position, or direction and w = 0).
    lights: Vec<[f32; 4]>,
    objects: Vec<layout::Object>,
    /// Each object's placement: with its record's sphere (or its mesh,
    /// which a kept frame has unchanged) the old world bounds of a moved
    /// object, computed for the moved ones alone.
    placements: Vec<Affine3A>,
    /// Pool slots filled (the bricks kept).
    pub(super) bricks: u32,
}

/// What the next frame must do to the carried bricks.
pub(super) struct Changes {
    /// The bricks kept (pool slots `0..bricks`).
    pub(super) bricks: u32,
    /// The moved lights' bits (one word per 32 lights), then the swept
    /// boxes, 8 words each (`shaders/masks.wgsl`'s `changes`).
    pub(super) data: Vec<u32>,
    pub(super) boxes: u32,
    pub(super) lights_moved: u32,
}

impl Changes {
    /// Whether any kept bit may have changed.
    pub(super) fn retraces(&self) -> bool {
        self.bricks > 0 && (self.lights_moved > 0 || self.boxes > 0)
    }
}

/// Bit-exact equality of records (`-0.0` and `0.0` trace different rays).
fn same<T: bytemuck::Pod>(a: &T, b: &T) -> bool {
    bytemuck::bytes_of(a) == bytemuck::bytes_of(b)
}

/// Object `i`'s world bounds as it was placed by `placement`, with the
/// sphere of its record `was`: the mesh of a kept frame is the same (the
/// geometry's signature), a sphere's numbers may have changed.
fn old_bounds(scene: &Scene, i: usize, was: &layout::Object, placement: &Affine3A) -> Aabb {
    let local = match &scene.objects[i].shape {
        Shape::Mesh(m) => m.bounds(),
        Shape::Sphere(_) => {
            let [x, y, z, r] = was.sphere;
            Aabb::new(Vec3::new(x, y, z) - r, Vec3::new(x, y, z) + r)
        }
    };
    local.transformed(placement)
}

impl Carried {
    /// The state a frame of `scene` left, with `bricks` pool slots filled.
    pub(super) fn after(
        scene: &Scene,
        levels: &[layout::Level],
        lights: &[layout::Light],
        objects: Vec<layout::Object>,
        bricks: u32,
    ) -> Self {
        Self {
            levels: levels.to_vec(),
            lights: lights.iter().map(|l| l.origin).collect(),
            objects,
            placements: scene.objects.iter().map(|o| o.world_from_object).collect(),
            bricks,
        }
    }

    /// What a frame of `scene` on `levels` must retrace of these bricks, or
    /// `None` where they cannot be kept: another lattice, another number of
    /// lights or objects, or a moved object without finite bounds.
    pub(super) fn changes(
        &self,
        scene: &Scene,
        levels: &[layout::Level],
        lights: &[layout::Light],
        objects: &[layout::Object],
    ) -> Option<Changes> {
        if self.levels.len() != levels.len()
            || !self.levels.iter().zip(levels).all(|(a, b)| same(a, b))
            || self.lights.len() != lights.len()
            || self.objects.len() != objects.len()
        {
            return None;
        }
        let words = lights.len().div_ceil(32).max(1);
        let mut data = vec![0u32; words];
        let mut lights_moved = 0;
        for (i, (was, l)) in self.lights.iter().zip(lights).enumerate() {
            if !same(was, &l.origin) {
                data[i / 32] |= 1 << (i % 32);
                lights_moved += 1;
            }
        }
        // The margin of the GPU's f32 slab test: twice the CPU's, for the
        // largest coordinate a segment's ends and the boxes reach.
        let mut magnitude = 0f32;
        for l in levels {
            for v in [l.bounds_min, l.bounds_max] {
                magnitude = magnitude.max(v[0].abs().max(v[1].abs()).max(v[2].abs()));
            }
        }
        for l in lights.iter().filter(|l| l.origin[3] != 0.0) {
            let o = l.origin;
            magnitude = magnitude.max(o[0].abs().max(o[1].abs()).max(o[2].abs()));
        }
        let mut boxes = 0;
        for (i, (was, rec)) in self.objects.iter().zip(objects).enumerate() {
            if same(was, rec) {
                continue;
            }
            let swept =
                old_bounds(scene, i, was, &self.placements[i]).union(object_bounds(scene, i));
            if swept.is_empty() {
                continue;
            }
            if !(swept.min.is_finite() && swept.max.is_finite()) {
                return None;
            }
            let m = magnitude.max(swept.min.abs().max(swept.max.abs()).max_element());
            let g = 2.0 * SWEPT_MARGIN * (1.0 + m);
            let (lo, hi) = (swept.min - g, swept.max + g);
            data.extend([lo.x, lo.y, lo.z, 0.0, hi.x, hi.y, hi.z, 0.0].map(f32::to_bits));
            boxes += 1;
        }
        Some(Changes {
            bricks: self.bricks,
            data,
            boxes,
            lights_moved,
        })
    }
}
