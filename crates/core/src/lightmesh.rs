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
//!   link to each other by 32-bit offsets ([`storage`]'s docs give the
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

use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::accel::{Accelerator, ShadowHint};
use crate::geometry::{Aabb, Ray};
use crate::scene::{Light, LightKind, Scene, Shape, ValidationError};
use crate::simd::Lanes;

/// Default `kI`: the interpolation sphere holds about 33 light points, 17 of
/// them above a flat surface.
pub const DEFAULT_K: f32 = 2.0;
/// With no step given, [`LightMesh::for_scene`] makes `h` the median size
/// (bounding-box diagonal) of the scene's objects over this, so that the
/// penumbra, `2 r = 2 h kI`, is about a quarter of a typical object's size
/// whatever the scene's units and however large its ground plane.
pub const DEFAULT_STEPS_PER_OBJECT: f32 = 16.0;
/// With no step given and no scene to measure, [`LightMesh::new`] makes `h`
/// the outer box's diagonal over this.
pub const DEFAULT_STEPS_PER_DIAGONAL: f32 = 400.0;
/// A light mesh that imitates sphere lights of radius `R` uses the
/// interpolation radius `r = LIGHT_RADIUS_TO_MESH_RADIUS * R`: the ratio that
/// brought LMM closest to the reference method (mean FLIP) over the reference
/// scenes `base`, `many` and `leaves` (`docs/PERFORMANCE.md`, "From a light
/// radius to the mesh"). LMM's penumbra is `2 r` wide wherever it falls; a
/// sphere light's grows with the occluder's distance from the receiver, so no
/// single ratio fits contact shadows and distant occluders at once.
pub const LIGHT_RADIUS_TO_MESH_RADIUS: f32 = 0.3;

/// Largest `kI`: the sphere then holds about 17 000 light points.
pub const MAX_K: f32 = 16.0;
/// Most light points along one axis of one level (21-bit lattice coordinates).
pub const MAX_AXIS_POINTS: u64 = 1 << 21;

/// The light mesh parameters of a scene, as a user gives them; resolved into a
/// [`LightMesh`] by [`LightMesh::new`].
///
/// `step` is `h`; `k` is `kI`; `penumbra` asks for a penumbra width instead of a
/// step (`r = penumbra / 2`, so `h = penumbra / (2 kI)`). Give `step` or
/// `penumbra`, not both; with neither, `h` is the box's diagonal over
/// [`DEFAULT_STEPS_PER_DIAGONAL`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LightMeshSettings {
    pub step: Option<f32>,
    pub k: Option<f32>,
    pub penumbra: Option<f32>,
    /// The box the outer level covers; default: the scene's bounds.
    pub bounds: Option<Aabb>,
    pub regions: Vec<MeshRegion>,
    /// Penumbrae from the lights' sizes (the default, `None` or
    /// `Some(true)`): each level is a pyramid of lattices `h, 2h, 4h, ...`
    /// whose masks also keep, per blocked light, how far the blocker is, and
    /// each light's penumbra at a shading point is as wide as a sphere
    /// light of its radius casts there (`crate::integrator`'s adaptive LMM).
    /// `Some(false)`: the paper's method, one lattice per level and
    /// formula (2)'s box average over the radius `r = h kI`.
    pub adaptive: Option<bool>,
    /// Lattices per level of the adaptive mesh (`h` to `2^(levels-1) h`),
    /// 1 to [`MAX_LEVELS`]; default: enough for the largest light's widest
    /// penumbra ([`LightMesh::for_scene`]).
    pub levels: Option<u32>,
    /// How the adaptive mesh weighs its light points (default
    /// [`MeshWeights::Smooth`]).
    pub weights: Option<MeshWeights>,
}

/// Most lattices per level of an adaptive mesh.
pub const MAX_LEVELS: u32 = 8;

/// The weight of a light point in the adaptive mesh's average, by its
/// distance `d` from the centre of a kernel of radius `rho`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum MeshWeights {
    /// `(1 - d^2 / rho^2)^2`: no band where a point enters or leaves.
    #[default]
    Smooth,
    /// 1 inside, as formula (2) weighs its candidates.
    Box,
}

impl MeshWeights {
    pub fn name(self) -> &'static str {
        match self {
            MeshWeights::Smooth => "smooth",
            MeshWeights::Box => "box",
        }
    }
}

impl std::str::FromStr for MeshWeights {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "smooth" => Ok(MeshWeights::Smooth),
            "box" => Ok(MeshWeights::Box),
            _ => Err(format!("unknown mesh weights '{s}' (smooth or box)")),
        }
    }
}

impl std::fmt::Display for MeshWeights {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A box of the scene with its own mesh density. `step`, `k` and `penumbra`
/// mean what they mean in [`LightMeshSettings`]; what a region leaves out it
/// takes from the outer level (its `k`, and its `h` unless a penumbra is given).
#[derive(Clone, Debug, PartialEq)]
pub struct MeshRegion {
    pub name: String,
    pub bounds: Aabb,
    pub step: Option<f32>,
    pub k: Option<f32>,
    pub penumbra: Option<f32>,
}

fn err(path: impl Into<String>, message: impl Into<String>) -> ValidationError {
    ValidationError {
        path: path.into(),
        message: message.into(),
    }
}

fn positive(path: &str, what: &str, v: Option<f32>) -> Result<(), ValidationError> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => Err(err(
            path,
            format!("{what} must be a positive finite number, not {x}"),
        )),
        _ => Ok(()),
    }
}

fn check_k(path: &str, k: Option<f32>) -> Result<(), ValidationError> {
    positive(path, "the interpolation factor kI", k)?;
    match k {
        Some(k) if k > MAX_K => Err(err(
            path,
            format!(
                "kI = {k} is above the largest, {MAX_K} (the sphere would hold millions of points)"
            ),
        )),
        _ => Ok(()),
    }
}

fn check_box(path: &str, b: &Aabb) -> Result<(), ValidationError> {
    if !(b.min.is_finite() && b.max.is_finite()) {
        return Err(err(
            path,
            format!("box {} .. {} is not finite", b.min, b.max),
        ));
    }
    if b.is_empty() {
        return Err(err(
            path,
            format!("box {} .. {} is empty (min above max)", b.min, b.max),
        ));
    }
    Ok(())
}

impl LightMeshSettings {
    /// Checks every number; the point counts are checked by [`LightMesh::new`],
    /// which knows the scene's bounds.
    pub fn validate(&self) -> Result<(), ValidationError> {
        positive("light_mesh.step", "the mesh step h", self.step)?;
        check_k("light_mesh.k", self.k)?;
        positive("light_mesh.penumbra", "the penumbra width", self.penumbra)?;
        if self.step.is_some() && self.penumbra.is_some() {
            return Err(err(
                "light_mesh.penumbra",
                "give the mesh step or the penumbra width, not both",
            ));
        }
        if let Some(b) = &self.bounds {
            check_box("light_mesh.bounds", b)?;
        }
        if let Some(n) = self.levels {
            if !(1..=MAX_LEVELS).contains(&n) {
                return Err(err(
                    "light_mesh.levels",
                    format!("{n} lattices per level is not in 1..={MAX_LEVELS}"),
                ));
            }
        }
        for (i, r) in self.regions.iter().enumerate() {
            let p = |f: &str| format!("light_mesh.regions[{i}].{f}");
            check_box(&p("bounds"), &r.bounds)?;
            positive(&p("step"), "the mesh step h", r.step)?;
            check_k(&p("k"), r.k)?;
            positive(&p("penumbra"), "the penumbra width", r.penumbra)?;
            if r.step.is_some() && r.penumbra.is_some() {
                return Err(err(
                    p("penumbra"),
                    "give the mesh step or the penumbra width, not both",
                ));
            }
        }
        Ok(())
    }
}

mod storage;

pub use storage::Finger;
use storage::{BUSY, EMPTY, FIRST_ID, Store, Tree};

/// Bits per axis of a brick (4 x 4 x 4 cells) and of a tree node's fan-out
/// (4 x 4 x 4 children).
const BRICK_BITS: u32 = 2;
const FAN_BITS: u32 = 2;
const FAN: usize = 1 << (3 * FAN_BITS);

/// The resolved parameters of one mesh level.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LevelParams {
    /// Mesh step `h`.
    pub step: f32,
    /// `kI`.
    pub k: f32,
    /// Interpolation radius `r = h kI`.
    pub radius: f32,
}

/// One level of the mesh: a lattice `origin + h (i, j, k)` with its storage.
pub struct Level {
    pub name: String,
    /// Where this level applies.
    pub bounds: Aabb,
    pub params: LevelParams,
    origin: Vec3,
    inv_step: f32,
    dims: [u32; 3],
    volume: f32,
    tree: Tree,
    /// (mesh serial number, index in the mesh's levels): what a
    /// [`Neighbourhood`] remembers, so that it never mistakes a level of
    /// another mesh for its own.
    key: (u64, usize),
}

impl Level {
    fn new(
        name: String,
        bounds: Aabb,
        params: LevelParams,
        path: &str,
    ) -> Result<Self, ValidationError> {
        Self::padded(name, bounds, params, params.k, path)
    }

    /// [`Level::new`] with room for spheres of `reach` steps around points
    /// on the box's faces.
    fn padded(
        name: String,
        bounds: Aabb,
        params: LevelParams,
        reach: f32,
        path: &str,
    ) -> Result<Self, ValidationError> {
        let h = params.step as f64;
        // Lattice points sit at `bounds.min + (j + 1/2) h`: half a step off the
        // box's faces, where the scene's own planes often lie. `pad` more
        // points on each side cover the interpolation sphere of points on the
        // box's faces.
        let pad = reach.ceil() as f64 + 1.0;
        let ext = bounds.extent().as_dvec3();
        let mut dims = [0u32; 3];
        for (a, d) in dims.iter_mut().enumerate() {
            let n = (ext[a] / h).ceil() + 2.0 * pad + 1.0;
            if n.is_nan() || n > MAX_AXIS_POINTS as f64 {
                let axis = ["x", "y", "z"][a];
                return Err(err(
                    path,
                    format!(
                        "a mesh step of {} over {} along {axis} makes {n:.3e} light points on that axis; \
                         the most is {MAX_AXIS_POINTS} (use a larger step or a region)",
                        params.step, ext[a]
                    ),
                ));
            }
            *d = n as u32;
        }
        let origin = bounds.min + Vec3::splat((0.5 - pad) as f32 * params.step);
        let max_dim = *dims.iter().max().expect("three axes") as u64;
        Ok(Self {
            name,
            bounds,
            params,
            origin,
            inv_step: 1.0 / params.step,
            dims,
            volume: {
                let e = bounds.extent();
                e.x * e.y * e.z
            },
            tree: Tree::new(max_dim),
            key: (0, 0),
        })
    }

    /// The same lattice (name, box, parameters, origin and dimensions), for
    /// another mesh: that mesh plants its tree and sets its key.
    fn empty_copy(&self) -> Self {
        Self {
            name: self.name.clone(),
            bounds: self.bounds,
            params: self.params,
            origin: self.origin,
            inv_step: self.inv_step,
            dims: self.dims,
            volume: self.volume,
            tree: self.tree,
            key: self.key,
        }
    }

