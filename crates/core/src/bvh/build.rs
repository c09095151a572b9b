//! Binned SAH construction of a binary BVH, built in parallel with rayon, and
//! its collapse into the 8-wide layout that traversal uses.

use glam::Vec3;

use crate::geometry::Aabb;

/// Number of SAH bins per axis.
const BINS: usize = 32;
/// Subtrees with fewer primitives than this are built on the calling thread.
const PARALLEL_THRESHOLD: usize = 4096;
/// Largest leaf of a triangle BVH: one primitive block (8 triangles, one AVX test).
pub const MAX_LEAF: usize = 8;

/// How primitives cost in a leaf, which sets the largest leaf and the SAH's leaf cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LeafKind {
    /// Up to [`MAX_LEAF`] primitives tested together in one block.
    Blocks,
    /// One primitive per leaf, each a whole traversal of its own (instances
    /// under the top level): leaves of one let the top level visit instances
    /// front to back.
    Single,
}

impl LeafKind {
    fn max_leaf(self) -> usize {
        match self {
            LeafKind::Blocks => MAX_LEAF,
            LeafKind::Single => 1,
        }
    }
}
/// Past this depth the SAH is abandoned for median splits, which bounds the
/// depth of any tree (and so the traversal stack) whatever the input.
pub const MAX_SAH_DEPTH: u32 = 64;
/// Relative cost of a node visit against one primitive block test.
const COST_TRAVERSAL: f32 = 1.0;
const COST_LEAF_BLOCK: f32 = 1.2;

/// A node of the intermediate binary tree.
pub enum Node2 {
    Leaf {
        bounds: Aabb,
        /// Range into the reordered primitive index array.
        first: u32,
        count: u32,
    },
    Inner {
        bounds: Aabb,
        children: Box<[Node2; 2]>,
    },
}

impl Node2 {
    pub fn bounds(&self) -> Aabb {
        match self {
            Node2::Leaf { bounds, .. } | Node2::Inner { bounds, .. } => *bounds,
        }
    }
}

#[derive(Clone, Copy)]
struct Ref {
    bounds: Aabb,
    centroid: Vec3,
    index: u32,
}

/// Builds a binary BVH over the given primitive bounds. Returns the tree and the
/// primitive order its leaves index into. Primitives with empty or non-finite
/// bounds are left out (they can never be hit).
pub fn build_binary(prim_bounds: &[Aabb], kind: LeafKind) -> (Option<Node2>, Vec<u32>) {
    let mut refs: Vec<Ref> = prim_bounds
        .iter()
        .enumerate()
        .filter(|(_, b)| !b.is_empty() && b.min.is_finite() && b.max.is_finite())
        .map(|(i, b)| Ref {
            bounds: *b,
            centroid: b.center(),
            index: i as u32,
        })
        .collect();
    if refs.is_empty() {
        return (None, Vec::new());
    }
    let root = build_node(&mut refs, 0, 0, kind.max_leaf());
    let order = refs.iter().map(|r| r.index).collect();
    (Some(root), order)
}

fn bounds_of(refs: &[Ref]) -> (Aabb, Aabb) {
    refs.iter().fold((Aabb::EMPTY, Aabb::EMPTY), |(b, c), r| {
        (b.union(r.bounds), c.grow(r.centroid))
    })
}

struct Split {
    axis: usize,
    /// Bins `< bin` go left.
    bin: usize,
    cost: f32,
}

fn find_split(refs: &[Ref], centroid_bounds: &Aabb, max_leaf: usize) -> Option<Split> {
    let extent = centroid_bounds.extent();
    let mut best: Option<Split> = None;
    for axis in 0..3 {
        if extent[axis] <= 0.0 {
            continue;
        }
        let scale = BINS as f32 / extent[axis];
        let lo = centroid_bounds.min[axis];
        let mut counts = [0u32; BINS];
        let mut boxes = [Aabb::EMPTY; BINS];
        for r in refs {
            let b = (((r.centroid[axis] - lo) * scale) as usize).min(BINS - 1);
            counts[b] += 1;
            boxes[b] = boxes[b].union(r.bounds);
        }
        // Sweep from the right, then from the left.
        let mut right_area = [0.0f32; BINS];
        let mut right_count = [0u32; BINS];
        let (mut acc, mut n) = (Aabb::EMPTY, 0u32);
        for b in (1..BINS).rev() {
            acc = acc.union(boxes[b]);
            n += counts[b];
            right_area[b] = acc.half_area();
            right_count[b] = n;
        }
        let (mut acc, mut n) = (Aabb::EMPTY, 0u32);
        for b in 1..BINS {
            acc = acc.union(boxes[b - 1]);
            n += counts[b - 1];
            if n == 0 || right_count[b] == 0 {
                continue;
            }
            let cost = acc.half_area() * blocks(n, max_leaf)
                + right_area[b] * blocks(right_count[b], max_leaf);
            if best.as_ref().is_none_or(|s| cost < s.cost) {
                best = Some(Split { axis, bin: b, cost });
            }
        }
    }
    best
}

