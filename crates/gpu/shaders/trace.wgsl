// Rays on the GPU: closest-hit and any-hit traversal of the scene's
// two-level structure (`lightmesh_core::accel::SceneAccel`), uploaded as it
// is built on the CPU (src/bvh.rs): the 8-wide nodes of every distinct mesh
// and of the top level in one array, the meshes' triangle blocks in another,
// and the top level's leaf items (instance, start), where `start` is a child
// of the instance's root or 0 for the whole shape. Spheres are tested
// exactly in object space. Follows after common.wgsl, in a module that binds
// `objects` (the placements, common.wgsl's `Object`).
//
// What differs from the CPU (docs/GPU.md): the triangle test has no
// double-precision fallback for edge functions that round to exactly zero
// (a ray through a vertex or along an edge may then pick the neighbouring
// triangle), and a shader compiler may fuse multiplies and adds, so
// distances can differ from the CPU's in the last bits.

// A node: `bvh::Node`'s bounds (row r = 2 axis + {0 min, 1 max}, child c at
// b[2 r + c / 4][c % 4]) and its eight child references.
struct BvhNode {
    b: array<vec4<f32>, 12>,
    child: array<vec4<u32>, 2>,
}

// A triangle block: `accel::TriBlock`, p[vertex][axis][lane] at
// p[2 (3 vertex + axis) + lane / 4][lane % 4]; prim is NONE on unused lanes.
struct TriBlock {
    p: array<vec4<f32>, 18>,
    prim: array<vec4<u32>, 2>,
}

// Per instance: first node of its mesh's tree, first block, first triangle
// of its mesh in the global index array (`SceneGeometry::indices`), 0.
struct BvhInstance {
    info: vec4<u32>,
}

// First node of the top level (NONE: no top level, the single instance is
// the scene), instances, 0, 0.
struct BvhInfo {
    info: vec4<u32>,
}

@group(2) @binding(8) var<storage, read> bvh_nodes: array<BvhNode>;
@group(2) @binding(9) var<storage, read> tri_blocks: array<TriBlock>;
@group(2) @binding(10) var<storage, read> bvh_instances: array<BvhInstance>;
@group(2) @binding(11) var<storage, read> top_items: array<vec2<u32>>;
@group(2) @binding(12) var<uniform> bvh_info: BvhInfo;

const LEAF_BIT: u32 = 0x80000000u;
const EMPTY_CHILD: u32 = 0xffffffffu;
const INDEX_MASK: u32 = 0x0fffffffu;
// Entries of the traversal stacks of a mesh's tree and of the top level;
// src/bvh.rs refuses trees that could need more (a node pushes at most 8
// children after taking one off). Larger stacks cost compile time (on
// lavapipe, doubling both doubled RRTA's pipeline compile).
const MESH_STACK: u32 = 64u;
const TOP_STACK: u32 = 96u;
// `geometry::ROBUST_FAR`: 1 + 2 gamma(3), three ulps above 1.
const ROBUST_FAR: f32 = 1.0000003576;
// Smallest direction component the slab test divides by: a stand-in for
// zero that keeps every product finite or infinite, never NaN.
const DIR_MIN: f32 = 1e-30;

// A ray's constants for the box and triangle tests.
struct TraceRay {
    o: vec3<f32>,
    d: vec3<f32>,
    inv: vec3<f32>,
    // Row of `BvhNode::b` of the near plane on each axis (the far one is ^ 1).
    near: vec3<u32>,
    // Watertight test: axes kx, ky, kz and the shear (`shape::RayShear`).
    k: vec3<u32>,
    s: vec3<f32>,
}

// The closest hit: distance, instance, triangle of the instance's mesh (0
// for a sphere), barycentrics of the second and third vertices.
struct TraceHit {
    t: f32,
    instance: u32,
    prim: u32,
    b1: f32,
    b2: f32,
}

fn trace_ray(o: vec3<f32>, d: vec3<f32>) -> TraceRay {
    var r: TraceRay;
    r.o = o;
    r.d = d;
    var dd = d;
    for (var a = 0u; a < 3u; a++) {
        if abs(dd[a]) < DIR_MIN {
            dd[a] = select(DIR_MIN, -DIR_MIN, d[a] < 0.0);
        }
    }
    r.inv = vec3<f32>(1.0) / dd;
    r.near = vec3<u32>(
        select(1u, 0u, r.inv.x >= 0.0),
        select(3u, 2u, r.inv.y >= 0.0),
        select(5u, 4u, r.inv.z >= 0.0),
    );
    let a = abs(d);
    var kz = 2u;
    if a.x > a.y {
        if a.x > a.z {
            kz = 0u;
        }
    } else if a.y > a.z {
        kz = 1u;
    }
    let kx = (kz + 1u) % 3u;
    let ky = (kx + 1u) % 3u;
    r.k = vec3<u32>(kx, ky, kz);
    let inv_dz = 1.0 / d[kz];
    r.s = vec3<f32>(-d[kx] * inv_dz, -d[ky] * inv_dz, inv_dz);
    return r;
}

