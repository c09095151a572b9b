//! The light mesh of the paper (LMM): a uniform grid of light points with step
//! `h`, each carrying a visibility mask over the lights, interpolated at each
//! shading point within the radius `r = h * kI` (steps 1-6, formula 2).
//!
//! # Storage
//! A mask is computed only when a shading point first needs it (the paper's
//! lazy evaluation), exactly once, under parallel rendering, with no lock on
//! the path that reads a computed mask:
//!
//! - Light points live in **bricks** of 4 x 4 x 4 cells under a sparse radix
//!   tree (64 children per node), allocated when first touched, so memory grows
//!   with the points used and never with the whole grid.
//! - A cell is 4 bits: `0` = not computed, `1` = being computed by some
//!   thread, `2 + s` = computed, with palette slot `s` of its brick holding its
//!   mask (`15`: a slot past the thirteenth, named by a byte in the brick's
//!   wide table). The first thread to move a cell from `0` to `1` traces the
//!   mask's `nL` shadow segments; others that need the same cell meanwhile
//!   wait for it, so every mask is traced once.
//! - Neighbouring light points mostly see the same lights, so a brick's
//!   palette holds each distinct mask of its cells once (`ceil(nL / 64)` words
//!   each): four inline, more in blocks allocated only for bricks that need
//!   them. Storing a mask takes no lock: a slot is claimed by an atomic
//!   counter, and every link is created once by compare-and-swap.
//! - Nodes, bricks and blocks live in one heap of 64-bit words per mesh and
//!   link to each other by 32-bit offsets (`storage.rs`'s docs give the
//!   layout). `docs/PERFORMANCE.md` has the measured bytes per light point, and
//!   why bricks are only partly filled: the used points form a thin shell,
//!   about `kI` layers deep, over the visible surfaces.
//!
//! # Variable density
//! The mesh has an outer level over the scene's bounds (or a given box) and
//! optional regions, boxes with their own `h` and `kI`. A shading point uses
//! the smallest region that contains it (a region nested in another overrides
//! it; between equal volumes the later one wins), else the outer level. Each
//! level's lattice extends `r` past its box, so points near a region's face
//! still find a whole interpolation sphere.
//!
//! # Dynamic scenes
//! The paper's "Dynamic scenes" (`docs/PAPER.md`): a mask depends only
//! on the geometry and on the lights' positions, so the camera, materials and
//! light colours or intensities can change freely between frames. A moving
//! light invalidates its own bit, and a moving object the bits whose
//! segments might cross where it went. [`LightMesh::next_frame`] carries a
//! mesh to the next frame by those rules: it keeps every mask, retracing the
//! moved lights' bits and the bits a moved object may have changed (found by
//! a conservative segment/box test, culled over an octree of the light
//! points), and drops only the points with most of their bits crossed,
//! which are then traced again lazily when needed.

use std::sync::atomic::{AtomicU64, Ordering};

use glam::Vec3;

use crate::error::ValidationError;
use crate::geometry::Aabb;
use crate::scene::{Light, Scene};

mod dynamic;
mod gather;
mod lattice;
mod masks;
mod resolve;
mod settings;
mod storage;

pub use dynamic::{FrameChange, FrameReuse, RETRACE_MAX_SHARE, SWEPT_MARGIN, SweptPoint};
pub use gather::{Candidate, NO_SLOT, Neighbourhood};
pub use lattice::{Lattice, Level, LevelParams, MAX_AXIS_POINTS};
pub use masks::BLOCKER_PRECISION;
pub use resolve::{resolve_settings, resolved_settings, typical_object_size};
pub use settings::{
    DEFAULT_K, DEFAULT_STEPS_PER_DIAGONAL, DEFAULT_STEPS_PER_LIGHT_RADIUS,
    DEFAULT_STEPS_PER_OBJECT, KERNEL_REACH, KERNEL_SCALE, KERNEL_SHIFT_MAX, KERNEL_STEPS_PER_K,
    LIGHT_RADIUS_TO_MESH_RADIUS, LightMeshSettings, MAX_K, MAX_LEVELS, MeshParam, MeshRegion,
    MeshWeights, kernel_steps,
};
pub use storage::Finger;

use masks::light_key;
use storage::Store;

/// Bits per axis of a brick (4 x 4 x 4 cells) and of a tree node's fan-out
/// (4 x 4 x 4 children).
const BRICK_BITS: u32 = 2;
const FAN_BITS: u32 = 2;
const FAN: usize = 1 << (3 * FAN_BITS);