    /// How far, in cells, rounding can move a distance computed near the
    /// lattice coordinates `u` within `radius`: a few ulps of the largest
    /// coordinate involved, with a floor.
    fn slop(&self, u: Vec3, radius: f32) -> f32 {
        1e-4 + 16.0
            * f32::EPSILON
            * (u.abs().max_element()
                + self.origin.abs().max_element() * self.inv_step
                + radius * self.inv_step)
    }

    /// What tells this lattice from every other lattice of every mesh.
    #[inline]
    pub(crate) fn key(&self) -> (u64, usize) {
        self.key
    }

    /// Lattice points along each axis.
    pub fn dims(&self) -> [u32; 3] {
        self.dims
    }

    /// Position of lattice point `c`.
    #[inline]
    pub fn point(&self, c: [u32; 3]) -> Vec3 {
        self.origin + Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32) * self.params.step
    }
}

/// A light point chosen for a shading point: its lattice coordinates and
/// position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    pub cell: [u32; 3],
    pub x: Vec3,
    /// Its index in the [`Neighbourhood`] it came from ([`NO_SLOT`] from
    /// [`LightMesh::gather`]).
    pub slot: u32,
}

pub const NO_SLOT: u32 = u32::MAX;

/// The light points around a recent shading point, kept by a worker so that
/// the next shading points nearby (neighbouring pixels) test a short list
/// instead of walking the lattice, and reuse the mask ids already looked up.
/// It holds every light point within `r + slack` of its centre, so for any
/// shading point within `slack` of the centre it holds the whole
/// interpolation sphere: the result is exactly [`LightMesh::gather`]'s.
#[derive(Default)]
pub struct Neighbourhood {
    /// [`Level::key`] of the level it belongs to.
    level: Option<(u64, usize)>,
    center: Vec3,
    slack2: f32,
    /// The points' coordinates, padded with NaN to whole vectors.
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
    cells: Vec<[u32; 3]>,
    /// Mask ids looked up so far ([`NO_SLOT`] until then).
    pub(crate) ids: Vec<u32>,
    /// Their masks' words, [`LightMesh::words`] per point (valid where the
    /// id is).
    pub(crate) masks: Vec<u64>,
    /// Their blocker distance bytes (adaptive mesh), eight to a word,
    /// [`LightMesh::blocker_words`] per point (valid where the id is).
    blockers: Vec<u64>,
    flags: Vec<u64>,
}

/// The widest vector [`flag_points`] uses (AVX), to which a neighbourhood's
/// coordinates are padded.
const FLAG_LANES: usize = 8;

/// Steps 1-2 over a neighbourhood's points (`xs`, `ys`, `zs`, padded with
/// NaN to whole vectors), `L::N` at a time: sets bit `j % 64` of
/// `flags[j / 64]` for each point within `sqrt(r2)` of `p` on the side of
/// `n_geom`; returns the count within `sqrt(r2)` (step 1). The same
/// arithmetic as [`LightMesh::gather`] (glam's `length_squared` and `dot`
/// sum left to right), so both select the same points.
#[inline(always)]
fn flag_points<L: Lanes>(
    xs: &[f32],
    ys: &[f32],
    zs: &[f32],
    p: Vec3,
    n_geom: Vec3,
    r2: f32,
    flags: &mut [u64],
) -> u32 {
    let (px, py, pz) = (L::splat(p.x), L::splat(p.y), L::splat(p.z));
    let (nx, ny, nz) = (L::splat(n_geom.x), L::splat(n_geom.y), L::splat(n_geom.z));
    let (r2, zero) = (L::splat(r2), L::splat(0.0));
    let mut n1 = 0;
    for j in (0..xs.len()).step_by(L::N) {
        let dx = L::load(&xs[j..]).sub(px);
        let dy = L::load(&ys[j..]).sub(py);
        let dz = L::load(&zs[j..]).sub(pz);
        let d2 = dx.mul(dx).add(dy.mul(dy)).add(dz.mul(dz));
        let inside = d2.lt_mask(r2);
        let above = zero.le_mask(nx.mul(dx).add(ny.mul(dy)).add(nz.mul(dz)));
        n1 += inside.count_ones();
        flags[j / 64] |= ((inside & above) as u64) << (j % 64);
    }
    n1
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn flag_points_avx2(
    xs: &[f32],
    ys: &[f32],
    zs: &[f32],
    p: Vec3,
    n_geom: Vec3,
    r2: f32,
    flags: &mut [u64],
) -> u32 {
    flag_points::<crate::simd::F32x8>(xs, ys, zs, p, n_geom, r2, flags)
}

impl Neighbourhood {
    /// Whether it holds the interpolation sphere of any point of `level`
    /// at `p`.
    pub(crate) fn covers(&self, level: &Level, p: Vec3) -> bool {
        self.level == Some(level.key) && (p - self.center).length_squared() <= self.slack2
    }

    /// A bit per point (bit `j % 64` of word `j / 64`): whether the last
    /// [`LightMesh::select_near`] kept it. Equal flags in an unrefilled
    /// neighbourhood mean the same candidates.
    pub(crate) fn kept(&self) -> &[u64] {
        &self.flags
    }

    /// [`LightMesh::blocker`] of light `i` at point `s`, whose mask `held`
    /// looked up.
    #[inline]
    pub(crate) fn blocker(&self, s: usize, i: usize) -> Option<f32> {
        let bw = self.blockers.len() / self.ids.len().max(1);
        if bw == 0 {
            return None;
        }
        decode_blocker((self.blockers[s * bw + i / 8] >> (8 * (i % 8))) as u8)
    }

    /// Position of point `s`.
    #[inline]
    pub(crate) fn point(&self, s: usize) -> Vec3 {
        Vec3::new(self.xs[s], self.ys[s], self.zs[s])
    }

    /// Whether `hidden` holds for some kept point of the even colour of the
    /// lattice's checkerboard (every other point, spread evenly over the
    /// ball), asked in order until one does (the adaptive LMM's step 3),
    /// and how many points it was asked about.
    pub(crate) fn any_kept(&self, mut hidden: impl FnMut(Vec3) -> bool) -> (bool, u32) {
        let mut asked = 0;
        for (g, &word) in self.flags.iter().enumerate() {
            let mut bits = word;
            while bits != 0 {
                let j = g * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let [cx, cy, cz] = self.cells[j];
                if (cx + cy + cz) % 2 == 1 {
                    continue;
                }
                asked += 1;
                if hidden(Vec3::new(self.xs[j], self.ys[j], self.zs[j])) {
                    return (true, asked);
                }
            }
        }
        (false, asked)
    }

    /// The second half of [`LightMesh::gather_near`]: the kept points as
    /// candidates, in order.
    pub(crate) fn push_kept(&self, out: &mut Vec<Candidate>) {
        for (g, &word) in self.flags.iter().enumerate() {
            let mut bits = word;
            while bits != 0 {
                let j = g * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                out.push(Candidate {
                    cell: self.cells[j],
                    x: Vec3::new(self.xs[j], self.ys[j], self.zs[j]),
                    slot: j as u32,
                });
            }
        }
    }
}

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
    pub bricks: u64,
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

/// What changed between the frame a mesh was filled for and the next one
/// (the paper's "Dynamic scenes"; see [`LightMesh::next_frame`]).
#[derive(Clone, Copy, Debug)]
pub struct FrameChange<'a> {
    /// The next frame's lights: same number and order as the mesh's.
    pub lights: &'a [Light],
    /// World-space boxes swept by the objects that moved between the two
    /// frames (for each moved object, the union of its old and new world
    /// bounds). Conservative: a box may be larger than the object, never
    /// smaller. An empty box is ignored, an infinite one covers everything.
    pub swept: &'a [Aabb],
}

/// What [`LightMesh::next_frame`] did, for the per-frame statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameReuse {
    /// Computed light points carried over: their masks unchanged, or with
    /// some bits retraced (moved lights', and those a moved object may have
    /// changed).
    pub kept: u64,
    /// Computed light points dropped: more than [`RETRACE_MAX_SHARE`] of
    /// their bits may have been changed by a moved object, so they are left
    /// to be traced again, lazily, if a shading point needs them.
    pub invalidated: u64,
    /// Lights whose position (or, for a directional light, direction) changed.
    pub lights_moved: u32,
    /// Shadow segments traced to refresh moved lights' bits on kept points.
    pub segments: u64,
    /// Kept points with at least one bit retraced because its segment to a
    /// light that did not move could cross a swept box.
    pub masks_retraced: u64,
    /// Those bits, over all kept points: one shadow segment each.
    pub bits_retraced: u64,
}

/// A computed light point and the bits of its mask that a moved object may
/// have changed ([`LightMesh::swept_bits`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SweptPoint {
    /// Index into [`LightMesh::levels`].
    pub level: usize,
    /// Lattice coordinates in that level.
    pub cell: [u32; 3],
    /// Bit `i % 64` of word `i / 64` for light `i`, as in a mask.
    pub bits: Vec<u64>,
}

/// Margin of the swept-box test, relative to the largest coordinate
/// magnitude involved (the box's, and the segment's ends'; at least 1): each
/// swept box is grown by `SWEPT_MARGIN * (1 + magnitude)` on every side before
/// a segment is tested against it. The accelerator finds hits in object space
/// (a transformed ray, the watertight triangle test, the sphere's quadratic)
/// and world bounds are transformed corners, each rounded in `f32`, so a hit
/// can lie a little outside its object's world box. Measured
/// (`crates/core/tests/dynamic.rs`): at most 6 ulps of the magnitude for
/// transforms of condition number up to 100, 37 up to a few thousand
/// (sheared), growing slowly beyond; 256 ulps leaves a wide margin and is
/// 3 mm at 100 m from the origin.
pub const SWEPT_MARGIN: f32 = 256.0 * f32::EPSILON;

/// A swept box prepared for [`LightMesh::next_frame`]'s conservative test,
/// in `f64` (whose rounding is negligible beside [`SWEPT_MARGIN`]).
struct SweptBox {
    min: DVec3,
    max: DVec3,
    /// Largest coordinate magnitude of the box.
    magnitude: f64,
    /// The box is not finite: it may meet any segment.
    everything: bool,
}

impl SweptBox {
    /// `None` for an empty box, which meets nothing.
    fn new(b: &Aabb, index: usize) -> Result<Option<Self>, ValidationError> {
        if b.min.is_nan() || b.max.is_nan() {
            return Err(err(
                format!("swept[{index}]"),
                format!("box {} .. {} has a NaN coordinate", b.min, b.max),
            ));
        }
        if b.is_empty() {
            return Ok(None);
        }
        let (min, max) = (b.min.as_dvec3(), b.max.as_dvec3());
        Ok(Some(Self {
            min,
            max,
            magnitude: min.abs().max(max.abs()).max_element(),
            everything: !(b.min.is_finite() && b.max.is_finite()),
        }))
    }

    /// The margin for a segment whose ends have coordinates up to `m` in
    /// magnitude.
    #[inline]
    fn margin(&self, m: f64) -> f64 {
        SWEPT_MARGIN as f64 * (1.0 + self.magnitude.max(m))
    }

    /// Whether the box grown by `g` on every side overlaps `[lo, hi]`.
    #[inline]
    fn overlaps(&self, lo: DVec3, hi: DVec3, g: f64) -> bool {
        self.everything || ((self.min - g).cmple(hi).all() && (self.max + g).cmpge(lo).all())
    }

