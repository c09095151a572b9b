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

/// The SAH-optimal collapse of a binary tree into `WIDTH`-wide nodes (after
/// Ylitie, Karras and Laine, "Efficient Incoherent Ray Traversal on GPUs
/// Through Compressed Wide BVHs", HPG 2017). Bottom-up, every binary node
/// gets the least SAH cost of standing in for its subtree with at most `j`
/// child slots of the node above it, `j = 1..=WIDTH`: one slot holds the
/// subtree itself (a leaf, or a wide node of its own), more slots split it
/// between its two children. The wide nodes are then read off from the root.
/// The greedy collapse it replaced (open the largest child until the node is
/// full) left many small subtrees in half-empty nodes: on random triangles
/// occlusion visited 19.3 nodes per ray with it and 16.6 with this.
pub struct Collapse<'a> {
    node: &'a Node2,
    /// `best[j]`: least cost of this subtree in at most `j` slots (`best[0]` unused).
    best: [f32; W + 1],
    /// `split[j]`: the slots that `best[j]` gives the left child; 0 when the
    /// subtree takes one slot itself.
    split: [u8; W + 1],
    /// The left child's slots when this subtree is a wide node of its own.
    own: u8,
    kids: Option<Box<[Collapse<'a>; 2]>>,
}

const W: usize = super::WIDTH;
/// Binary levels of [`Collapse::plan`] that fork (up to 64 tasks).
const PARALLEL_PLAN_DEPTH: u32 = 6;

impl<'a> Collapse<'a> {
    /// Plans the collapse of the tree below `node`; the first levels split
    /// the work between threads.
    pub fn plan(node: &'a Node2) -> Self {
        Self::plan_at(node, 0)
    }

    fn plan_at(node: &'a Node2, depth: u32) -> Self {
        let area = node.bounds().half_area();
        let Node2::Inner { children, .. } = node else {
            let cost = COST_LEAF_BLOCK * area;
            return Self {
                node,
                best: [cost; W + 1],
                split: [0; W + 1],
                own: 0,
                kids: None,
            };
        };
        let [left, right] = &**children;
        let (l, r) = if depth < PARALLEL_PLAN_DEPTH {
            rayon::join(
                || Self::plan_at(left, depth + 1),
                || Self::plan_at(right, depth + 1),
            )
        } else {
            (
                Self::plan_at(left, depth + 1),
                Self::plan_at(right, depth + 1),
            )
        };
        // As a wide node: the traversal cost plus the best share of all W slots.
        let (mut inner, mut own) = (f32::INFINITY, 1);
        for k in 1..W {
            let c = l.best[k] + r.best[W - k];
            if c < inner {
                (inner, own) = (c, k);
            }
        }
        let whole = COST_TRAVERSAL * area + inner;
        let mut best = [whole; W + 1];
        let mut split = [0u8; W + 1];
        for j in 2..=W {
            for k in 1..j {
                let c = l.best[k] + r.best[j - k];
                // Ties go to the split: fuller nodes for the same cost.
                if c <= best[j] {
                    best[j] = c;
                    split[j] = k as u8;
                }
            }
        }
        Self {
            node,
            best,
            split,
            own: own as u8,
            kids: Some(Box::new([l, r])),
        }
    }

    /// The binary subtree this entry stands for.
    pub fn node(&self) -> &'a Node2 {
        self.node
    }

    /// The children of the wide node that this subtree becomes (just itself
    /// for a lone leaf at the root): between 2 and `WIDTH` of them otherwise.
    pub fn wide_children(&self) -> Vec<&Self> {
        let mut out = Vec::with_capacity(W);
        match &self.kids {
            None => out.push(self),
            Some(k) => {
                k[0].expand(self.own as usize, &mut out);
                k[1].expand(W - self.own as usize, &mut out);
            }
        }
        out
    }

    fn expand<'b>(&'b self, slots: usize, out: &mut Vec<&'b Self>) {
        match &self.kids {
            Some(k) if self.split[slots] != 0 => {
                let s = self.split[slots] as usize;
                k[0].expand(s, out);
                k[1].expand(slots - s, out);
            }
            _ => out.push(self),
        }
    }
}
