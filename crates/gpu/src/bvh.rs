//! The scene's two-level acceleration structure as the GPU traversal
//! (`shaders/trace.wgsl`) reads it: the CPU's own trees
//! ([`lightmesh_core::accel::SceneAccel`]), copied node for node. Every
//! distinct mesh tree once and the top level in one node array, the meshes'
//! triangle blocks in another, a record per instance that says where its
//! mesh's tree starts, and the top level's leaf items. So the GPU meets the
//! same boxes and triangles in the same order as the CPU, and a frame that
//! moves objects only rebuilds the top level (as the CPU does).

use std::collections::HashMap;
use std::sync::Arc;

use lightmesh_core::accel::{Blas, MeshBvh, SceneAccel, TriBlock};
use lightmesh_core::bvh::{Bvh, LEAF_BIT, Node, WIDTH};

use crate::GpuError;
use crate::layout;

/// Entries of the traversal stack of a mesh's tree in `shaders/trace.wgsl`
/// (`MESH_STACK`).
pub const MESH_STACK: u32 = 64;

/// Entries of the top level's traversal stack (`TOP_STACK`).
pub const TOP_STACK: u32 = 96;

/// Deepest tree (levels of 8-wide nodes, the root's included) whose
/// traversal fits a stack of `stack` entries: each level down adds at most
/// `WIDTH - 1` entries, and the last pushes `WIDTH`.
pub const fn max_depth(stack: u32) -> u32 {
    (stack - 1) / (WIDTH as u32 - 1)
}

/// What the traversal's buffers hold.
#[derive(Clone, Debug, Default)]
pub struct BvhUpload {
    pub nodes: Vec<layout::BvhNode>,
    pub blocks: Vec<layout::TriBlock>,
    pub instances: Vec<layout::BvhInstance>,
    pub top_items: Vec<[u32; 2]>,
    pub info: layout::BvhInfo,
    /// The deepest tree (a mesh's or the top level), in levels of nodes.
    pub depth: u32,
    /// The meshes' nodes (`nodes[..mesh_nodes]`): the top level's follow.
    pub mesh_nodes: u32,
}

/// The top level's records, from node `mesh_nodes` of the node array on:
/// all that a frame which moves objects writes again.
#[derive(Clone, Debug, Default)]
pub struct TopUpload {
    pub nodes: Vec<layout::BvhNode>,
    pub items: Vec<[u32; 2]>,
    pub info: layout::BvhInfo,
    /// Levels of the top level's tree.
    pub depth: u32,
}

impl TopUpload {
    /// The top level of `accel`, its nodes placed from node `base` on.
    pub fn new(accel: &SceneAccel, base: u32) -> Result<Self, GpuError> {
        let (top, items) = accel.top_level();
        let mut up = TopUpload::default();
        let mut count = accel.instances.len() as u32;
        let top_base = if accel.instances.len() == 1 {
            // As on the CPU: the one instance is traversed from its root.
            if matches!(&accel.instances[0].blas, Blas::Mesh(m) if m.bvh.is_empty()) {
                count = 0;
            }
            NO_TOP
        } else if top.is_empty() {
            count = 0;
            NO_TOP
        } else {
            up.nodes.extend(top.nodes.iter().map(node_record));
            up.items.extend(items.iter().map(|&(i, s)| [i, s]));
            up.depth = depth(top);
            base
        };
        check_depth("scene's top-level BVH", up.depth, TOP_STACK)?;
        up.info = layout::BvhInfo {
            info: [top_base, count, 0, 0],
        };
        Ok(up)
    }
}

/// Refuses a tree deeper than a traversal stack of `stack` entries holds.
fn check_depth(what: &str, d: u32, stack: u32) -> Result<(), GpuError> {
    if d > max_depth(stack) {
        return Err(GpuError::Unsupported(format!(
            "a {what} {d} levels deep (the GPU's traversal holds trees of up to {} levels)",
            max_depth(stack)
        )));
    }
    Ok(())
}

/// No top level: the only instance is the scene.
pub const NO_TOP: u32 = u32::MAX;

fn node_record(n: &Node) -> layout::BvhNode {
    let mut r = layout::BvhNode::default();
    for (row, values) in n.bounds.iter().enumerate() {
        for c in 0..WIDTH {
            r.b[2 * row + c / 4][c % 4] = values[c];
        }
    }
    for c in 0..WIDTH {
        r.child[c / 4][c % 4] = n.child[c];
    }
    r
}

