// LMM1 in compute passes (appended to common.wgsl). Per frame:
//
// 1. touch: for every pixel, rebuild the shading point P from the visibility
//    buffer exactly as the CPU does (`surface_at`, `Whitted::shading_point`),
//    take the light points of steps 1-2 (`LightMesh::gather`) and make sure
//    the brick of each is allocated; a pixel with none (m = 0, or P outside
//    every level) joins the fallback list (step 6).
// 2. args: the indirect dispatch sizes of 3 from the counters.
// 3. per batch of lights, after their depth maps are drawn: fill_bricks sets
//    each allocated brick's bits of these lights (N^x(i) = V(i, x) from the
//    maps), fill_fallback those of the fallback points.
// 4. shade: formula (2) regrouped, sum_i (c_i / m) Q(i, P), or formula (1)
//    with the fallback mask where m = 0. Mirrors are not followed.

@group(0) @binding(0) var<uniform> frame: Frame;
@group(0) @binding(1) var<storage, read> positions: array<f32>;
// Per vertex: normal (zero where the mesh has none) and texture coordinates.
@group(0) @binding(2) var<storage, read> attributes: array<f32>;
@group(0) @binding(3) var<storage, read> indices: array<u32>;
@group(0) @binding(4) var<storage, read> objects: array<Object>;
@group(0) @binding(5) var<storage, read> materials: array<Material>;
@group(0) @binding(6) var<storage, read> lights: array<Light>;
@group(0) @binding(7) var<storage, read> levels: array<Level>;
@group(0) @binding(8) var<storage, read> texels: array<f32>;
// Six per light (face f of light i at 6 i + f; a directional light uses 6 i).
@group(0) @binding(9) var<storage, read> views: array<View>;

struct Counters {
    // Bricks asked for (may exceed the pool's capacity: then the frame is
    // drawn again with a larger pool).
    bricks: atomic<u32>,
    // Fallback points asked for.
    fallback: atomic<u32>,
    // Shading points that met a light point without a brick, or found no
    // fallback slot.
    overflow: atomic<u32>,
    // Bits of carried bricks traced again (`retrace_bricks`).
    retraced: atomic<u32>,
}

@group(1) @binding(0) var vis: texture_2d<u32>;
// Per brick of every level: 0 empty, 1 being allocated, BRICK_FULL the pool
// was full, else 2 + its slot in the pool.
@group(1) @binding(1) var<storage, read_write> table: array<atomic<u32>>;
// Masks: word w of cell c of brick slot s at (s * words + w) * 64 + c.
@group(1) @binding(2) var<storage, read_write> pool: array<u32>;
// Per slot: level, brick coordinates.
@group(1) @binding(3) var<storage, read_write> brick_info: array<vec4<u32>>;
@group(1) @binding(4) var<storage, read_write> counters: Counters;
// Per pixel: its fallback slot, or NONE.
@group(1) @binding(5) var<storage, read_write> fb_slot: array<u32>;
// Per fallback slot: P.
@group(1) @binding(6) var<storage, read_write> fb_points: array<vec4<f32>>;
// Per fallback slot: its mask, `words` words.
@group(1) @binding(7) var<storage, read_write> fb_masks: array<u32>;
// Linear RGB per pixel, row 0 at the top.
@group(1) @binding(8) var<storage, read_write> film: array<f32>;

@group(2) @binding(0) var<uniform> batch: Batch;
// Six layers per light of the batch (face f of its light j at 6 j + f).
@group(2) @binding(1) var depth_maps: texture_depth_2d_array;

// Indirect dispatches: bricks (x, y, z), pad, fallback points (x, y, z), pad.
// Bound only by dispatch_args (the fills read it as their indirect buffer).
@group(3) @binding(0) var<storage, read_write> args: array<u32>;

// Whether the touch and shade passes may trace rays (masks by rays, and
// mirrors): a pipeline constant, so that the passes of a frame that traces
// none are compiled without the traversal (on lavapipe, compiling it takes
// seconds per pipeline).
override TRACE_RAYS: bool = true;