/// Leaf cost counts blocks, since up to `max_leaf` primitives cost one test.
fn blocks(n: u32, max_leaf: usize) -> f32 {
    n.div_ceil(max_leaf as u32) as f32
}

fn build_node(refs: &mut [Ref], first: u32, depth: u32, max_leaf: usize) -> Node2 {
    let (bounds, centroid_bounds) = bounds_of(refs);
    let n = refs.len();
    let make_leaf = || Node2::Leaf {
        bounds,
        first,
        count: n as u32,
    };

    let split = if depth < MAX_SAH_DEPTH {
        find_split(refs, &centroid_bounds, max_leaf)
    } else {
        None
    };
    let mid = match split {
        Some(s) => {
            let area = bounds.half_area().max(f32::MIN_POSITIVE);
            let split_cost = COST_TRAVERSAL + COST_LEAF_BLOCK * s.cost / area;
            let leaf_cost = COST_LEAF_BLOCK * blocks(n as u32, max_leaf);
            if n <= max_leaf && leaf_cost <= split_cost {
                return make_leaf();
            }
            let axis = s.axis;
            let lo = centroid_bounds.min[axis];
            let scale = BINS as f32 / centroid_bounds.extent()[axis];
            partition(refs, |r| {
                ((((r.centroid[axis] - lo) * scale) as usize).min(BINS - 1)) < s.bin
            })
        }
        None => {
            if n <= max_leaf {
                return make_leaf();
            }
            // All centroids coincide (or the depth cap was reached): split by
            // the median along the longest axis of the centroids.
            let axis = centroid_bounds.extent().max_position();
            let mid = n / 2;
            refs.select_nth_unstable_by(mid, |a, b| a.centroid[axis].total_cmp(&b.centroid[axis]));
            mid
        }
    };
    let (left, right) = refs.split_at_mut(mid);
    let right_first = first + mid as u32;
    let children = if n >= PARALLEL_THRESHOLD {
        let (l, r) = rayon::join(
            || build_node(left, first, depth + 1, max_leaf),
            || build_node(right, right_first, depth + 1, max_leaf),
        );
        [l, r]
    } else {
        [
            build_node(left, first, depth + 1, max_leaf),
            build_node(right, right_first, depth + 1, max_leaf),
        ]
    };
    Node2::Inner {
        bounds,
        children: Box::new(children),
    }
}

/// In-place partition; returns the number of elements for which `pred` holds,
/// which end up first.
fn partition(refs: &mut [Ref], pred: impl Fn(&Ref) -> bool) -> usize {
    let mut i = 0;
    let mut j = refs.len();
    while i < j {
        if pred(&refs[i]) {
            i += 1;
        } else {
            j -= 1;
            refs.swap(i, j);
        }
    }
    i
}

/// Up to `width` subtrees that become the children of one wide node: the two
/// children of `node`, then repeatedly the inner child of largest area opened
/// up into its own two children (the usual greedy BVH2 -> BVH-n collapse).
pub fn wide_children(node: &Node2, width: usize) -> Vec<&Node2> {
    let mut out: Vec<&Node2> = match node {
        Node2::Inner { children, .. } => vec![&children[0], &children[1]],
        Node2::Leaf { .. } => return vec![node],
    };
    while out.len() < width {
        let best = out
            .iter()
            .enumerate()
            .filter(|(_, n)| matches!(n, Node2::Inner { .. }))
            .max_by(|a, b| {
                a.1.bounds()
                    .half_area()
                    .total_cmp(&b.1.bounds().half_area())
            })
            .map(|(i, _)| i);
        let Some(i) = best else { break };
        let Node2::Inner { children, .. } = out[i] else {
            unreachable!()
        };
        out[i] = &children[0];
        out.insert(i + 1, &children[1]);
    }
    out
}