// `r` in the object space of the placement `o` (itself for the identity).
fn object_trace_ray(o: Object, r: TraceRay) -> TraceRay {
    if o.info.z == 1u {
        return r;
    }
    return trace_ray(transform_point(o.object_from_world, r.o), transform_vector(o.object_from_world, r.d));
}

// The slab test of four children (`half` 0: children 0-3, 1: 4-7) of node
// `n`: their entry distances, and which of them the ray meets in [0, t_max].
struct Quad {
    tn: vec4<f32>,
    hit: vec4<bool>,
}

fn box_quad(n: u32, half: u32, r: TraceRay, t_max: f32) -> Quad {
    let b = &bvh_nodes[n].b;
    let nx = ((*b)[2u * r.near.x + half] - vec4<f32>(r.o.x)) * r.inv.x;
    let ny = ((*b)[2u * r.near.y + half] - vec4<f32>(r.o.y)) * r.inv.y;
    let nz = ((*b)[2u * r.near.z + half] - vec4<f32>(r.o.z)) * r.inv.z;
    let fx = ((*b)[2u * (r.near.x ^ 1u) + half] - vec4<f32>(r.o.x)) * r.inv.x;
    let fy = ((*b)[2u * (r.near.y ^ 1u) + half] - vec4<f32>(r.o.y)) * r.inv.y;
    let fz = ((*b)[2u * (r.near.z ^ 1u) + half] - vec4<f32>(r.o.z)) * r.inv.z;
    var q: Quad;
    q.tn = max(max(nx, ny), max(nz, vec4<f32>(0.0)));
    let tf = min(min(fx, fy), min(fz, vec4<f32>(t_max))) * ROBUST_FAR;
    q.hit = q.tn <= tf;
    return q;
}

// Vertex `v`, axis `axis` of lane `lane` of block `blk`.
fn block_p(blk: u32, v: u32, axis: u32, lane: u32) -> f32 {
    return tri_blocks[blk].p[2u * (3u * v + axis) + lane / 4u][lane % 4u];
}

// The watertight test (`shape::intersect_triangle`) of lane `lane` of block
// `blk`: (t, b1, b2, 1) on a hit in (0, t_max), w = 0 on a miss.
fn tri_test(blk: u32, lane: u32, r: TraceRay, t_max: f32) -> vec4<f32> {
    let kx = r.k.x;
    let ky = r.k.y;
    let kz = r.k.z;
    let az = block_p(blk, 0u, kz, lane) - r.o[kz];
    let bz = block_p(blk, 1u, kz, lane) - r.o[kz];
    let cz = block_p(blk, 2u, kz, lane) - r.o[kz];
    let ax = block_p(blk, 0u, kx, lane) - r.o[kx] + r.s.x * az;
    let ay = block_p(blk, 0u, ky, lane) - r.o[ky] + r.s.y * az;
    let bx = block_p(blk, 1u, kx, lane) - r.o[kx] + r.s.x * bz;
    let by = block_p(blk, 1u, ky, lane) - r.o[ky] + r.s.y * bz;
    let cx = block_p(blk, 2u, kx, lane) - r.o[kx] + r.s.x * cz;
    let cy = block_p(blk, 2u, ky, lane) - r.o[ky] + r.s.y * cz;
    let e0 = bx * cy - by * cx;
    let e1 = cx * ay - cy * ax;
    let e2 = ax * by - ay * bx;
    let neg = e0 < 0.0 || e1 < 0.0 || e2 < 0.0;
    let pos = e0 > 0.0 || e1 > 0.0 || e2 > 0.0;
    if neg && pos {
        return vec4<f32>(0.0);
    }
    let det = e0 + e1 + e2;
    if det == 0.0 {
        return vec4<f32>(0.0);
    }
    let t_scaled = e0 * (az * r.s.z) + e1 * (bz * r.s.z) + e2 * (cz * r.s.z);
    let t_pos = select(t_scaled, -t_scaled, det < 0.0);
    if !(t_pos > 0.0 && t_pos < abs(det) * t_max) {
        return vec4<f32>(0.0);
    }
    let inv = 1.0 / det;
    return vec4<f32>(t_scaled / det, e1 * inv, e2 * inv, 1.0);
}