    /// Whether `o + t d`, `0 <= t <= t_end`, can meet the box: the slab test
    /// against the box grown by the margin for magnitude `m`. A direction that
    /// is not finite, or zero on a ray without end, may meet anything.
    #[inline]
    fn meets(&self, o: DVec3, d: DVec3, t_end: f64, m: f64) -> bool {
        self.meets_grown(o, d, t_end, self.margin(m))
    }

    /// [`SweptBox::meets`] against the box grown by `g` on every side.
    #[inline]
    fn meets_grown(&self, o: DVec3, d: DVec3, t_end: f64, g: f64) -> bool {
        if self.everything || !(o.is_finite() && d.is_finite()) {
            return true;
        }
        if t_end.is_infinite() && d == DVec3::ZERO {
            return true;
        }
        let (lo, hi) = (self.min - g, self.max + g);
        let (mut t0, mut t1) = (0.0f64, t_end);
        for a in 0..3 {
            if d[a] == 0.0 {
                if o[a] < lo[a] || o[a] > hi[a] {
                    return false;
                }
                continue;
            }
            let (n, f) = ((lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]);
            t0 = t0.max(n.min(f));
            t1 = t1.min(n.max(f));
            if t0 > t1 {
                return false;
            }
        }
        true
    }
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

/// `scene.light_mesh` with what it leaves out and the scene decides filled
/// in: the step `h` (of the outer level, which regions inherit) and, for the
/// adaptive mesh, the lattices per level.
///
/// - The paper's mesh: `h` is the median object size over
///   [`DEFAULT_STEPS_PER_OBJECT`].
/// - The adaptive mesh: the same, or the smallest light radius over
///   [`DEFAULT_STEPS_PER_LIGHT_RADIUS`] where that is coarser: the finest
///   lattice finds the shadow edges of the scene's objects, and a penumbra
///   narrower than its kernels is traced by sphere samples (cheaper than a
///   finer lattice's masks for many lights; measured in
///   `docs/PERFORMANCE.md`, "Penumbrae from the lights' sizes"). The
///   pyramids are deep enough that their coarsest
///   kernels ([`kernel_steps`]) hold the widest penumbra of the largest light
///   (a blocker half way to it: the kernel radius `KERNEL_SCALE R`) from the
///   finest step of any level.
///
/// Either way `h` is never finer than the lattice can hold over the outer
/// box (a few tiny objects in a vast scene).
pub fn resolved_settings(scene: &Scene) -> LightMeshSettings {
    resolve_settings(scene, &scene.light_mesh)
}

/// [`resolved_settings`] of `settings` in place of the scene's.
pub fn resolve_settings(scene: &Scene, settings: &LightMeshSettings) -> LightMeshSettings {
    let mut settings = settings.clone();
    let adaptive = settings.adaptive.unwrap_or(true);
    let k = settings.k.unwrap_or(DEFAULT_K);
    let radii: Vec<f32> = scene
        .light_radii()
        .into_iter()
        .filter(|&r| r > 0.0)
        .collect();
    let r_min = radii.iter().copied().reduce(f32::min);
    let r_max = radii.iter().copied().reduce(f32::max);
    if settings.step.is_none() && settings.penumbra.is_none() {
        let extent = settings
            .bounds
            .unwrap_or_else(|| scene.bounds())
            .extent()
            .max_element();
        let reach = if adaptive { KERNEL_REACH * k } else { k };
        let finest = extent / (MAX_AXIS_POINTS as f32 - 2.0 * (reach.ceil() + 1.0) - 4.0) * 1.01;
        let typical = typical_object_size(scene);
        let paper = typical.map(|d| (d / DEFAULT_STEPS_PER_OBJECT).max(finest));
        settings.step = match (adaptive, r_min) {
            (true, Some(r)) => Some(
                (r / DEFAULT_STEPS_PER_LIGHT_RADIUS)
                    .max(paper.unwrap_or(0.0))
                    .max(finest),
            ),
            _ => paper,
        };
    }
    if adaptive && settings.levels.is_none() {
        // The finest step of any level.
        let step_of = |step: Option<f32>, penumbra: Option<f32>, k: f32| {
            step.or(penumbra.map(|w| w / (2.0 * k)))
        };
        let outer = step_of(settings.step, settings.penumbra, k);
        let finest = settings
            .regions
            .iter()
            .filter_map(|r| step_of(r.step, r.penumbra, r.k.unwrap_or(k)).or(outer))
            .chain(outer)
            .reduce(f32::min);
        if let (Some(h), Some(r)) = (finest, r_max) {
            // Lattice j holds kernels up to `2 kernel_steps(k) 2^j h`.
            let widest = KERNEL_SCALE * r / (2.0 * kernel_steps(k) * h);
            let n = 1.0 + widest.max(1.0).log2().ceil();
            settings.levels = Some((n as u32).clamp(1, MAX_LEVELS));
        }
    }
    settings
}

/// With no step given, the adaptive mesh's `h` is at least the smallest
/// light radius over this: its finest kernels ([`kernel_steps`], `2 h` for
/// the default kI) then hold the penumbrae of blockers a quarter of the way
/// to the light and beyond (`r = R d_b / (d_L - d_b) >= 2 h / KERNEL_SCALE
/// = R / 3`); narrower ones are traced by sphere samples.
pub const DEFAULT_STEPS_PER_LIGHT_RADIUS: f32 = 4.0;
/// An adaptive kernel of radius `rho` reaches `rho` from its centre, which
/// is at most `KERNEL_SHIFT_MAX rho` from the shading point.
pub const KERNEL_SHIFT_MAX: f32 = 3.0;
/// Kernel radius over penumbra radius for the default (smooth) weights: the
/// kernel whose shadow edge has the spread of a sphere light's (see
/// `crate::integrator`'s adaptive LMM).
pub const KERNEL_SCALE: f32 = 1.5;
/// How far, in `kI h`, the lattices of an adaptive level must reach past
/// its box: the largest kernel of a lattice, `2 kernel_steps(kI) h`,
/// shifted by up to [`KERNEL_SHIFT_MAX`] times its radius.
pub const KERNEL_REACH: f32 = (1.0 + KERNEL_SHIFT_MAX) * 2.0 * KERNEL_STEPS_PER_K;
/// An adaptive kernel of radius `rho` uses the coarsest lattice whose step
/// `h` has `rho >= kernel_steps(kI) h`, so it averages about
/// `4/3 pi kernel_steps^3` light points or more (33 for the default kI),
/// at most 8 times that: with fewer, the average of a blotchy shadow (a
/// canopy's) is itself blotchy (`docs/PERFORMANCE.md`, "Penumbrae from the
/// lights' sizes").
pub const KERNEL_STEPS_PER_K: f32 = 1.0;

/// The smallest kernel radius, in steps, of a lattice: [`KERNEL_STEPS_PER_K`]
/// times `kI`.
#[inline]
pub fn kernel_steps(k: f32) -> f32 {
    KERNEL_STEPS_PER_K * k
}

/// Median world bounding-box diagonal of `scene`'s objects (`None` when
/// there are none, or the median is zero or not finite).
pub fn typical_object_size(scene: &Scene) -> Option<f32> {
    let mut d: Vec<f32> = scene
        .objects
        .iter()
        .map(|o| {
            let b = match &o.shape {
                Shape::Mesh(m) => m.bounds(),
                Shape::Sphere(s) => s.bounds(),
            };
            b.transformed(&o.world_from_object).diagonal()
        })
        .collect();
    if d.is_empty() {
        return None;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    (*m > 0.0 && m.is_finite()).then_some(*m)
}

/// `f32::floor` without the libm call that targets lacking SSE4.1 make of
/// it (exact; large and NaN inputs go to `f32::floor`).
#[inline]
fn floor(x: f32) -> f32 {
    if x.is_nan() || x.abs() >= 2.0e9 {
        return x.floor();
    }
    let t = x as i32 as f32;
    if t > x { t - 1.0 } else { t }
}

#[inline]
fn ceil(x: f32) -> f32 {
    -floor(-x)
}

/// Gives `levels` the keys of a new mesh: a serial number no other mesh has,
/// and each level's index.
fn set_keys(levels: &mut [Level]) {
    static SERIAL: AtomicU64 = AtomicU64::new(0);
    let serial = SERIAL.fetch_add(1, Ordering::Relaxed);
    for (i, l) in levels.iter_mut().enumerate() {
        l.key = (serial, i);
    }
}

/// What a mask needs of a light: its position, or for a directional light
/// the unit direction towards it with `true`.
fn light_key(l: &Light) -> (Vec3, bool) {
    match l.kind {
        LightKind::Directional { direction } => (-direction, true),
        _ => (l.position, false),
    }
}

/// `V(i, x)` for the light keyed `light` ([`light_key`]): one shadow segment
/// from the light point `x` to the light, or a ray without end towards a
/// directional light. A light at `x` itself is visible.
#[inline]
fn light_visible<A: Accelerator>(
    light: (Vec3, bool),
    x: Vec3,
    accel: &A,
    hint: &mut ShadowHint,
) -> bool {
    let (l, directional) = light;
    if directional {
        !accel.occluded_hinted(&Ray::new(x, l), f32::INFINITY, hint)
    } else {
        let v = l - x;
        let len = v.length();
        len == 0.0 || !accel.occluded_hinted(&Ray::new(x, v / len), len, hint)
    }
}

/// Relative precision of the blocker distances of [`LightMesh::blocker`]:
/// a share `u` of the segment is kept as the byte `255 + 16 log2 u`
/// (`2^(1/16)`, 4.4 %, apart), from `u = 2^-15.9` up.
pub const BLOCKER_PRECISION: f32 = 0.044;

/// The byte of [`LightMesh::blocker`] for the share `u` of a segment, in
/// `1..=255` (0 is "seen").
#[inline]
fn encode_blocker(u: f32) -> u8 {
    let q = 255.0 + 16.0 * u.max(1e-30).log2();
    // NaN (a segment of no length) goes to the far end.
    if q.is_nan() {
        255
    } else {
        q.round().clamp(1.0, 255.0) as u8
    }
}

#[inline]
fn decode_blocker(q: u8) -> Option<f32> {
    static TABLE: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    let t = TABLE.get_or_init(|| std::array::from_fn(|q| ((q as f32 - 255.0) / 16.0).exp2()));
    (q != 0).then(|| t[q as usize])
}

/// The blocker byte of a blocked segment from `x` to `light`: where the
/// nearest hit lies on it, as a share of its length ([`encode_blocker`]).
/// The closest hit, not the occlusion test's first, so that the byte is a
/// function of the segment alone (the occlusion test's answer depends on
/// its hints).
fn blocker_distance<A: Accelerator>(light: (Vec3, bool), x: Vec3, accel: &A) -> u8 {
    let (l, directional) = light;
    if directional {
        // Parallel light has no size: its distance is never read.
        return 255;
    }
    let v = l - x;
    let len = v.length();
    let t = accel
        .intersect(&Ray::new(x, v / len), len)
        .map_or(len, |h| h.t);
    encode_blocker(t / len)
}

thread_local! {
    /// Per light, what last blocked a mask segment traced on this thread
    /// ([`Accelerator::occluded_hinted`]): a worker traces the light points
    /// around its shading points one after another, and segments from
    /// neighbouring points to a light are often blocked by the same object.
    static MASK_HINTS: Cell<Vec<ShadowHint>> = const { Cell::new(Vec::new()) };
}

/// Runs `f` with this thread's mask hints for `lights` lights. They are taken
/// out while `f` runs, so a nested call (an accelerator that ran rayon tasks
/// could bring one) starts from fresh hints instead of failing a borrow.
fn with_hints<R>(lights: usize, f: impl FnOnce(&mut [ShadowHint]) -> R) -> R {
    let mut h = MASK_HINTS.take();
    if h.len() < lights {
        h.resize(lights, ShadowHint::default());
    }
    let out = f(&mut h[..lights]);
    MASK_HINTS.set(h);
    out
}

/// Index within its brick of lattice point `c`.
#[inline]
fn cell_index(c: [u32; 3]) -> usize {
    let m = (1u32 << BRICK_BITS) - 1;
    ((c[0] & m) | ((c[1] & m) << BRICK_BITS) | ((c[2] & m) << (2 * BRICK_BITS))) as usize
}

fn resolve(
    step: Option<f32>,
    k: Option<f32>,
    penumbra: Option<f32>,
    fallback: LevelParams,
) -> LevelParams {
    let k = k.unwrap_or(fallback.k);
    let step = match (step, penumbra) {
        (Some(h), _) => h,
        (None, Some(w)) => w / (2.0 * k),
        (None, None) => fallback.step,
    };
    LevelParams {
        step,
        k,
        radius: step * k,
    }
}

impl LightMesh {
    /// Resolves `settings` over a scene whose geometry spans `scene_bounds`,
    /// for `lights`. Nothing is allocated for the lattice itself.
    pub fn new(
        settings: &LightMeshSettings,
        scene_bounds: Aabb,
        lights: &[Light],
    ) -> Result<Self, ValidationError> {
        settings.validate()?;
        let adaptive = settings.adaptive.unwrap_or(true);
        let depth = if adaptive {
            settings.levels.unwrap_or(1) as usize
        } else {
            1
        };
        // An adaptive level's lattices hold the kernels of points on its
        // box's faces (shifted towards the light): `KERNEL_REACH` steps.
        let lattice = |name: String, bounds: Aabb, params: LevelParams, path: &str| {
            if adaptive {
                Level::padded(name, bounds, params, KERNEL_REACH * params.k, path)
            } else {
                Level::new(name, bounds, params, path)
            }
        };
        let outer_box = settings.bounds.unwrap_or(scene_bounds);
        let k = settings.k.unwrap_or(DEFAULT_K);
        let auto_step = {
            let d = outer_box.diagonal();
            if d > 0.0 && d.is_finite() {
                d / DEFAULT_STEPS_PER_DIAGONAL
            } else {
                1.0
            }
        };
        let outer = resolve(
            settings.step,
            Some(k),
            settings.penumbra,
            LevelParams {
                step: auto_step,
                k,
                radius: auto_step * k,
            },
        );
        let mut levels = Vec::new();
        for (i, r) in settings.regions.iter().enumerate() {
            let params = resolve(r.step, r.k, r.penumbra, outer);
            // Name what set the step: the region's step or penumbra, else
            // the outer level's (which the region inherits).
            let path = match (r.step, r.penumbra) {
                (Some(_), _) => format!("light_mesh.regions[{i}].step"),
                (None, Some(_)) => format!("light_mesh.regions[{i}].penumbra"),
                (None, None) => format!("light_mesh.regions[{i}].bounds"),
            };
            levels.push(lattice(r.name.clone(), r.bounds, params, &path)?);
        }
        // Smallest first; `sort_by` is stable, so reverse first to put the
        // later of two equal volumes first.
        levels.reverse();
        levels.sort_by(|a, b| a.volume.total_cmp(&b.volume));
        let has_outer = !outer_box.is_empty();
        if has_outer {
            let path = if settings.penumbra.is_some() {
                "light_mesh.penumbra"
            } else {
                "light_mesh.step"
            };
            let mut outer_level = lattice("outer".into(), outer_box, outer, path)?;
            // Shading points a hair outside the scene's bounds (rounding of the
            // hit point) still belong to the outer level.
            if settings.bounds.is_none() {
                let pad = Vec3::splat(outer.radius);
                outer_level.bounds = Aabb::new(outer_box.min - pad, outer_box.max + pad);
            }
            levels.push(outer_level);
        }
        // The pyramids: each level's coarser lattices, over the same box.
        let primary = levels.len();
        let mut pyramids = Vec::with_capacity(primary);
        for li in 0..primary {
            let mut pyramid = vec![li];
            for j in 1..depth {
                let base = &levels[li];
                let step = base.params.step * (1u32 << j) as f32;
                let params = LevelParams {
                    step,
                    k: base.params.k,
                    radius: step * base.params.k,
                };
                let name = format!("{} ({}h)", base.name, 1u32 << j);
                let (bounds, path) = (base.bounds, format!("light_mesh.levels ({name})"));
                pyramid.push(levels.len());
                levels.push(lattice(name, bounds, params, &path)?);
            }
            pyramids.push(pyramid);
        }
        set_keys(&mut levels);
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
        // The lights with their radii resolved, for the distances' choice.
        let lights: Vec<Light> = scene
            .lights
            .iter()
            .zip(scene.light_radii())
            .map(|(l, r)| Light {
                radius: Some(r),
                ..l.clone()
            })
            .collect();
        Self::new(&resolve_settings(scene, settings), scene.bounds(), &lights)
    }

    /// The paper's mesh for `scene` ([`LightMeshSettings::adaptive`] off),
    /// whatever its settings say: what the GPU's LMM1 renders.
    pub fn paper_for_scene(scene: &Scene) -> Result<Self, ValidationError> {
        let settings = LightMeshSettings {
            adaptive: Some(false),
            ..scene.light_mesh.clone()
        };
        Self::for_scene_with(scene, &settings)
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

    /// Steps 1 and 2 at shading point `p` with geometric normal `n_geom`:
    /// appends to `out` the light points of `level` with `|x - p| < r` that lie
    /// on the seen side, `(n_geom, x - p) >= 0`. Returns the size of the step-1
    /// set.
    pub fn gather(&self, level: &Level, p: Vec3, n_geom: Vec3, out: &mut Vec<Candidate>) -> u32 {
        self.lattice_ball(level, p, level.params.radius, n_geom, true, out)
    }

    /// The lattice points of `level` within `radius` of `p` (on the side of
    /// `n_geom` if `one_side`), appended to `out`; returns how many lie within
    /// `radius` on either side.
    fn lattice_ball(
        &self,
        level: &Level,
        p: Vec3,
        radius: f32,
        n_geom: Vec3,
        one_side: bool,
        out: &mut Vec<Candidate>,
    ) -> u32 {
        let r2 = radius * radius;
        let mut n1 = 0;
        self.lattice_rows(level, p, radius, |y, z, x0, x1| {
            // Branch-free: which points pass is unpredictable, so every
            // point is written to spare capacity and kept by bumping the
            // length.
            out.reserve((x1 - x0 + 1) as usize);
            let base = out.len();
            let spare = out.spare_capacity_mut();
            let mut kept = 0;
            for x in x0..=x1 {
                let c = [x, y, z];
                let xp = level.point(c);
                let d = xp - p;
                let inside = d.length_squared() < r2;
                n1 += inside as u32;
                spare[kept].write(Candidate {
                    cell: c,
                    x: xp,
                    slot: NO_SLOT,
                });
                kept += (inside & (!one_side | (n_geom.dot(d) >= 0.0))) as usize;
            }
            // SAFETY: the first `kept` spare slots were written above.
            unsafe { out.set_len(base + kept) };
        });
        n1
    }

    /// The rows of `level`'s lattice that may hold points within `radius`
    /// of `p`: `row(y, z, x0, x1)` for each, in lattice order (z, then y,
    /// then x). The ranges are widened for rounding, so a point the exact
    /// test `|x - p|^2 < radius^2` on [`Level::point`] keeps is never left
    /// out; the caller makes that test.
    #[inline(always)]
    fn lattice_rows(
        &self,
        level: &Level,
        p: Vec3,
        radius: f32,
        mut row: impl FnMut(u32, u32, u32, u32),
    ) {
        let u = (p - level.origin) * level.inv_step;
        if !u.is_finite() {
            return;
        }
        // The lattice ranges below work in lattice units; the exact test on
        // `Level::point`, in world units. Both round, so the ranges are
        // widened: rounding never drops a point the exact test would keep.
        let slop = level.slop(u, radius);
        let k = radius * level.inv_step + slop;
        let r2_range = (radius + slop * level.params.step).powi(2);
        let mut lo = [0u32; 3];
        let mut hi = [0u32; 3];
        for a in 0..3 {
            let l = ceil(u[a] - k).max(0.0);
            let h = floor(u[a] + k).min(level.dims[a] as f32 - 1.0);
            if l > h {
                return;
            }
            lo[a] = l as u32;
            hi[a] = h as u32;
        }
        // Slice by slice: each (z, y) row's x range comes from the circle's
        // half-chord (widened by a cell for rounding).
        for z in lo[2]..=hi[2] {
            let dz = (z as f32 - u.z) * level.params.step;
            let rem_z = r2_range - dz * dz;
            if rem_z <= 0.0 {
                continue;
            }
            for y in lo[1]..=hi[1] {
                let dy = (y as f32 - u.y) * level.params.step;
                let rem = rem_z - dy * dy;
                if rem <= 0.0 {
                    continue;
                }
                let half = rem.sqrt() * level.inv_step;
                let x0 = floor(u.x - half - slop).max(lo[0] as f32) as u32;
                let x1 = ceil(u.x + half + slop).min(hi[0] as f32) as u32;
                if x0 <= x1 {
                    row(y, z, x0, x1);
                }
            }
        }
    }

    /// Calls `f(cell, x, d2)` for every lattice point `x` of `level` with
    /// `d2 = |x - c|^2 < rho^2`, in lattice order (the same test as
    /// [`LightMesh::gather`]'s, without the side).
    #[inline]
    pub(crate) fn ball(
        &self,
        level: &Level,
        c: Vec3,
        rho: f32,
        mut f: impl FnMut([u32; 3], Vec3, f32),
    ) {
        let r2 = rho * rho;
        self.lattice_rows(level, c, rho, |y, z, x0, x1| {
            for x in x0..=x1 {
                let cell = [x, y, z];
                let xp = level.point(cell);
                let d2 = (xp - c).length_squared();
                if d2 < r2 {
                    f(cell, xp, d2);
                }
            }
        });
    }

    /// [`LightMesh::gather`] through `nb`: the same candidates (in lattice
    /// order, each with its `slot` in `nb`), refilling `nb` only when `p` has
    /// moved more than half a step from its centre or changed level.
    pub fn gather_near(
        &self,
        nb: &mut Neighbourhood,
        level: &Level,
        p: Vec3,
        n_geom: Vec3,
        out: &mut Vec<Candidate>,
    ) -> u32 {
        let n1 = self.select_near(nb, level, p, n_geom);
        nb.push_kept(out);
        n1
    }

    /// The first half of [`LightMesh::gather_near`]: refills `nb` if needed
    /// and flags the points that steps 1-2 keep ([`Neighbourhood::kept`]);
    /// returns the count after step 1.
    pub(crate) fn select_near(
        &self,
        nb: &mut Neighbourhood,
        level: &Level,
        p: Vec3,
        n_geom: Vec3,
    ) -> u32 {
        if !nb.covers(level, p) {
            let slack = 0.5 * level.params.step;
            // The margin absorbs rounding in the distances: the list must
            // hold every point within `r` of any point within `slack`.
            let u = (p - level.origin) * level.inv_step;
            let slop = level.slop(u, level.params.radius + slack);
            let reach = level.params.radius + slack * 1.01 + level.params.step * 4.0 * slop;
            nb.level = Some(level.key);
            nb.center = p;
            nb.slack2 = slack * slack;
            // The points within `reach`, straight into the neighbourhood's
            // arrays: `lattice_ball`'s set, positions and test, with each
            // row's y and z (and their squares) computed once. Every point
            // of a row is written, and kept by advancing the count.
            let (o, step, reach2) = (level.origin, level.params.step, reach * reach);
            let Neighbourhood {
                xs, ys, zs, cells, ..
            } = nb;
            // Room for the ball's points (a sphere of `reach` widened by a
            // cell and a half), grown should rounding ever need more.
            let k = reach * level.inv_step + 1.5;
            let room = (4.2 * k * k * k) as usize;
            for v in [&mut *xs, &mut *ys, &mut *zs] {
                v.clear();
                v.resize(room, 0.0);
            }
            cells.clear();
            cells.resize(room, [0; 3]);
            let mut n = 0;
            self.lattice_rows(level, p, reach, |y, z, x0, x1| {
                let len = n + (x1 - x0 + 1) as usize;
                if len > cells.len() {
                    for v in [&mut *xs, &mut *ys, &mut *zs] {
                        v.resize(len, 0.0);
                    }
                    cells.resize(len, [0; 3]);
                }
                let (yp, zp) = (o.y + y as f32 * step, o.z + z as f32 * step);
                let (dy, dz) = (yp - p.y, zp - p.z);
                let (dyy, dzz) = (dy * dy, dz * dz);
                for x in x0..x1 + 1 {
                    let xp = o.x + x as f32 * step;
                    let dx = xp - p.x;
                    (xs[n], ys[n], zs[n], cells[n]) = (xp, yp, zp, [x, y, z]);
                    n += ((dx * dx + dyy) + dzz < reach2) as usize;
                }
            });
            cells.truncate(n);
            // NaN padding to whole vectors: never inside, never above.
            let padded = n.next_multiple_of(FLAG_LANES);
            for v in [xs, ys, zs] {
                v.truncate(n);
                v.resize(padded, f32::NAN);
            }
            nb.ids.clear();
            nb.ids.resize(n, NO_SLOT);
            nb.masks.clear();
            nb.masks.resize(n * self.words(), 0);
            nb.blockers.clear();
            nb.blockers.resize(n * self.blocker_words(), 0);
        }
        let r2 = level.params.radius * level.params.radius;
        nb.flags.clear();
        nb.flags.resize(nb.xs.len().div_ceil(64), 0);
        let (xs, ys, zs, flags) = (&nb.xs[..], &nb.ys[..], &nb.zs[..], &mut nb.flags[..]);
        #[cfg(target_arch = "x86_64")]
        if crate::simd::has_avx2() {
            // SAFETY: the CPU supports AVX2, checked just above.
            return unsafe { flag_points_avx2(xs, ys, zs, p, n_geom, r2, flags) };
        }
        flag_points::<crate::simd::F32x4>(xs, ys, zs, p, n_geom, r2, flags)
    }

    /// Step 5's input: the id of light point `c`'s mask in `level`, tracing
    /// its shadow segments on first use. The mask's words are
    /// [`LightMesh::mask`]`(id)`.
    pub fn mask_id<A: Accelerator>(&self, level: &Level, c: [u32; 3], accel: &A) -> u32 {
        self.lookup(level, c, accel, &mut Finger::default()).0
    }

    /// [`LightMesh::mask_id`] through a worker's `finger`, and the
    /// nanoseconds this call spent tracing.
    #[inline]
    pub(crate) fn lookup<A: Accelerator>(
        &self,
        level: &Level,
        c: [u32; 3],
        accel: &A,
        finger: &mut Finger,
    ) -> (u32, u64) {
        debug_assert!(
            (0..3).all(|a| c[a] < level.dims[a]),
            "cell {c:?} outside the lattice {:?}",
            level.dims
        );
        let store = &self.store;
        let brick = store.brick_near(&level.tree, level.key, c, finger);
        let j = cell_index(c);
        let cell = store.cell(brick, j);
        let v = cell.load();
        if v >= FIRST_ID {
            return (store.handle(brick, j, v), 0);
        }
        // Trace it, unless another thread is tracing it: then wait, and take
        // over should that thread give the cell back (its tracing panicked).
        let t = Instant::now();
        let mut spins = 0u32;
        let mut v = v;
        loop {
            if v >= FIRST_ID {
                return (store.handle(brick, j, v), t.elapsed().as_nanos() as u64);
            }
            if v == EMPTY && cell.claim() {
                let value = self.trace_cell(level, c, brick, j, cell, accel);
                return (store.handle(brick, j, value), t.elapsed().as_nanos() as u64);
            }
            debug_assert!(v == EMPTY || v == BUSY);
            spins += 1;
            if spins < 64 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
            v = cell.load();
        }
    }

    /// The mask words of `nb`'s point `s`, looked up through `finger` (and
    /// traced on first use) unless `nb` holds them already; with the
    /// nanoseconds this call spent tracing.
    #[inline(always)]
    pub(crate) fn held<'n, A: Accelerator>(
        &self,
        nb: &'n mut Neighbourhood,
        level: &Level,
        s: usize,
        accel: &A,
        finger: &mut Finger,
    ) -> (&'n [u64], u64) {
        let words = self.words();
        let mut ns = 0;
        if nb.ids[s] == NO_SLOT {
            let id;
            (id, ns) = self.lookup(level, nb.cells[s], accel, finger);
            nb.ids[s] = id;
            let value = self.store.mask(id);
            let held = &mut nb.masks[s * words..(s + 1) * words];
            for (h, v) in held.iter_mut().zip(value) {
                *h = v.load(Ordering::Relaxed);
            }
            let bw = self.blocker_words();
            let extra = &mut nb.blockers[s * bw..(s + 1) * bw];
            for (h, v) in extra.iter_mut().zip(&value[words..]) {
                *h = v.load(Ordering::Relaxed);
            }
        }
        (&nb.masks[s * words..(s + 1) * words], ns)
    }

    /// Traces the mask of light point `c` (cell `j` of `brick`, which this
    /// thread has just claimed), stores and publishes it; returns the cell's
    /// value.
    #[cold]
    fn trace_cell<A: Accelerator>(
        &self,
        level: &Level,
        c: [u32; 3],
        brick: u32,
        j: usize,
        cell: storage::Cell<'_>,
        accel: &A,
    ) -> u8 {
        // Should tracing panic, the cell goes back to EMPTY, and a thread
        // waiting for it (or the next to need it) traces it instead.
        struct Reset<'a>(storage::Cell<'a>);
        impl Drop for Reset<'_> {
            fn drop(&mut self) {
                self.0.release();
            }
        }
        let reset = Reset(cell);
        let mask = self.trace_value(level.point(c), accel);
        let value = self.store.put(brick, j, &mask);
        std::mem::forget(reset);
        cell.publish(value);
        self.computed.fetch_add(1, Ordering::Relaxed);
        value
    }