const BRICK_FULL: u32 = 0xffffffffu;
// Workgroups along x of an indirect dispatch; more go along y.
const DISPATCH_X: u32 = 32768u;

// A shading point (`integrator::ShadingPoint`), normals facing the ray.
struct Surf {
    hit: bool,
    p: vec3<f32>,
    ng: vec3<f32>,
    ns: vec3<f32>,
    rv: vec3<f32>,
    uv: vec2<f32>,
    material: u32,
    // `Surface::offset_scale`: how far from the origin the surface's
    // geometry reaches, for the offset of rays that leave it.
    scale: f32,
}

fn vertex(v: u32) -> vec3<f32> {
    return vec3<f32>(positions[3u * v], positions[3u * v + 1u], positions[3u * v + 2u]);
}

fn vertex_normal(v: u32) -> vec3<f32> {
    return vec3<f32>(attributes[5u * v], attributes[5u * v + 1u], attributes[5u * v + 2u]);
}

fn vertex_uv(v: u32) -> vec2<f32> {
    return vec2<f32>(attributes[5u * v + 3u], attributes[5u * v + 4u]);
}

// The shading point seen through pixel `px`: the camera ray through its
// centre meets the object and triangle of the visibility buffer.
fn surface(px: vec2<u32>) -> Surf {
    let eye = frame.cam_origin.xyz;
    let d = camera_dir(frame, vec2<f32>(px) + vec2<f32>(0.5));
    let id = textureLoad(vis, vec2<i32>(px), 0).xy;
    if id.x == 0u {
        var s: Surf;
        s.hit = false;
        return s;
    }
    return surface_of(eye, d, id.x - 1u, id.y, vec4<f32>(-1.0, 0.0, 0.0, 0.0));
}

// The shading point where the ray o + t d meets object `obj`, triangle `tri`
// of the global index array, rebuilt as `accel::surface_at` does. With
// hit.x >= 0 the traversal's hit (t, b1, b2) places it; else (the
// visibility buffer names only the triangle) the ray is met again.
fn surface_of(eye: vec3<f32>, d: vec3<f32>, obj: u32, tri: u32, hit: vec4<f32>) -> Surf {
    var s: Surf;
    s.hit = false;
    let o = objects[obj];
    var ro = eye;
    var rd = d;
    if o.info.z == 0u {
        ro = transform_point(o.object_from_world, eye);
        rd = transform_vector(o.object_from_world, d);
    }
    var p: vec3<f32>;
    var ng: vec3<f32>;
    var ns: vec3<f32>;
    var uv = vec2<f32>(0.0);
    var scale = 0.0;
    if o.info.x == 1u {
        var t = hit.x;
        if t < 0.0 {
            t = sphere_hit(ro, rd, o.sphere.xyz, o.sphere.w);
        }
        if t <= 0.0 {
            return s;
        }
        let n = normalize_or_zero(ro + rd * t - o.sphere.xyz);
        p = o.sphere.xyz + n * o.sphere.w;
        ng = n;
        ns = n;
        let m = o.world_from_object;
        let c = column_lengths(m);
        let stretch = max(c.x, max(c.y, c.z));
        scale = world_scale(o, o.sphere.xyz) + o.sphere.w * stretch;
    } else {
        let i0 = indices[3u * tri];
        let i1 = indices[3u * tri + 1u];
        let i2 = indices[3u * tri + 2u];
        let v0 = vertex(i0);
        let v1 = vertex(i1);
        let v2 = vertex(i2);
        let e1 = v1 - v0;
        let e2 = v2 - v0;
        var b1 = hit.y;
        var b2 = hit.z;
        if hit.x < 0.0 {
            // Barycentrics of the ray's meeting with the triangle's plane.
            let pv = cross(rd, e2);
            let det = dot3(e1, pv);
            b1 = 0.0;
            b2 = 0.0;
            if det != 0.0 {
                let inv = 1.0 / det;
                let tv = ro - v0;
                b1 = dot3(tv, pv) * inv;
                b2 = dot3(rd, cross(tv, e1)) * inv;
            }
        }
        let b0 = 1.0 - b1 - b2;
        p = v0 * b0 + v1 * b1 + v2 * b2;
        ng = normalize_or_zero(cross(e1, e2));
        let nsi = normalize_or_zero(vertex_normal(i0) * b0 + vertex_normal(i1) * b1 + vertex_normal(i2) * b2);
        ns = select(nsi, ng, all(nsi == vec3<f32>(0.0)));
        uv = vertex_uv(i0) * b0 + vertex_uv(i1) * b1 + vertex_uv(i2) * b2;
        scale = max(world_scale(o, v0), max(world_scale(o, v1), world_scale(o, v2)));
    }
    if o.info.z == 0u {
        p = transform_point(o.world_from_object, p);
        ng = normalize_or_zero(transform_vector(o.normal_from_object, ng));
        ns = normalize_or_zero(transform_vector(o.normal_from_object, ns));
    }
    if all(ng == vec3<f32>(0.0)) {
        ng = -normalize_or_zero(d);
    }
    if all(ns == vec3<f32>(0.0)) {
        ns = ng;
    }
    if dot3(ns, ng) < 0.0 {
        ns = -ns;
    }
    let v = -d;
    if dot3(ng, v) < 0.0 {
        ng = -ng;
        ns = -ns;
    }
    s.hit = true;
    s.p = p;
    s.ng = ng;
    s.ns = ns;
    s.rv = ns * (2.0 * dot3(ns, v)) - v;
    s.uv = uv;
    s.material = o.info.y;
    s.scale = scale;
    return s;
}