fn block_record(b: &TriBlock) -> layout::TriBlock {
    let mut r = layout::TriBlock::default();
    for lane in 0..b.prim.len() {
        r.prim[lane / 4][lane % 4] = b.prim[lane];
        if b.prim[lane] == u32::MAX {
            // Unused lanes are skipped by their prim; no NaN goes to the GPU.
            continue;
        }
        for v in 0..3 {
            for axis in 0..3 {
                r.p[2 * (3 * v + axis) + lane / 4][lane % 4] = b.p[v][axis][lane];
            }
        }
    }
    r
}

/// Levels of nodes on the longest path from the root of `bvh` (0 when empty).
pub fn depth(bvh: &Bvh) -> u32 {
    fn walk(bvh: &Bvh, n: u32) -> u32 {
        1 + bvh.nodes[n as usize]
            .child
            .iter()
            .filter(|&&c| c & LEAF_BIT == 0)
            .map(|&c| walk(bvh, c))
            .max()
            .unwrap_or(0)
    }
    if bvh.nodes.is_empty() {
        0
    } else {
        walk(bvh, 0)
    }
}

impl BvhUpload {
    /// A structure with nothing to hit (one unused record per buffer).
    pub fn empty() -> Self {
        Self {
            nodes: vec![layout::BvhNode::default()],
            blocks: vec![layout::TriBlock::default()],
            instances: vec![layout::BvhInstance::default()],
            top_items: vec![[0; 2]],
            info: layout::BvhInfo {
                info: [NO_TOP, 0, 0, 0],
            },
            depth: 0,
            mesh_nodes: 0,
        }
    }

    /// Bytes of all the records.
    pub fn bytes(&self) -> u64 {
        (self.nodes.len() * size_of::<layout::BvhNode>()
            + self.blocks.len() * size_of::<layout::TriBlock>()
            + self.instances.len() * size_of::<layout::BvhInstance>()
            + self.top_items.len() * 8
            + size_of::<layout::BvhInfo>()) as u64
    }

    /// Refuses an upload whose largest buffer exceeds `max_binding` bytes.
    pub fn check_fits(&self, max_binding: u64) -> Result<(), GpuError> {
        let biggest = (self.nodes.len() * size_of::<layout::BvhNode>())
            .max(self.blocks.len() * size_of::<layout::TriBlock>()) as u64;
        if biggest > max_binding {
            return Err(GpuError::TooLarge(format!(
                "the scene's BVH needs a {biggest}-byte buffer; the adapter binds at most \
                 {max_binding}"
            )));
        }
        Ok(())
    }

    /// The records of `accel`; `first_triangles[i]` is where instance `i`'s
    /// mesh starts in the global index array (for the shading of its hits).
    pub fn new(accel: &SceneAccel, first_triangles: &[u32]) -> Result<Self, GpuError> {
        let mut up = BvhUpload::default();
        let mut placed: HashMap<*const MeshBvh, (u32, u32)> = HashMap::new();
        // The deepest mesh tree.
        let mut deepest = 0;
        for (i, inst) in accel.instances.iter().enumerate() {
            let (node_base, block_base) = match &inst.blas {
                Blas::Mesh(m) => *placed.entry(Arc::as_ptr(m)).or_insert_with(|| {
                    let at = (up.nodes.len() as u32, up.blocks.len() as u32);
                    up.nodes.extend(m.bvh.nodes.iter().map(node_record));
                    up.blocks.extend(m.blocks.iter().map(block_record));
                    deepest = deepest.max(depth(&m.bvh));
                    at
                }),
                Blas::Sphere(_) => (0, 0),
            };
            up.instances.push(layout::BvhInstance {
                info: [node_base, block_base, first_triangles[i], 0],
            });
        }
        check_depth("mesh's BVH", deepest, MESH_STACK)?;
        up.mesh_nodes = up.nodes.len() as u32;
        let top = TopUpload::new(accel, up.mesh_nodes)?;
        up.nodes.extend(top.nodes);
        up.top_items = top.items;
        up.info = top.info;
        up.depth = deepest.max(top.depth);
        // Empty arrays cannot be bound: one unused record each.
        if up.nodes.is_empty() {
            up.nodes.push(layout::BvhNode::default());
        }
        if up.blocks.is_empty() {
            up.blocks.push(layout::TriBlock::default());
        }
        if up.instances.is_empty() {
            up.instances.push(layout::BvhInstance::default());
        }
        if up.top_items.is_empty() {
            up.top_items.push([0; 2]);
        }
        Ok(up)
    }
}