/// Counters of the mesh over its lifetime.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MeshCounters {
    /// Light points whose masks were computed (the paper's N_LM).
    pub computed: u64,
    /// Shadow segments traced from light points to lights.
    pub segments: u64,
    /// Blocker distances traced (adaptive mesh): one closest hit per
    /// blocked bit of a computed mask.
    pub distances: u64,
    /// Masks stored: the computed ones, each distinct mask once per brick.
    pub stored_masks: u64,
    /// Bricks of 4 x 4 x 4 cells allocated (touched by some light point).
    pub bricks: u64,
    /// Nodes of the sparse radix trees above the bricks.
    pub nodes: u64,
    /// Palette blocks past a brick's inline slots (and wide tables of cells
    /// whose slots a 4-bit cell cannot name).
    pub blocks: u64,
    /// Bytes of storage held: tree nodes, bricks, palette blocks (the
    /// pages of the storage touched so far), and the mesh itself.
    pub bytes: u64,
    /// Of `bytes`, the stored masks' words.
    pub mask_bytes: u64,
    /// Of `bytes`, the blocker distances stored with the masks (adaptive
    /// mesh only).
    pub distance_bytes: u64,
}

/// The light mesh: levels, their sparse storage, and the lights it masks.
pub struct LightMesh {
    /// Every lattice: first the levels, regions first, smallest first (later
    /// first among equal volumes), the outer level last; then the coarser
    /// lattices of the adaptive mesh's pyramids.
    levels: Vec<Level>,
    /// How many of `levels` are levels (the rest are coarser lattices).
    primary: usize,
    /// Per level, its pyramid: indices into `levels` of its lattices with
    /// steps `h, 2h, 4h, ...` (just itself for the paper's mesh).
    pyramids: Vec<Vec<usize>>,
    /// Whether the masks carry blocker distances ([`LightMesh::blocker`]).
    distances: bool,
    /// Of the lights, those whose distances are traced (bit `i % 64` of word
    /// `i / 64`): the lights whose widest penumbra can reach the finest
    /// kernel ([`LightMesh::keeps_distances`]).
    distance_lights: Vec<u64>,
    /// The adaptive mesh's kernel weights.
    weights: MeshWeights,
    /// Whether the last level is the outer one (not for a scene without
    /// geometry and no box given).
    has_outer: bool,
    /// Per light, its position, or for a directional light the unit
    /// direction towards it with `true`.
    lights: Vec<(Vec3, bool)>,
    store: Store,
    computed: AtomicU64,
    segments: AtomicU64,
    distances_traced: AtomicU64,
}

/// `scene`'s lights with their radii resolved ([`Scene::light_radii`]):
/// what a mesh is built with, for the choice of the lights whose blocker
/// distances it keeps.
pub fn resolved_lights(scene: &Scene) -> Vec<Light> {
    scene
        .lights
        .iter()
        .zip(scene.light_radii())
        .map(|(l, r)| Light {
            radius: Some(r),
            ..l.clone()
        })
        .collect()
}

impl LightMesh {
    /// Resolves `settings` over a scene whose geometry spans `scene_bounds`,
    /// for `lights`. Nothing is allocated for the lattice itself.
    pub fn new(
        settings: &LightMeshSettings,
        scene_bounds: Aabb,
        lights: &[Light],
    ) -> Result<Self, ValidationError> {
        let Lattice {
            mut levels,
            primary,
            pyramids,
            has_outer,
            adaptive,
        } = Lattice::resolve(settings, scene_bounds)?;
        // Per light a byte of blocker distance, eight to a word.
        let extra = if adaptive {
            lights.len().div_ceil(8)
        } else {
            0
        };
        let store = Store::new(lights.len(), extra);
        for l in &mut levels {
            store.plant(&mut l.tree);
        }
        // A light whose widest penumbra (a blocker half way to it) stays
        // under the finest kernel is never filtered: its narrow penumbrae
        // are traced, and its blocker distances would only cost segments.
        let finest = levels[..primary]
            .iter()
            .map(|l| kernel_steps(l.params.k) * l.params.step)
            .reduce(f32::min)
            .unwrap_or(0.0);
        let mut distance_lights = vec![0u64; lights.len().div_ceil(64).max(1)];
        for (i, l) in lights.iter().enumerate() {
            let wide = l.radius.is_none_or(|r| KERNEL_SCALE * r >= finest);
            if adaptive && wide && !l.is_directional() && l.radius != Some(0.0) {
                distance_lights[i / 64] |= 1 << (i % 64);
            }
        }
        Ok(Self {
            levels,
            primary,
            pyramids,
            distances: adaptive,
            distance_lights,
            weights: settings.weights.unwrap_or_default(),
            has_outer,
            lights: lights.iter().map(light_key).collect(),
            store,
            computed: AtomicU64::new(0),
            segments: AtomicU64::new(0),
            distances_traced: AtomicU64::new(0),
        })
    }

    /// The mesh of `scene.light_mesh` over `scene`'s geometry and lights.
    /// Without a step or penumbra, `h` is the median of the objects' world
    /// bounding-box diagonals over [`DEFAULT_STEPS_PER_OBJECT`].
    ///
    /// The adaptive mesh (the default) takes what it is not given from the
    /// lights' radii ([`resolved_settings`]).
    pub fn for_scene(scene: &Scene) -> Result<Self, ValidationError> {
        Self::for_scene_with(scene, &scene.light_mesh)
    }