// Lengths of the columns of the linear part of a placement's rows.
fn column_lengths(m: array<vec4<f32>, 3>) -> vec3<f32> {
    let a = m[0].xyz;
    let b = m[1].xyz;
    let c = m[2].xyz;
    return sqrt(a * a + b * b + c * c);
}

// `surface_at`'s `world_scale`: the largest coordinate of object point `p`
// in world space.
fn world_scale(o: Object, p: vec3<f32>) -> f32 {
    var w = p;
    if o.info.z == 0u {
        w = transform_point(o.world_from_object, p);
    }
    let a = abs(w);
    return max(a.x, max(a.y, a.z));
}

// `LightMesh::level_at`: the first level (smallest region first, the outer
// level last) whose box holds p.
fn level_at(p: vec3<f32>) -> u32 {
    for (var i = 0u; i < frame.mesh.x; i++) {
        let l = levels[i];
        if all(p >= l.bounds_min.xyz) && all(p <= l.bounds_max.xyz) {
            return i;
        }
    }
    return NONE;
}

fn lattice_point(l: Level, c: vec3<u32>) -> vec3<f32> {
    return l.origin.xyz + vec3<f32>(c) * l.origin.w;
}

fn max_abs(v: vec3<f32>) -> f32 {
    let a = abs(v);
    return max(a.x, max(a.y, a.z));
}

// The lattice box of `LightMesh::lattice_ball` around p (lattice units u):
// lo, hi and the slop of its rounding; lo.x > hi.x when empty.
struct Ball {
    u: vec3<f32>,
    lo: vec3<u32>,
    hi: vec3<u32>,
    slop: f32,
    r2_range: f32,
    empty: bool,
}

fn ball(l: Level, p: vec3<f32>) -> Ball {
    var b: Ball;
    b.empty = true;
    let step = l.origin.w;
    let inv_step = l.params.x;
    let radius = l.params.y;
    let u = (p - l.origin.xyz) * inv_step;
    if max_abs(u) >= F32_MAX {
        return b;
    }
    b.u = u;
    b.slop = 1e-4 + 16.0 * F32_EPSILON * (max_abs(u) + max_abs(l.origin.xyz) * inv_step + radius * inv_step);
    let k = radius * inv_step + b.slop;
    let rs = radius + b.slop * step;
    b.r2_range = rs * rs;
    let dims = vec3<f32>(l.dims.xyz) - vec3<f32>(1.0);
    let lo = max(ceil(u - vec3<f32>(k)), vec3<f32>(0.0));
    let hi = min(floor(u + vec3<f32>(k)), dims);
    if any(lo > hi) {
        return b;
    }
    b.lo = vec3<u32>(lo);
    b.hi = vec3<u32>(hi);
    b.empty = false;
    return b;
}