// `Sphere::intersect`: the nearest t in (0, t_max), or -1.
fn sphere_within(r: TraceRay, sphere: vec4<f32>, t_max: f32) -> f32 {
    let t = sphere_hit_both(r.o, r.d, sphere.xyz, sphere.w);
    if t.x > 0.0 && t.x < t_max {
        return t.x;
    }
    if t.y > 0.0 && t.y < t_max {
        return t.y;
    }
    return -1.0;
}

// Closest hit within the subtree `start` of the mesh tree at node `base`
// (blocks from `blocks`): (t, prim, b1, b2) in hit.t, .prim, .b1, .b2;
// hit.t stays t_max when nothing is nearer.
fn mesh_closest(base: u32, blocks: u32, start: u32, r: TraceRay, t_max: f32) -> TraceHit {
    var best: TraceHit;
    best.t = t_max;
    best.prim = NONE;
    var stack_n: array<u32, MESH_STACK>;
    var stack_t: array<f32, MESH_STACK>;
    var sp = 0u;
    var current = start;
    loop {
        if (current & LEAF_BIT) != 0u {
            let first = current & INDEX_MASK;
            let count = ((current >> 28u) & 7u) + 1u;
            for (var k = 0u; k < count; k++) {
                let blk = blocks + first + k;
                for (var lane = 0u; lane < 8u; lane++) {
                    let prim = tri_blocks[blk].prim[lane / 4u][lane % 4u];
                    if prim == NONE {
                        continue;
                    }
                    let h = tri_test(blk, lane, r, best.t);
                    if h.w != 0.0 && h.x < best.t {
                        best.t = h.x;
                        best.prim = prim;
                        best.b1 = h.y;
                        best.b2 = h.z;
                    }
                }
            }
        } else {
            let n = base + current;
            let base_sp = sp;
            for (var half = 0u; half < 2u; half++) {
                let q = box_quad(n, half, r, best.t);
                for (var j = 0u; j < 4u; j++) {
                    let child = bvh_nodes[n].child[half][j];
                    if !q.hit[j] || child == EMPTY_CHILD || sp >= MESH_STACK {
                        continue;
                    }
                    // Insert in order: the nearest child ends on top.
                    var at = sp;
                    sp += 1u;
                    while at > base_sp && stack_t[at - 1u] < q.tn[j] {
                        stack_n[at] = stack_n[at - 1u];
                        stack_t[at] = stack_t[at - 1u];
                        at -= 1u;
                    }
                    stack_n[at] = child;
                    stack_t[at] = q.tn[j];
                }
            }
        }
        // The next entry that may still hold a nearer hit.
        var next = NONE;
        while sp > 0u {
            sp -= 1u;
            if stack_t[sp] <= best.t {
                next = stack_n[sp];
                break;
            }
        }
        if next == NONE {
            break;
        }
        current = next;
    }
    return best;
}

// Whether anything of the mesh subtree meets the ray in (0, t_max).
fn mesh_any(base: u32, blocks: u32, start: u32, r: TraceRay, t_max: f32) -> bool {
    var stack_n: array<u32, MESH_STACK>;
    var sp = 0u;
    var current = start;
    loop {
        if (current & LEAF_BIT) != 0u {
            let first = current & INDEX_MASK;
            let count = ((current >> 28u) & 7u) + 1u;
            for (var k = 0u; k < count; k++) {
                let blk = blocks + first + k;
                for (var lane = 0u; lane < 8u; lane++) {
                    if tri_blocks[blk].prim[lane / 4u][lane % 4u] != NONE && tri_test(blk, lane, r, t_max).w != 0.0 {
                        return true;
                    }
                }
            }
        } else {
            let n = base + current;
            for (var half = 0u; half < 2u; half++) {
                let q = box_quad(n, half, r, t_max);
                for (var j = 0u; j < 4u; j++) {
                    let child = bvh_nodes[n].child[half][j];
                    if q.hit[j] && child != EMPTY_CHILD && sp < MESH_STACK {
                        stack_n[sp] = child;
                        sp += 1u;
                    }
                }
            }
        }
        if sp == 0u {
            return false;
        }
        sp -= 1u;
        current = stack_n[sp];
    }
    return false;
}

// Instance `i`'s closest hit within its entry `start` (world ray `r`).
fn instance_closest(i: u32, start: u32, r: TraceRay, t_max: f32) -> TraceHit {
    let o = objects[i];
    let lr = object_trace_ray(o, r);
    var h: TraceHit;
    h.t = t_max;
    h.prim = NONE;
    if o.info.x == 1u {
        let t = sphere_within(lr, o.sphere, t_max);
        if t > 0.0 {
            h.t = t;
            h.prim = 0u;
            h.b1 = 0.0;
            h.b2 = 0.0;
        }
    } else {
        let inst = bvh_instances[i].info;
        h = mesh_closest(inst.x, inst.y, start, lr, t_max);
    }
    h.instance = i;
    return h;
}