    /// [`LightMesh::for_scene`] with `settings` in place of the scene's.
    pub fn for_scene_with(
        scene: &Scene,
        settings: &LightMeshSettings,
    ) -> Result<Self, ValidationError> {
        Self::new(
            &resolve_settings(scene, settings),
            scene.bounds(),
            &resolved_lights(scene),
        )
    }

    /// The paper's mesh for `scene` ([`LightMeshSettings::adaptive`] off),
    /// whatever its settings say: what the GPU's LMM1 renders.
    pub fn paper_for_scene(scene: &Scene) -> Result<Self, ValidationError> {
        Self::for_scene_with(scene, &resolve::paper_settings(scene))
    }

    /// The levels, regions first (smallest first), the outer level last.
    pub fn levels(&self) -> &[Level] {
        &self.levels[..self.primary]
    }

    /// Every lattice: the levels, then the adaptive pyramids' coarser
    /// lattices ([`LightMesh::pyramid`]). [`LightMesh::computed_points`]
    /// and [`SweptPoint::level`] index into these.
    pub fn lattices(&self) -> &[Level] {
        &self.levels
    }

    /// The lattices of `level`'s pyramid, finest (`level` itself) first,
    /// each step twice the last: indices into [`LightMesh::lattices`].
    pub fn pyramid(&self, level: &Level) -> &[usize] {
        &self.pyramids[level.key.1]
    }

    /// Whether the masks keep light `i`'s blocker distances: the adaptive
    /// mesh's lights of unknown radius, and those whose widest penumbra
    /// (`KERNEL_SCALE R`) reaches the finest kernel.
    #[inline]
    pub fn keeps_distances(&self, i: usize) -> bool {
        self.distance_lights[i / 64] & (1 << (i % 64)) != 0
    }

    /// How the adaptive mesh weighs its light points.
    pub fn weights(&self) -> MeshWeights {
        self.weights
    }

    /// Whether this is the adaptive mesh ([`LightMeshSettings::adaptive`]):
    /// pyramids of lattices, and blocker distances in the masks.
    pub fn is_adaptive(&self) -> bool {
        self.distances
    }

    /// The outer level's parameters (`None` for an empty scene).
    pub fn outer(&self) -> Option<LevelParams> {
        self.outer_level().map(|l| l.params)
    }

    /// The outer level (`None` for a scene without geometry and no box).
    pub fn outer_level(&self) -> Option<&Level> {
        self.levels().last().filter(|_| self.has_outer)
    }

    /// The regions' levels, smallest first.
    pub fn regions(&self) -> &[Level] {
        &self.levels[..self.primary - self.has_outer as usize]
    }

    /// Number of lights the masks cover.
    pub fn lights(&self) -> usize {
        self.lights.len()
    }

    /// Words per mask: `ceil(nL / 64)`.
    pub fn words(&self) -> usize {
        self.store.mask_words
    }

    /// Words of blocker distances per light point: `ceil(nL / 8)` for the
    /// adaptive mesh, else 0.
    pub fn blocker_words(&self) -> usize {
        self.store.value_words - self.store.mask_words
    }

    /// The level that applies at `p`: the smallest region containing it, else
    /// the outer level; `None` outside the mesh.
    pub fn level_at(&self, p: Vec3) -> Option<&Level> {
        self.levels().iter().find(|l| l.bounds.contains(p))
    }

    /// Every light point whose mask has been computed: (index into
    /// [`LightMesh::lattices`], lattice coordinates, mask id). For tests and
    /// tools; it walks the whole storage.
    pub fn computed_points(&self) -> Vec<(usize, [u32; 3], u32)> {
        let mut all = Vec::new();
        for (li, l) in self.levels.iter().enumerate() {
            let mut cells = Vec::new();
            self.store.computed(&l.tree, &mut cells);
            all.extend(cells.into_iter().map(|(c, id)| (li, c, id)));
        }
        all
    }

    /// Counters so far.
    pub fn counters(&self) -> MeshCounters {
        let c = self.store.counts();
        MeshCounters {
            computed: self.computed.load(Ordering::Relaxed),
            segments: self.segments.load(Ordering::Relaxed),
            distances: self.distances_traced.load(Ordering::Relaxed),
            stored_masks: c.masks as u64,
            bricks: c.bricks as u64,
            nodes: c.nodes as u64,
            blocks: c.blocks as u64,
            bytes: (c.bytes + size_of::<Self>()) as u64,
            mask_bytes: (c.masks * self.store.mask_words * 8) as u64,
            distance_bytes: (c.masks * (self.store.value_words - self.store.mask_words) * 8) as u64,
        }
    }
}