// The x range of row (y, z) of the ball; x0 > x1 when empty.
fn ball_row(l: Level, b: Ball, y: u32, z: u32) -> vec2<u32> {
    let step = l.origin.w;
    let dz = (f32(z) - b.u.z) * step;
    let rem_z = b.r2_range - dz * dz;
    let dy = (f32(y) - b.u.y) * step;
    let rem = rem_z - dy * dy;
    if rem_z <= 0.0 || rem <= 0.0 {
        return vec2<u32>(1u, 0u);
    }
    let half = sqrt(rem) * l.params.x;
    let x0 = max(floor(b.u.x - half - b.slop), f32(b.lo.x));
    let x1 = min(ceil(b.u.x + half + b.slop), f32(b.hi.x));
    if x0 > x1 {
        return vec2<u32>(1u, 0u);
    }
    return vec2<u32>(u32(x0), u32(x1));
}

// Steps 1-2 for one lattice point x: |x - P| < r and (N, x - P) >= 0.
fn candidate(x: vec3<f32>, p: vec3<f32>, n: vec3<f32>, r2: f32) -> bool {
    let d = x - p;
    let inside = d.x * d.x + d.y * d.y + d.z * d.z < r2;
    let above = n.x * d.x + n.y * d.y + n.z * d.z >= 0.0;
    return inside && above;
}

// A candidate of steps 1-2 that LMM keeps: with step 3 (frame.cube.w = 1),
// only if the segment from the shading point to it is free
// (`sp.spawn_segment(x)`, as the CPU's LMM tests it).
fn kept_candidate(x: vec3<f32>, s: Surf, r2: f32) -> bool {
    if !candidate(x, s.p, s.ng, r2) {
        return false;
    }
    if !TRACE_RAYS || frame.cube.w == 0u {
        return true;
    }
    let o = offset_origin(s, x - s.p);
    let v = x - o;
    let len = sqrt(dot3(v, v));
    return !trace_any(o, v / len, len);
}

fn table_index(l: Level, c: vec3<u32>) -> u32 {
    let b = c >> vec3<u32>(2u);
    return l.dims.w + b.x + l.bricks.x * (b.y + l.bricks.y * b.z);
}

fn cell_index(c: vec3<u32>) -> u32 {
    let m = c & vec3<u32>(3u);
    return m.x | (m.y << 2u) | (m.z << 4u);
}

// Allocates the brick of lattice point c of level li unless it has one.
fn ensure_brick(li: u32, l: Level, c: vec3<u32>) {
    let i = table_index(l, c);
    if atomicLoad(&table[i]) != 0u {
        return;
    }
    loop {
        let r = atomicCompareExchangeWeak(&table[i], 0u, 1u);
        if r.exchanged {
            let slot = atomicAdd(&counters.bricks, 1u);
            if slot < frame.mesh.y {
                brick_info[slot] = vec4<u32>(li, c >> vec3<u32>(2u));
                atomicStore(&table[i], slot + 2u);
            } else {
                atomicStore(&table[i], BRICK_FULL);
            }
            return;
        }
        if r.old_value != 0u {
            return;
        }
    }
}

fn add_fallback(pix: u32, p: vec3<f32>) {
    let i = atomicAdd(&counters.fallback, 1u);
    if i < frame.mesh.z {
        fb_slot[pix] = i;
        fb_points[i] = vec4<f32>(p, 0.0);
    } else {
        atomicAdd(&counters.overflow, 1u);
    }
}

