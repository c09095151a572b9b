//! The paper's "Dynamic scenes": a filled mesh carried to the next frame of an
//! animation, keeping every mask and retracing only the bits that moved
//! lights and moved objects may have changed ([`LightMesh::next_frame`]).

use std::sync::atomic::{AtomicU64, Ordering};

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::accel::Accelerator;
use crate::error::ValidationError;
use crate::geometry::Aabb;
use crate::scene::Light;

use super::lattice::{Level, cell_index, set_keys};
use super::masks::{light_key, with_hints};
use super::storage::Store;
use super::{BRICK_BITS, LightMesh};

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
/// (`crates/core/tests/it/dynamic/swept.rs`): at most 6 ulps of the magnitude for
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
            return Err(ValidationError::new(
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
            return Err(ValidationError::new(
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
}