    /// The words of mask `id`: bit `i % 64` of word `i / 64` is `N^x(i)`.
    #[inline]
    pub fn mask(&self, id: u32) -> impl Iterator<Item = u64> + '_ {
        self.store.mask(id)[..self.store.mask_words]
            .iter()
            .map(|w| w.load(Ordering::Relaxed))
    }

    /// Where the segment from the light point of mask `id` to light `i` is
    /// blocked, as a share of its length (the nearest blocker's distance
    /// from the point over the point's distance to the light, to within
    /// [`BLOCKER_PRECISION`]): `None` where the light is seen, or the mesh
    /// keeps no distances (the paper's mesh, directional lights).
    #[inline]
    pub fn blocker(&self, id: u32, i: usize) -> Option<f32> {
        if !self.distances {
            return None;
        }
        let w = self.store.mask(id)[self.store.mask_words + i / 8].load(Ordering::Relaxed);
        decode_blocker((w >> (8 * (i % 8))) as u8)
    }

    /// Word `word` of mask `id`: bits `64 word ..` of `N^x`.
    #[inline]
    pub fn mask_word(&self, id: u32, word: usize) -> u64 {
        self.store.mask(id)[word].load(Ordering::Relaxed)
    }

    /// `N^x(i) = V(i, x)` for every light: one shadow segment from the free
    /// point `x` to each light; [`LightMesh::words`] words.
    pub fn evaluate<A: Accelerator>(&self, x: Vec3, accel: &A) -> Vec<u64> {
        let mut mask = self.trace_value(x, accel);
        mask.truncate(self.store.mask_words);
        mask
    }

    /// The blocker distances of [`LightMesh::evaluate`]`(x)`: per light,
    /// what [`LightMesh::blocker`] gives for the mask stored at `x` (`None`
    /// where the light is seen, and for the paper's mesh).
    pub fn evaluate_blockers<A: Accelerator>(&self, x: Vec3, accel: &A) -> Vec<Option<f32>> {
        let value = self.trace_value(x, accel);
        (0..self.lights.len())
            .map(|i| self.value_blocker(&value, i))
            .collect()
    }

    /// [`LightMesh::blocker`] of light `i` in a stored value.
    fn value_blocker(&self, value: &[u64], i: usize) -> Option<f32> {
        if !self.distances {
            return None;
        }
        decode_blocker((value[self.store.mask_words + i / 8] >> (8 * (i % 8))) as u8)
    }

    /// Every blocker distance of mask `id` ([`LightMesh::blocker`] of each
    /// light).
    pub fn blockers(&self, id: u32) -> Vec<Option<f32>> {
        (0..self.lights.len())
            .map(|i| self.blocker(id, i))
            .collect()
    }

    /// What a light point stores: its mask and, for the adaptive mesh, the
    /// blocker distance of each blocked light ([`LightMesh::blocker`]), a
    /// byte per light.
    fn trace_value<A: Accelerator>(&self, x: Vec3, accel: &A) -> Vec<u64> {
        let mut mask = vec![0u64; self.store.value_words];
        with_hints(self.lights.len(), |hints| {
            for (i, (&light, hint)) in self.lights.iter().zip(hints).enumerate() {
                self.trace_bit(&mut mask, i, light, x, accel, hint);
            }
        });
        self.segments
            .fetch_add(self.lights.len() as u64, Ordering::Relaxed);
        mask
    }

    /// Bit `i` of `value` (a mask and, for the adaptive mesh, its
    /// distances) for `light` (light `i`'s [`light_key`]) at `x`: traced and
    /// set or cleared, with the blocker's distance byte.
    #[inline]
    fn trace_bit<A: Accelerator>(
        &self,
        value: &mut [u64],
        i: usize,
        light: (Vec3, bool),
        x: Vec3,
        accel: &A,
        hint: &mut ShadowHint,
    ) {
        let visible = light_visible(light, x, accel, hint);
        let bit = 1u64 << (i % 64);
        if visible {
            value[i / 64] |= bit;
        } else {
            value[i / 64] &= !bit;
        }
        if self.distances {
            let q = if visible || !self.keeps_distances(i) {
                0
            } else {
                self.distances_traced.fetch_add(1, Ordering::Relaxed);
                blocker_distance(light, x, accel)
            };
            let (w, shift) = (self.store.mask_words + i / 8, 8 * (i % 8));
            value[w] = (value[w] & !(0xff << shift)) | (q as u64) << shift;
        }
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

/// Most bits of a light point that [`LightMesh::next_frame`] retraces for
/// moved objects, as a share of the lights: a point with more bits whose
/// segments may cross a swept box is dropped instead, and traced again only
/// if a shading point needs it (`docs/PERFORMANCE.md`, "Animation", has the
/// measurements behind the value).
pub const RETRACE_MAX_SHARE: f32 = 0.75;

/// Octree nodes of at most this many light points are not split further:
/// each point is tested against the pairs left.
const LEAF_POINTS: usize = 8;
/// Octree nodes of at least this many light points visit their children in
/// parallel.
const PARALLEL_POINTS: usize = 2048;

/// A light that did not move, as the swept test sees it.
struct StillLight {
    /// Its bit in the masks.
    bit: usize,
    /// Its [`light_key`] position (for `evaluate`'s zero-length segments).
    key: Vec3,
    /// Its position, or for a directional light the direction towards it.
    at: DVec3,
    directional: bool,
    /// Largest coordinate magnitude of its position (0 if directional).
    magnitude: f64,
}

/// A computed light point of a mesh being carried to the next frame.
#[derive(Clone, Copy)]
struct CarriedPoint {
    /// Index into [`LightMesh::levels`].
    level: u32,
    /// The lattice coordinates' bits interleaved (z y x, z y x, ...): sorted
    /// by it, the points of every octree node of the lattice are contiguous.
    morton: u64,
    c: [u32; 3],
    /// Its mask id in the old mesh.
    id: u32,
    x: Vec3,
}

fn morton(c: [u32; 3]) -> u64 {
    let mut m = 0u64;
    for bit in 0..21 {
        for (a, &v) in c.iter().enumerate() {
            m |= (((v >> bit) & 1) as u64) << (3 * bit + a);
        }
    }
    m
}

/// Which segments from light points to the lights that did not move may
/// cross a swept box: the test of [`SweptBox::meets`], exactly as it would
/// run on every (point, light, box), but only where an octree over the
/// points' lattice coordinates cannot rule it out.
///
/// A node's test of a (light, box) pair is conservative: every point `x` of
/// the node lies within `rho` (half the diagonal of the points' bounds) of
/// their centre `c`, so each point of the segment from `x` to the light
/// (`x + t (l - x)`, `0 <= t <= 1`) lies within `(1 - t) rho <= rho` of the
/// point `c + t (l - c)` (towards a directional light, `x + t d` within
/// `rho` of `c + t d`). If a segment from a point of the node meets the box
/// grown by the point's margin, the segment from `c` meets it grown by
/// `rho` more. The node uses the largest margin of its points (the margin
/// grows with the magnitude) twice over, the second time for its own
/// rounding in `f64`, which is some `1e-15` of the magnitude against the
/// margin's `3e-5`. And the segments from the node's points all lie in the
/// bounds of the points and the light (for a directional light, those
/// bounds stretched to infinity along the direction), which must overlap
/// the grown box.
struct SweptTest {
    boxes: Vec<SweptBox>,
    lights: Vec<StillLight>,
    /// Bits that may cross any box: still lights that are not finite, whose
    /// segments no box test can bound.
    always: Vec<u64>,
    words: usize,
}

impl SweptTest {
    /// The (light, box) pairs, `light * boxes + box`, that may meet a
    /// segment from some point of `pts`, among `parent`'s.
    fn node_pairs(&self, pts: &[CarriedPoint], parent: &[u32]) -> Vec<u32> {
        let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        let mut finite = true;
        for p in pts {
            let x = p.x.as_dvec3();
            lo = lo.min(x);
            hi = hi.max(x);
            finite &= p.x.is_finite();
        }
        if !finite {
            return parent.to_vec();
        }
        let c = (lo + hi) * 0.5;
        let rho = (hi - lo).length() * 0.5;
        let m_points = lo.abs().max(hi.abs()).max_element();
        let nb = self.boxes.len();
        parent
            .iter()
            .copied()
            .filter(|&pair| {
                let (l, b) = (
                    &self.lights[pair as usize / nb],
                    &self.boxes[pair as usize % nb],
                );
                let g = 2.0 * b.margin(m_points.max(l.magnitude));
                if l.directional {
                    let d = l.at;
                    let inf = DVec3::INFINITY;
                    let hull_lo = DVec3::select(d.cmplt(DVec3::ZERO), -inf, lo);
                    let hull_hi = DVec3::select(d.cmpgt(DVec3::ZERO), inf, hi);
                    b.overlaps(hull_lo, hull_hi, g) && b.meets_grown(c, d, f64::INFINITY, g + rho)
                } else {
                    b.overlaps(lo.min(l.at), hi.max(l.at), g)
                        && b.meets_grown(c, l.at - c, 1.0, g + rho)
                }
            })
            .collect()
    }

    /// The bits of light point `x` whose segments may meet a box of
    /// `pairs`: [`SweptBox::meets`] on each, as the test of a single point.
    fn point_bits(&self, x: Vec3, pairs: &[u32], out: &mut [u64]) {
        out.copy_from_slice(&self.always);
        let o = x.as_dvec3();
        let ox = o.abs().max_element();
        let nb = self.boxes.len();
        for &pair in pairs {
            let l = &self.lights[pair as usize / nb];
            let (w, bit) = (l.bit / 64, 1u64 << (l.bit % 64));
            if out[w] & bit != 0 {
                continue;
            }
            let b = &self.boxes[pair as usize % nb];
            let crosses = if l.directional {
                b.meets(o, l.at, f64::INFINITY, ox)
            } else {
                // `evaluate` traces nothing for a light at `x`.
                (l.key - x).length() != 0.0 && b.meets(o, l.at - o, 1.0, ox.max(l.magnitude))
            };
            if crosses {
                out[w] |= bit;
            }
        }
    }

    /// Fills `out` (`words` per point) with the crossing bits of `pts`, the
    /// points of one octree node `shift` bits of each coordinate wide,
    /// sorted by [`CarriedPoint::morton`]; `parent` are the pairs its parent
    /// left.
    fn visit(&self, pts: &[CarriedPoint], shift: u32, parent: &[u32], out: &mut [u64]) {
        let w = self.words;
        let pairs = self.node_pairs(pts, parent);
        if pairs.is_empty() {
            for o in out.chunks_exact_mut(w) {
                o.copy_from_slice(&self.always);
            }
            return;
        }
        if shift == 0 || pts.len() <= LEAF_POINTS {
            for (p, o) in pts.iter().zip(out.chunks_exact_mut(w)) {
                self.point_bits(p.x, &pairs, o);
            }
            return;
        }
        // The children: runs of points that agree on the coordinates' bits
        // above `shift - 1`.
        let s = 3 * (shift - 1);
        let mut jobs = Vec::with_capacity(8);
        let mut rest = out;
        let mut start = 0;
        while start < pts.len() {
            let key = pts[start].morton >> s;
            let end = start + pts[start..].partition_point(|p| p.morton >> s == key);
            let (mine, others) = std::mem::take(&mut rest).split_at_mut((end - start) * w);
            jobs.push((&pts[start..end], mine));
            rest = others;
            start = end;
        }
        if pts.len() >= PARALLEL_POINTS {
            jobs.into_par_iter()
                .for_each(|(p, o)| self.visit(p, shift - 1, &pairs, o));
        } else {
            for (p, o) in jobs {
                self.visit(p, shift - 1, &pairs, o);
            }
        }
    }
}

/// What [`LightMesh::next_frame`] works from: the next frame's light keys,
/// the bits of the lights that moved, and the test of the others' segments.
struct CarryPlan {
    keys: Vec<(Vec3, bool)>,
    moved: usize,
    moved_bits: Vec<u64>,
    test: SweptTest,
}

/// Whether two light keys ([`light_key`]) trace different segments: any bit
/// that differs (`-0.0` and `0.0` give rays of different slab inverses).
fn light_moved(a: (Vec3, bool), b: (Vec3, bool)) -> bool {
    a.1 != b.1 || a.0.to_array().map(f32::to_bits) != b.0.to_array().map(f32::to_bits)
}

impl LightMesh {
    /// The mesh for the next frame of an animation (the paper's "Dynamic
    /// scenes"): the same levels (lattices, at the same coordinates), holding
    /// every mask of this one, with the bits that may have changed retraced.
    /// `accel` is the NEXT frame's geometry.
    ///
    /// For each computed light point of this mesh, the bits to retrace are
    /// those of the lights that moved, and those of the other lights whose
    /// segment from the point can cross a box of `change.swept` (a
    /// conservative segment/box test, the box grown by [`SWEPT_MARGIN`];
    /// towards a directional light, the ray without end; see
    /// [`LightMesh::swept_bits`]). If more than [`RETRACE_MAX_SHARE`] of the
    /// lights' bits may have been crossed, the point is dropped: left empty,
    /// to be traced again lazily if a shading point needs it. Else it is
    /// kept, and those bits are retraced against `accel`, one segment each
    /// (in parallel).
    ///
    /// So camera, material, light colour and intensity changes keep every
    /// mask; a moving light retraces only its own bit; a moving object
    /// retraces only the bits whose segments it could have crossed. Every
    /// stored mask is then, bit for bit, what [`LightMesh::evaluate`] gives
    /// against `accel` (a bit left alone has a segment that no moved object
    /// came near, a retraced bit is traced by the same function as in
    /// `evaluate`): a frame rendered inside a sequence is the frame rendered
    /// on its own. That holds for accelerators where an object's occlusion
    /// of a segment does not depend on where the others are (as in
    /// [`crate::accel::SceneAccel`], whose top level only culls).
    ///
    /// The new mesh's lights are `change.lights`; its counters start with
    /// `computed` = the kept points and `segments` = the segments traced here
    /// ([`FrameReuse::segments`] plus [`FrameReuse::bits_retraced`]).
    /// Errors: a light count other than this mesh's, or a swept box with a NaN.
    pub fn next_frame<A: Accelerator + Sync>(
        &self,
        change: &FrameChange,
        accel: &A,
    ) -> Result<(LightMesh, FrameReuse), ValidationError> {
        let plan = self.carry_plan(change)?;
        let (points, crossing) = self.crossings(&plan.test);

        let mut levels: Vec<Level> = self.levels.iter().map(Level::empty_copy).collect();
        set_keys(&mut levels);
        let store = Store::new(
            change.lights.len(),
            self.store.value_words - self.store.mask_words,
        );
        for l in &mut levels {
            store.plant(&mut l.tree);
        }
        let next = LightMesh {
            levels,
            primary: self.primary,
            pyramids: self.pyramids.clone(),
            distances: self.distances,
            distance_lights: self.distance_lights.clone(),
            weights: self.weights,
            has_outer: self.has_outer,
            lights: plan.keys,
            store,
            computed: AtomicU64::new(0),
            segments: AtomicU64::new(0),
            distances_traced: AtomicU64::new(0),
        };
        // A point's crossing bits are a mask's words; its value, the mask and
        // its distances.
        let (words, value_words) = (self.store.mask_words, self.store.value_words);
        let limit = (RETRACE_MAX_SHARE as f64 * self.lights.len() as f64) as u32;
        let moved_bits = &plan.moved_bits;
        let keys = &next.lights;
        // The points brick by brick (in octree order, a brick's points are
        // contiguous: they agree on all but the lowest `BRICK_BITS` bits of
        // each coordinate).
        let mut bricks = Vec::new();
        let mut start = 0;
        while start < points.len() {
            let brick_of = |p: &CarriedPoint| (p.level, p.morton >> (3 * BRICK_BITS));
            let key = brick_of(&points[start]);
            let end = start + points[start..].partition_point(|p| brick_of(p) == key);
            bricks.push(start..end);
            start = end;
        }
        let (kept, masks_retraced, bits_retraced) = bricks
            .par_iter()
            .map_init(
                || vec![0u64; value_words],
                |mask, r| {
                    let pts = &points[r.clone()];
                    let cross = &crossing[r.start * words..r.end * words];
                    let level = &next.levels[pts[0].level as usize];
                    // Allocated for the first point kept.
                    let mut brick = None;
                    let mut counts = (0u64, 0u64, 0u64);
                    for (p, cross) in pts.iter().zip(cross.chunks_exact(words)) {
                        let n: u32 = cross.iter().map(|w| w.count_ones()).sum();
                        if n > limit {
                            continue;
                        }
                        for (w, v) in mask.iter_mut().zip(self.store.mask(p.id)) {
                            *w = v.load(Ordering::Relaxed);
                        }
                        // Retrace the moved lights' bits and the crossed ones.
                        with_hints(keys.len(), |hints| {
                            for (wi, (&m, &c)) in moved_bits.iter().zip(cross).enumerate() {
                                let mut todo = m | c;
                                while todo != 0 {
                                    let b = todo.trailing_zeros() as usize;
                                    todo &= todo - 1;
                                    let i = wi * 64 + b;
                                    next.trace_bit(mask, i, keys[i], p.x, accel, &mut hints[i]);
                                }
                            }
                        });
                        // Store it as a lazy lookup would: each distinct
                        // mask once in the brick's palette.
                        let brick =
                            *brick.get_or_insert_with(|| next.store.brick(&level.tree, p.c));
                        let j = cell_index(p.c);
                        let value = next.store.put(brick, j, mask);
                        let stored = next.store.cell(brick, j).fill(value);
                        assert!(stored, "light point {:?} stored twice", p.c);
                        counts.0 += 1;
                        counts.1 += (n > 0) as u64;
                        counts.2 += n as u64;
                    }
                    counts
                },
            )
            .reduce(|| (0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
        next.computed.store(kept, Ordering::Relaxed);
        let segments = kept * plan.moved as u64;
        next.segments
            .store(segments + bits_retraced, Ordering::Relaxed);
        let reuse = FrameReuse {
            kept,
            invalidated: points.len() as u64 - kept,
            lights_moved: plan.moved as u32,
            segments,
            masks_retraced,
            bits_retraced,
        };
        Ok((next, reuse))
    }

    /// For each computed light point, the bits that [`LightMesh::next_frame`]
    /// would retrace for the moved objects of `change`: those of the lights
    /// that did not move whose segment from the point can meet a swept box
    /// grown by [`SWEPT_MARGIN`] (the moved lights' bits are retraced anyway,
    /// and are not among them). In no particular order; for tests and tools.
    /// Errors as [`LightMesh::next_frame`]'s.
    pub fn swept_bits(&self, change: &FrameChange) -> Result<Vec<SweptPoint>, ValidationError> {
        let plan = self.carry_plan(change)?;
        let (points, crossing) = self.crossings(&plan.test);
        let w = self.store.mask_words;
        Ok(points
            .iter()
            .zip(crossing.chunks_exact(w))
            .map(|(p, c)| SweptPoint {
                level: p.level as usize,
                cell: p.c,
                bits: c.to_vec(),
            })
            .collect())
    }

    /// Checks `change` against this mesh and sorts its lights into moved and
    /// still ones.
    fn carry_plan(&self, change: &FrameChange) -> Result<CarryPlan, ValidationError> {
        if change.lights.len() != self.lights.len() {
            return Err(err(
                "lights",
                format!(
                    "the next frame has {} lights, the light mesh {}: a mesh carries over only \
                     while the lights keep their number and order",
                    change.lights.len(),
                    self.lights.len()
                ),
            ));
        }
        let mut boxes = Vec::new();
        for (i, b) in change.swept.iter().enumerate() {
            boxes.extend(SweptBox::new(b, i)?);
        }
        let keys: Vec<(Vec3, bool)> = change.lights.iter().map(light_key).collect();
        let words = self.store.mask_words;
        // The lights that moved (their bits are retraced) and those that did
        // not (their segments are tested against the swept boxes).
        let mut moved = 0;
        let mut moved_bits = vec![0u64; words];
        let mut always = vec![0u64; words];
        let mut lights = Vec::new();
        for (i, (&old, &new)) in self.lights.iter().zip(&keys).enumerate() {
            if light_moved(old, new) {
                moved += 1;
                moved_bits[i / 64] |= 1 << (i % 64);
            } else if !new.0.is_finite() {
                always[i / 64] |= 1 << (i % 64);
            } else {
                let at = new.0.as_dvec3();
                lights.push(StillLight {
                    bit: i,
                    key: new.0,
                    at,
                    directional: new.1,
                    magnitude: if new.1 { 0.0 } else { at.abs().max_element() },
                });
            }
        }
        assert!(
            (lights.len() as u64) * (boxes.len() as u64) < u32::MAX as u64,
            "too many (light, box) pairs"
        );
        Ok(CarryPlan {
            keys,
            moved,
            moved_bits,
            test: SweptTest {
                boxes,
                lights,
                always,
                words,
            },
        })
    }

    /// The computed light points, sorted by level and octree order, and the
    /// bits of each ([`LightMesh::words`] per point) whose segments may
    /// cross a box of `test`.
    fn crossings(&self, test: &SweptTest) -> (Vec<CarriedPoint>, Vec<u64>) {
        let mut points: Vec<CarriedPoint> = self
            .computed_points()
            .into_iter()
            .map(|(li, c, id)| CarriedPoint {
                level: li as u32,
                morton: morton(c),
                c,
                id,
                x: self.levels[li].point(c),
            })
            .collect();
        points.par_sort_unstable_by_key(|p| (p.level, p.morton));
        let w = test.words;
        let mut crossing = vec![0u64; points.len() * w];
        if test.boxes.is_empty() {
            return (points, crossing);
        }
        let all: Vec<u32> = (0..(test.lights.len() * test.boxes.len()) as u32).collect();
        let (mut start, mut rest) = (0, &mut crossing[..]);
        while start < points.len() {
            let li = points[start].level;
            let end = start + points[start..].partition_point(|p| p.level == li);
            let (mine, others) = std::mem::take(&mut rest).split_at_mut((end - start) * w);
            let dims = self.levels[li as usize].dims;
            let top = *dims.iter().max().expect("three axes");
            let shift = u32::BITS - (top.max(1) - 1).leading_zeros();
            test.visit(&points[start..end], shift, &all, mine);
            rest = others;
            start = end;
        }
        (points, crossing)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Steps 1-2 over a neighbourhood give the same flags and count 4 lanes
    /// at a time, 8 at a time (where the CPU has AVX2) and one by one, with
    /// points on the sphere and on the plane (where rounding decides).
    #[test]
    fn flag_points_agrees_on_every_path() {
        let mut rng = crate::rng::SplitMix64::new(5);
        for case in 0..500 {
            let n: usize = 1 + case % 90;
            let p = Vec3::new(rng.f32(), rng.f32(), rng.f32()) * 100.0;
            let n_geom = Vec3::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5).normalize();
            let r = 0.1 + rng.f32();
            let pts: Vec<Vec3> = (0..n)
                .map(|i| {
                    let d = Vec3::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5);
                    match i % 3 {
                        0 => p + d.normalize() * r,
                        1 => p + (d - n_geom * n_geom.dot(d)) * 2.0 * r,
                        _ => p + d * 3.0 * r,
                    }
                })
                .collect();
            let padded = n.next_multiple_of(FLAG_LANES);
            let coord = |a: usize| -> Vec<f32> {
                let mut v: Vec<f32> = pts.iter().map(|x| x[a]).collect();
                v.resize(padded, f32::NAN);
                v
            };
            let (xs, ys, zs) = (coord(0), coord(1), coord(2));
            let r2 = r * r;
            let mut want = vec![0u64; padded.div_ceil(64)];
            let mut want_n1 = 0;
            for (j, x) in pts.iter().enumerate() {
                let d = *x - p;
                let inside = d.length_squared() < r2;
                want_n1 += inside as u32;
                want[j / 64] |= ((inside && n_geom.dot(d) >= 0.0) as u64) << (j % 64);
            }
            let mut got = vec![0u64; want.len()];
            let n1 = flag_points::<crate::simd::F32x4>(&xs, &ys, &zs, p, n_geom, r2, &mut got);
            assert_eq!((n1, &got), (want_n1, &want), "case {case}, 4 lanes");
            #[cfg(target_arch = "x86_64")]
            if crate::simd::has_avx2() {
                let mut got = vec![0u64; want.len()];
                // SAFETY: the CPU supports AVX2, checked just above.
                let n1 = unsafe { flag_points_avx2(&xs, &ys, &zs, p, n_geom, r2, &mut got) };
                assert_eq!((n1, &got), (want_n1, &want), "case {case}, 8 lanes");
            }
        }
    }

    #[test]
    fn swept_boxes_meet_segments_within_their_margin() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let sb = SweptBox::new(&b, 0).unwrap().unwrap();
        let g = sb.margin(2.0);
        let d = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
        // Through the box, along an axis (zero components) and diagonally.
        assert!(sb.meets(d(-1.0, 0.5, 0.5), d(3.0, 0.0, 0.0), 1.0, 2.0));
        assert!(sb.meets(d(-1.0, -1.0, -1.0), d(3.0, 3.0, 3.0), 1.0, 2.0));
        // Starting or ending inside.
        assert!(sb.meets(d(0.5, 0.5, 0.5), d(9.0, 0.0, 0.0), 1.0, 2.0));
        assert!(sb.meets(d(-2.0, 0.5, 0.5), d(2.5, 0.0, 0.0), 1.0, 2.0));
        // Stopping short: within the margin it meets, beyond it does not.
        let short = |gap: f64| sb.meets(d(-2.0, 0.5, 0.5), d(2.0 - gap, 0.0, 0.0), 1.0, 2.0);
        assert!(short(0.5 * g));
        assert!(!short(2.0 * g));
        // Passing beside the box, within and beyond the margin, along an axis.
        assert!(sb.meets(d(-1.0, 1.0 + 0.5 * g, 0.5), d(3.0, 0.0, 0.0), 1.0, 2.0));
        assert!(!sb.meets(d(-1.0, 1.0 + 2.0 * g, 0.5), d(3.0, 0.0, 0.0), 1.0, 2.0));
        // Rays without end: towards the box, and away from it.
        assert!(sb.meets(d(-5.0, 0.5, 0.5), d(1.0, 0.01, 0.0), f64::INFINITY, 5.0));
        assert!(!sb.meets(d(-5.0, 0.5, 0.5), d(-1.0, 0.0, 0.0), f64::INFINITY, 5.0));
        // Degenerate directions may meet anything.
        assert!(sb.meets(d(-5.0, 0.5, 0.5), DVec3::ZERO, f64::INFINITY, 5.0));
        assert!(sb.meets(d(-5.0, 0.5, 0.5), d(f64::NAN, 0.0, 0.0), 1.0, 5.0));
        // Overlaps of hulls, and boxes that are empty or infinite.
        assert!(sb.overlaps(d(1.0 + 0.5 * g, 0.0, 0.0), d(3.0, 1.0, 1.0), g));
        assert!(!sb.overlaps(d(1.0 + 2.0 * g, 0.0, 0.0), d(3.0, 1.0, 1.0), g));
        assert!(SweptBox::new(&Aabb::EMPTY, 0).unwrap().is_none());
        let all = Aabb::new(Vec3::NEG_INFINITY, Vec3::INFINITY);
        let all = SweptBox::new(&all, 0).unwrap().unwrap();
        assert!(all.meets(d(1e9, 0.0, 0.0), d(1.0, 0.0, 0.0), 1.0, 1e9));
    }

    #[test]
    fn gather_near_selects_what_gather_selects() {
        let settings = LightMeshSettings {
            step: Some(0.1),
            k: Some(2.3),
            regions: vec![MeshRegion {
                name: "fine".into(),
                bounds: Aabb::new(Vec3::ZERO, Vec3::splat(0.5)),
                step: Some(0.03),
                k: None,
                penumbra: None,
            }],
            ..Default::default()
        };
        let mesh = LightMesh::new(&settings, Aabb::new(Vec3::splat(-1.0), Vec3::ONE), &[]).unwrap();
        let mut rng = crate::rng::SplitMix64::new(7);
        let mut nb = Neighbourhood::default();
        let mut p = Vec3::ZERO;
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let mut refills = 0;
        for step in 0..20_000 {
            // A walk of small steps with a jump now and then, as along a row
            // of pixels and across silhouettes.
            let r = Vec3::new(rng.f32(), rng.f32(), rng.f32()) * 2.0 - 1.0;
            p = if step % 97 == 0 {
                r
            } else {
                (p + r * 0.01).clamp(Vec3::splat(-1.0), Vec3::ONE)
            };
            let n = (Vec3::new(rng.f32(), rng.f32(), rng.f32()) - 0.5).normalize();
            let level = mesh.level_at(p).unwrap();
            a.clear();
            b.clear();
            let before = nb.center;
            let n1 = mesh.gather(level, p, n, &mut a);
            let n2 = mesh.gather_near(&mut nb, level, p, n, &mut b);
            refills += (nb.center != before) as u32;
            assert_eq!(n1, n2, "step-1 counts at {p}");
            let cells = |v: &[Candidate]| v.iter().map(|c| (c.cell, c.x)).collect::<Vec<_>>();
            assert_eq!(cells(&a), cells(&b), "candidates at {p}");
            for c in &b {
                assert_eq!(nb.cells[c.slot as usize], c.cell);
            }
        }
        assert!(
            refills < 10_000,
            "the neighbourhood was never reused ({refills} refills)"
        );
    }

    /// A "scene" whose occlusion is a fixed function of the segment, varied
    /// enough that most light points get masks of their own (bricks' palettes
    /// then fill all their tiers).
    struct HalfSpace;

    impl Accelerator for HalfSpace {
        /// Where an occluded segment is blocked (for the adaptive mesh's
        /// distances): a share of it that the segment decides.
        fn intersect(&self, ray: &Ray, t_max: f32) -> Option<crate::accel::Hit> {
            self.occluded(ray, t_max).then(|| crate::accel::Hit {
                t: t_max * (0.1 + 0.8 * (ray.o.x * 17.0).sin().abs()),
                instance: 0,
                prim: 0,
                b1: 0.0,
                b2: 0.0,
            })
        }
        fn occluded(&self, ray: &Ray, _: f32) -> bool {
            ((ray.o.x * 371.0 + ray.o.y * 113.0 + ray.o.z * 57.0) + ray.d.z * 31.0).sin() > 0.0
        }
        fn placement(&self, _: u32) -> crate::accel::Placement {
            unreachable!()
        }
    }

    #[test]
    fn every_mask_is_traced_once_under_contention() {
        let lights: Vec<Light> = (0..70)
            .map(|i| Light {
                kind: LightKind::Point,
                range: None,
                radius: None,
                position: Vec3::new((i as f32).sin() * 3.0, 2.0, (i as f32).cos() * 3.0),
                color: Vec3::ONE,
                intensity: 1.0,
            })
            .collect();
        let settings = LightMeshSettings {
            step: Some(0.05),
            ..Default::default()
        };
        let mesh =
            LightMesh::new(&settings, Aabb::new(Vec3::splat(-1.0), Vec3::ONE), &lights).unwrap();
        let level = &mesh.levels()[0];
        // 8 threads ask for the same 4000 cells, each in its own order.
        let cells: Vec<[u32; 3]> = (0..4000u32)
            .map(|i| [i % 20, (i / 20) % 10, i / 200])
            .collect();
        let seen: Vec<Vec<(usize, u32)>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..8u64)
                .map(|t| {
                    let (mesh, cells) = (&mesh, &cells);
                    s.spawn(move || {
                        let mut order: Vec<usize> = (0..cells.len()).collect();
                        let mut rng = crate::rng::SplitMix64::new(t);
                        for i in (1..order.len()).rev() {
                            order.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
                        }
                        order
                            .into_iter()
                            .map(|j| (j, mesh.mask_id(level, cells[j], &HalfSpace)))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let c = mesh.counters();
        assert_eq!(c.computed, cells.len() as u64, "each mask traced once");
        assert_eq!(c.segments, cells.len() as u64 * lights.len() as u64);
        assert!(c.stored_masks > 1, "{c:?}");
        assert!(
            mesh.store.counts().blocks > 0,
            "no palette outgrew its inline slots: {c:?}"
        );
        for per_thread in &seen {
            for &(j, id) in per_thread {
                let want = mesh.evaluate(level.point(cells[j]), &HalfSpace);
                let got: Vec<u64> = mesh.mask(id).collect();
                assert_eq!(got, want, "cell {:?}", cells[j]);
            }
        }
        let mut listed = mesh.computed_points();
        listed.sort();
        assert_eq!(listed.len(), cells.len());
    }

    /// Panics on its first occlusion query, after a pause (so that another
    /// thread is waiting for the same light point by then); sees every
    /// light after that.
    struct PanicsOnce(std::sync::atomic::AtomicBool);

    impl Accelerator for PanicsOnce {
        fn intersect(&self, _: &Ray, _: f32) -> Option<crate::accel::Hit> {
            unreachable!("masks only trace occlusion")
        }
        fn occluded(&self, _: &Ray, _: f32) -> bool {
            if !self.0.swap(true, Ordering::SeqCst) {
                std::thread::sleep(std::time::Duration::from_millis(300));
                panic!("tracing failed (on purpose)");
            }
            false
        }
        fn placement(&self, _: u32) -> crate::accel::Placement {
            unreachable!()
        }
    }

    /// A thread waiting for a mask that another thread is tracing takes the
    /// light point over when that thread panics, instead of waiting forever.
    #[test]
    fn a_waiter_traces_a_mask_whose_tracer_panicked() {
        use std::sync::Arc;
        let lights = vec![Light {
            kind: LightKind::Point,
            range: None,
            radius: None,
            position: Vec3::new(0.0, 5.0, 0.0),
            color: Vec3::ONE,
            intensity: 1.0,
        }];
        let settings = LightMeshSettings {
            step: Some(0.1),
            ..Default::default()
        };
        let mesh = Arc::new(
            LightMesh::new(&settings, Aabb::new(Vec3::splat(-1.0), Vec3::ONE), &lights).unwrap(),
        );
        let accel = Arc::new(PanicsOnce(Default::default()));
        let (send, receive) = std::sync::mpsc::channel();
        for _ in 0..2 {
            let (mesh, accel, send) = (mesh.clone(), accel.clone(), send.clone());
            // Not scoped: a thread that never returns must not hang the test.
            std::thread::spawn(move || {
                let level = &mesh.levels()[0];
                let got = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    let id = mesh.mask_id(level, [3, 4, 5], &*accel);
                    mesh.mask(id).collect::<Vec<u64>>()
                }));
                send.send(got.ok()).unwrap();
            });
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        let timeout = std::time::Duration::from_secs(20);
        let mut answers: Vec<Option<Vec<u64>>> = (0..2)
            .map(|_| {
                receive
                    .recv_timeout(timeout)
                    .expect("a lookup never returned")
            })
            .collect();
        answers.sort();
        assert_eq!(answers, [None, Some(vec![1])], "one panicked, one traced");
        assert_eq!(mesh.counters().computed, 1);
    }

    /// Steps 1-2 by brute force over a cube of cells: the reference for
    /// `gather` where rounding is largest (far from the origin, many cells in).
    #[test]
    fn gather_keeps_every_point_far_from_the_origin() {
        let base = Vec3::new(3.0e4, -2.0e4, 1.0e4);
        let settings = LightMeshSettings {
            step: Some(0.013),
            k: Some(2.7),
            ..Default::default()
        };
        let mesh =
            LightMesh::new(&settings, Aabb::new(base, base + Vec3::splat(300.0)), &[]).unwrap();
        let level = &mesh.levels()[0];
        let mut rng = crate::rng::SplitMix64::new(11);
        let mut nb = Neighbourhood::default();
        let (mut got, mut near) = (Vec::new(), Vec::new());
        for _ in 0..300 {
            let p = base + Vec3::new(rng.f32(), rng.f32(), rng.f32()) * 300.0;
            let n = (Vec3::new(rng.f32(), rng.f32(), rng.f32()) - 0.5).normalize();
            got.clear();
            near.clear();
            let n1 = mesh.gather(level, p, n, &mut got);
            mesh.gather_near(&mut nb, level, p, n, &mut near);
            let r2 = level.params.radius * level.params.radius;
            let u = ((p - level.origin) * level.inv_step).floor();
            let (mut want, mut want_n1) = (Vec::new(), 0);
            for dz in -5..=5 {
                for dy in -5..=5 {
                    for dx in -5..=5 {
                        let c = [
                            (u.x as i64 + dx) as u32,
                            (u.y as i64 + dy) as u32,
                            (u.z as i64 + dz) as u32,
                        ];
                        let d = level.point(c) - p;
                        if d.length_squared() < r2 {
                            want_n1 += 1;
                            if n.dot(d) >= 0.0 {
                                want.push(c);
                            }
                        }
                    }
                }
            }
            assert_eq!(n1, want_n1, "step-1 count at {p}");
            let cells = |v: &[Candidate]| v.iter().map(|c| c.cell).collect::<Vec<_>>();
            assert_eq!(cells(&got), want, "gather at {p}");
            assert_eq!(cells(&near), want, "gather_near at {p}");
        }
    }
}