@compute @workgroup_size(8, 8)
fn touch(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= frame.size.x || gid.y >= frame.size.y {
        return;
    }
    let pix = gid.y * frame.size.x + gid.x;
    let pixels = frame.size.x * frame.size.y;
    // The camera's shading point and each mirror's reflection (as shade
    // finds them), slot depth * pixels + pix each.
    var s: Surf;
    for (var depth = 0u; depth < frame.cube.z; depth++) {
        s = chain_surface(gid.xy, depth, s);
        let slot = depth * pixels + pix;
        fb_slot[slot] = NONE;
        if !s.hit {
            break;
        }
        touch_point(slot, s);
        if !reflects(s, depth) {
            break;
        }
    }
}

// Steps 1-2 at shading point s: allocates the bricks of its light points,
// or a fallback slot (for slot `slot`) where it has none.
fn touch_point(slot: u32, s: Surf) {
    let li = level_at(s.p);
    if frame.mesh.w == 1u || li == NONE {
        add_fallback(slot, s.p);
        return;
    }
    let l = levels[li];
    let b = ball(l, s.p);
    let r2 = l.params.y * l.params.y;
    var m = 0u;
    if !b.empty {
        for (var z = b.lo.z; z <= b.hi.z; z++) {
            for (var y = b.lo.y; y <= b.hi.y; y++) {
                let row = ball_row(l, b, y, z);
                for (var x = row.x; x <= row.y; x++) {
                    let c = vec3<u32>(x, y, z);
                    if kept_candidate(lattice_point(l, c), s, r2) {
                        m += 1u;
                        ensure_brick(li, l, c);
                    }
                }
            }
        }
    }
    if m == 0u {
        add_fallback(slot, s.p);
    }
}

fn dispatch_size(base: u32, groups: u32) {
    args[base] = min(groups, DISPATCH_X);
    args[base + 1u] = (groups + DISPATCH_X - 1u) / DISPATCH_X;
    args[base + 2u] = 1u;
}

@compute @workgroup_size(1)
fn dispatch_args() {
    // The bricks allocated this frame: those carried from the last one
    // (slots below frame.carry.x) keep their masks.
    let bricks = min(atomicLoad(&counters.bricks), frame.mesh.y);
    let fallback = min(atomicLoad(&counters.fallback), frame.mesh.z);
    dispatch_size(0u, bricks - min(bricks, frame.carry.x));
    dispatch_size(4u, (fallback + 63u) / 64u);
}

// N^x(i) = V(i, x) for light i (the j-th of the batch) from its depth map:
// x is visible when its distance is not greater than the stored one
// (which carries the bias); a texel at depth 1 holds nothing.
fn visible(x: vec3<f32>, i: u32, j: u32) -> bool {
    let light = lights[i];
    let res = frame.cube.x;
    if light.info.x == 2u {
        let v = views[6u * i];
        let q = x - v.origin.xyz;
        let depth = dot(q, v.fwd.xyz);
        let a = dot(q, v.right.xyz) * v.right.w;
        let b = dot(q, v.up.xyz) * v.up.w;
        if depth <= 0.0 || abs(a) >= 1.0 || abs(b) >= 1.0 {
            return true;
        }
        let n = f32(res);
        let tx = u32(clamp(floor((a * 0.5 + 0.5) * n), 0.0, n - 1.0));
        let ty = u32(clamp(floor((0.5 - b * 0.5) * n), 0.0, n - 1.0));
        let raw = textureLoad(depth_maps, vec2<i32>(vec2<u32>(tx, ty)), i32(6u * j), 0);
        return raw >= 1.0 || depth <= raw * v.fwd.w;
    }
    let q = x - light.origin.xyz;
    let d2 = dot(q, q);
    if d2 == 0.0 {
        return true;
    }
    let dist = sqrt(d2);
    let t = cube_texel(q, res);
    let raw = textureLoad(depth_maps, vec2<i32>(t.xy), i32(6u * j + t.z), 0);
    return raw >= 1.0 || dist <= raw * views[6u * i].fwd.w;
}