fn instance_any(i: u32, start: u32, r: TraceRay, t_max: f32) -> bool {
    let o = objects[i];
    let lr = object_trace_ray(o, r);
    if o.info.x == 1u {
        return sphere_within(lr, o.sphere, t_max) > 0.0;
    }
    let inst = bvh_instances[i].info;
    return mesh_any(inst.x, inst.y, start, lr, t_max);
}

fn ray_is_finite(o: vec3<f32>, d: vec3<f32>) -> bool {
    return all(abs(o) <= vec3<f32>(F32_MAX)) && all(abs(d) <= vec3<f32>(F32_MAX));
}

// The scene's closest hit along o + t d, t in (0, t_max): `Accelerator::
// intersect`. prim is NONE on a miss.
fn trace_closest(o: vec3<f32>, d: vec3<f32>, t_max: f32) -> TraceHit {
    var best: TraceHit;
    best.t = t_max;
    best.prim = NONE;
    best.instance = NONE;
    let count = bvh_info.info.y;
    if count == 0u || !ray_is_finite(o, d) {
        return best;
    }
    let r = trace_ray(o, d);
    let top = bvh_info.info.x;
    var stack_n: array<u32, TOP_STACK>;
    var stack_t: array<f32, TOP_STACK>;
    var sp = 0u;
    // Without a top level, one leaf holding the single instance (one call
    // site of the instance test: the shader compiler inlines each).
    var current = select(0u, LEAF_BIT, top == NONE);
    loop {
        if (current & LEAF_BIT) != 0u {
            let first = current & INDEX_MASK;
            let n = ((current >> 28u) & 7u) + 1u;
            for (var k = first; k < first + n; k++) {
                var item = vec2<u32>(0u, 0u);
                if top != NONE {
                    item = top_items[k];
                }
                let h = instance_closest(item.x, item.y, r, best.t);
                if h.prim != NONE {
                    best = h;
                }
            }
        } else {
            let n = top + current;
            let base_sp = sp;
            for (var half = 0u; half < 2u; half++) {
                let q = box_quad(n, half, r, best.t);
                for (var j = 0u; j < 4u; j++) {
                    let child = bvh_nodes[n].child[half][j];
                    if !q.hit[j] || child == EMPTY_CHILD || sp >= TOP_STACK {
                        continue;
                    }
                    var at = sp;
                    sp += 1u;
                    while at > base_sp && stack_t[at - 1u] < q.tn[j] {
                        stack_n[at] = stack_n[at - 1u];
                        stack_t[at] = stack_t[at - 1u];
                        at -= 1u;
                    }
                    stack_n[at] = child;
                    stack_t[at] = q.tn[j];
                }
            }
        }
        var next = NONE;
        while sp > 0u {
            sp -= 1u;
            if stack_t[sp] <= best.t {
                next = stack_n[sp];
                break;
            }
        }
        if next == NONE {
            break;
        }
        current = next;
    }
    return best;
}

// Whether anything meets o + t d for t in (0, t_max): `Accelerator::occluded`.
fn trace_any(o: vec3<f32>, d: vec3<f32>, t_max: f32) -> bool {
    let count = bvh_info.info.y;
    if count == 0u || !ray_is_finite(o, d) {
        return false;
    }
    let r = trace_ray(o, d);
    let top = bvh_info.info.x;
    var stack_n: array<u32, TOP_STACK>;
    var sp = 0u;
    var current = select(0u, LEAF_BIT, top == NONE);
    loop {
        if (current & LEAF_BIT) != 0u {
            let first = current & INDEX_MASK;
            let n = ((current >> 28u) & 7u) + 1u;
            for (var k = first; k < first + n; k++) {
                var item = vec2<u32>(0u, 0u);
                if top != NONE {
                    item = top_items[k];
                }
                if instance_any(item.x, item.y, r, t_max) {
                    return true;
                }
            }
        } else {
            let n = top + current;
            for (var half = 0u; half < 2u; half++) {
                let q = box_quad(n, half, r, t_max);
                for (var j = 0u; j < 4u; j++) {
                    let child = bvh_nodes[n].child[half][j];
                    if q.hit[j] && child != EMPTY_CHILD && sp < TOP_STACK {
                        stack_n[sp] = child;
                        sp += 1u;
                    }
                }
            }
        }
        if sp == 0u {
            return false;
        }
        sp -= 1u;
        current = stack_n[sp];
    }
    return false;
}