fn batch_bits(x: vec3<f32>) -> u32 {
    var bits = 0u;
    for (var j = 0u; j < batch.lights.y; j++) {
        if visible(x, batch.lights.x + j, j) {
            bits |= 1u << (batch.lights.w + j);
        }
    }
    return bits;
}

@compute @workgroup_size(64)
fn fill_bricks(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) cell: u32) {
    let slot = frame.carry.x + wg.y * DISPATCH_X + wg.x;
    if slot >= min(atomicLoad(&counters.bricks), frame.mesh.y) {
        return;
    }
    let bits = batch_bits(brick_point(slot, cell));
    let i = (slot * frame.size.w + batch.lights.z) * 64u + cell;
    if batch.lights.w == 0u {
        pool[i] = bits;
    } else {
        pool[i] |= bits;
    }
}

@compute @workgroup_size(64)
fn fill_fallback(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) k: u32) {
    let slot = (wg.y * DISPATCH_X + wg.x) * 64u + k;
    if slot >= min(atomicLoad(&counters.fallback), frame.mesh.z) {
        return;
    }
    let bits = batch_bits(fb_points[slot].xyz);
    let i = slot * frame.size.w + batch.lights.z;
    if batch.lights.w == 0u {
        fb_masks[i] = bits;
    } else {
        fb_masks[i] |= bits;
    }
}

fn is_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

fn wrap_index(i: i32, n: i32, mode: u32) -> i32 {
    if mode == 0u {
        return ((i % n) + n) % n;
    }
    if mode == 1u {
        return clamp(i, 0, n - 1);
    }
    let m = ((i % (2 * n)) + 2 * n) % (2 * n);
    return select(2 * n - 1 - m, m, m < n);
}

fn texel(t: vec4<u32>, x: i32, y: i32) -> vec3<f32> {
    let w = i32(t.y);
    let h = i32(t.z);
    let xi = wrap_index(x, w, (t.w >> 1u) & 3u);
    let yi = wrap_index(y, h, (t.w >> 3u) & 3u);
    let k = t.x + u32(yi * w + xi);
    return vec3<f32>(texels[3u * k], texels[3u * k + 1u], texels[3u * k + 2u]);
}

// `Texture::sample` (in f32 where the CPU uses f64 for the scaled coordinate).
fn sample_texture(t: vec4<u32>, uv: vec2<f32>) -> vec3<f32> {
    if !(is_finite(uv.x) && is_finite(uv.y)) {
        return texel(t, 0, 0);
    }
    let x = clamp(uv.x * f32(t.y), -1e9, 1e9);
    let y = clamp(uv.y * f32(t.z), -1e9, 1e9);
    if (t.w & 32u) != 0u {
        return texel(t, i32(floor(x)), i32(floor(y)));
    }
    let xs = x - 0.5;
    let ys = y - 0.5;
    let x0 = floor(xs);
    let y0 = floor(ys);
    let fx = xs - x0;
    let fy = ys - y0;
    let xi = i32(x0);
    let yi = i32(y0);
    let top = texel(t, xi, yi) * (1.0 - fx) + texel(t, xi + 1, yi) * fx;
    let bottom = texel(t, xi, yi + 1) * (1.0 - fx) + texel(t, xi + 1, yi + 1) * fx;
    return top * (1.0 - fy) + bottom * fy;
}

// `shading::reflectance`: Lambert plus the unnormalised Phong lobe, towards w.
fn reflectance(mat: Material, albedo: vec3<f32>, s: Surf, w: vec3<f32>) -> vec3<f32> {
    var f = albedo * max(dot3(s.ns, w), 0.0);
    let ks = mat.albedo.w;
    if ks > 0.0 {
        let c = dot3(w, s.rv);
        if c > 0.0 {
            f += vec3<f32>(ks * pow(c, mat.params.x));
        }
    }
    return f;
}

// `shading::falloff`: light l's spot cone and range window towards w, at
// squared distance d2.
fn falloff(l: Light, w: vec3<f32>, d2: f32) -> f32 {
    let cd = -dot3(l.spot.xyz, w);
    let a = min(max(cd * l.spot.w + l.extra.x, 0.0), 1.0);
    let q = d2 * l.extra.y;
    let window = min(max(1.0 - q * q, 0.0), 1.0);
    return a * a * window;
}

// `integrator::light_term`: Q(i, P) for light i, zero for a light behind the
// geometric plane.
fn light_q(mat: Material, albedo: vec3<f32>, s: Surf, i: u32) -> vec3<f32> {
    let l = lights[i];
    let to_light = l.origin.xyz - s.p * l.origin.w;
    let d2 = to_light.x * to_light.x + to_light.y * to_light.y + to_light.z * to_light.z;
    if d2 == 0.0 {
        return vec3<f32>(0.0);
    }
    let w = to_light / sqrt(d2);
    if !(dot3(s.ng, w) > 0.0) {
        return vec3<f32>(0.0);
    }
    // `light_radiance`: I c / (pi d^2), capped at f32::MAX.
    let li = l.color.xyz * (min(l.color.w / (PI * d2), F32_MAX) * falloff(l, w, d2));
    return reflectance(mat, albedo, s, w) * li;
}

fn pool_word(li: u32, l: Level, c: vec3<u32>, w: u32) -> vec2<u32> {
    // (word, 1) or (0, 0) where the brick is missing.
    let e = atomicLoad(&table[table_index(l, c)]);
    if e < 2u || e == BRICK_FULL {
        return vec2<u32>(0u, 0u);
    }
    return vec2<u32>(pool[((e - 2u) * frame.size.w + w) * 64u + cell_index(c)], 1u);
}

// The direct light at shading point s (LMM1): formula (2) over its light
// points, or formula (1) at a fallback point (fallback slot `fb`, NONE if
// it has none).
fn direct_lmm1(s: Surf, fb: u32) -> vec3<f32> {
    var sum = vec3<f32>(0.0);
    let mat = materials[s.material];
    var albedo = mat.albedo.xyz;
    if (mat.tex.w & 1u) != 0u {
        albedo = albedo * sample_texture(mat.tex, s.uv);
    }
    let words = frame.size.w;
    let nl = frame.size.z;
    if TRACE_RAYS && fb != NONE && frame.mesh.w == 2u {
        // Step 6 with ray-traced masks: formula (1) by shadow segments
        // from P, as the CPU's RRTA lights it.
        sum = direct_spheres(s, vec2<u32>(0u), 0u, false);
    } else if fb != NONE {
        // Step 6: formula (1), V(i, P) from the depth maps at P.
        for (var w = 0u; w < words; w++) {
            let bits = fb_masks[fb * words + w];
            for (var b = 0u; b < 32u && w * 32u + b < nl; b++) {
                if ((bits >> b) & 1u) != 0u {
                    sum += light_q(mat, albedo, s, w * 32u + b);
                }
            }
        }
    } else {
        let li = level_at(s.p);
        if li == NONE {
            // The touch pass found no fallback slot for it: unshadowed.
            for (var i = 0u; i < nl; i++) {
                sum += light_q(mat, albedo, s, i);
            }
        } else {
            // Step 5: formula (2) regrouped, word by word in light order.
            // Per word, the candidates' masks are summed in bit-sliced
            // counters (plane k holds bit k of every light's c_i), with
            // their AND and OR, as `Whitted::formula2` does per mask.
            let l = levels[li];
            let r2 = l.params.y * l.params.y;
            let b = ball(l, s.p);
            var m = 0u;
            var missing = false;
            for (var w = 0u; w < words; w++) {
                var planes: array<u32, 16>;
                var all_bits = 0xffffffffu;
                var any_bits = 0u;
                var count = 0u;
                if !b.empty {
                    for (var z = b.lo.z; z <= b.hi.z; z++) {
                        for (var y = b.lo.y; y <= b.hi.y; y++) {
                            let row = ball_row(l, b, y, z);
                            for (var x = row.x; x <= row.y; x++) {
                                let c = vec3<u32>(x, y, z);
                                if kept_candidate(lattice_point(l, c), s, r2) {
                                    let word = pool_word(li, l, c, w);
                                    if word.y == 0u {
                                        missing = true;
                                        continue;
                                    }
                                    count += 1u;
                                    all_bits &= word.x;
                                    any_bits |= word.x;
                                    var carry = word.x;
                                    for (var k = 0u; k < 16u && carry != 0u; k++) {
                                        let t = planes[k] & carry;
                                        planes[k] ^= carry;
                                        carry = t;
                                    }
                                }
                            }
                        }
                    }
                }
                m = count;
                if m == 0u {
                    break;
                }
                let inv_m = 1.0 / f32(m);
                for (var bit = 0u; bit < 32u; bit++) {
                    if ((any_bits >> bit) & 1u) == 0u {
                        continue;
                    }
                    let q = light_q(mat, albedo, s, w * 32u + bit);
                    if ((all_bits >> bit) & 1u) != 0u {
                        sum += q;
                    } else {
                        var c = 0u;
                        for (var k = 0u; k < 16u; k++) {
                            c |= ((planes[k] >> bit) & 1u) << k;
                        }
                        sum += q * (f32(c) * inv_m);
                    }
                }
            }
            if m == 0u {
                // No light point and no fallback slot (the list was
                // full; counted by the touch pass): unshadowed.
                for (var i = 0u; i < nl; i++) {
                    sum += light_q(mat, albedo, s, i);
                }
            }
            if missing {
                atomicAdd(&counters.overflow, 1u);
            }
        }
    }
    return sum;
}

// Shading point `depth` of pixel px's chain (`Whitted::radiance_in`'s
// recursion): the camera's (from the visibility buffer, or with masks by
// rays traced, the CPU's hit exactly), then the one the mirror at `prev`
// reflects; s.hit false where the ray leaves the scene. One call site of
// the traversal per kernel: the shader compiler inlines each.
fn chain_surface(px: vec2<u32>, depth: u32, prev: Surf) -> Surf {
    if !TRACE_RAYS || (depth == 0u && frame.mesh.w != 2u) {
        return surface(px);
    }
    var o = frame.cam_origin.xyz;
    var d = camera_dir(frame, vec2<f32>(px) + vec2<f32>(0.5));
    if depth > 0u {
        o = offset_origin(prev, prev.rv);
        d = prev.rv;
    }
    return trace_surface(o, d);
}

// Whether the surface at s reflects a further ray at recursion `depth`.
fn reflects(s: Surf, depth: u32) -> bool {
    return TRACE_RAYS && materials[s.material].params.y > 0.0 && depth + 1u < frame.cube.z;
}

@compute @workgroup_size(8, 8)
fn shade(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= frame.size.x || gid.y >= frame.size.y {
        return;
    }
    let pix = gid.y * frame.size.x + gid.x;
    let pixels = frame.size.x * frame.size.y;
    // The camera's shading point, then each mirror's reflection, weighted
    // by the product of the mirrors' kr, as the CPU's recursion sums them.
    var s: Surf;
    var sum = vec3<f32>(0.0);
    var weight = vec3<f32>(1.0);
    for (var depth = 0u; depth < frame.cube.z; depth++) {
        s = chain_surface(gid.xy, depth, s);
        if !s.hit {
            sum += weight * frame.background.xyz;
            break;
        }
        sum += weight * direct_lmm1(s, fb_slot[depth * pixels + pix]);
        if !reflects(s, depth) {
            break;
        }
        weight *= materials[s.material].params.y;
    }
    film[3u * pix] = sum.x;
    film[3u * pix + 1u] = sum.y;
    film[3u * pix + 2u] = sum.z;
}
