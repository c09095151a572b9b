// Masks by rays (appended after lmm1.wgsl): the bricks' masks filled by
// shadow segments through the BVH, and the masks carried from the last frame
// brought up to date (the paper's "Dynamic scenes", as the CPU's
// `LightMesh::next_frame` does it).

// What changed since the last frame, for `retrace_bricks`: the moved lights'
// bits (`frame.size.w` words), then `frame.carry.y` swept boxes of 8 words
// each (min.xyz, 0, max.xyz, 0 as f32 bits), already grown by the margin.
@group(3) @binding(1) var<storage, read> changes: array<u32>;

// N^x(i) = V(i, x) by a shadow segment from x to light i through the BVH,
// as the CPU traces it (`masks::light_visible`): a ray without end towards a
// directional light; a light at x itself is visible.
fn visible_ray(x: vec3<f32>, i: u32) -> bool {
    let l = lights[i];
    var dir = l.origin.xyz;
    var t_max = F32_MAX;
    if l.origin.w != 0.0 {
        let v = l.origin.xyz - x;
        t_max = sqrt(dot3(v, v));
        if t_max == 0.0 {
            return true;
        }
        dir = v / t_max;
    }
    return !trace_any(x, dir, t_max);
}

// Mask word `w` of x by rays: lights 32 w to 32 w + 31.
fn ray_bits(x: vec3<f32>, w: u32) -> u32 {
    var bits = 0u;
    let first = 32u * w;
    for (var b = 0u; b < 32u && first + b < frame.size.z; b++) {
        if visible_ray(x, first + b) {
            bits |= 1u << b;
        }
    }
    return bits;
}

// Light point `cell` (0 to 63) of the brick in pool slot `slot`.
fn brick_point(slot: u32, cell: u32) -> vec3<f32> {
    let info = brick_info[slot];
    let c = info.yzw * 4u + vec3<u32>(cell & 3u, (cell >> 2u) & 3u, cell >> 4u);
    return lattice_point(levels[info.x], c);
}

// The masks of the bricks allocated this frame by rays, every word at once
// (no batches); the carried ones (below frame.carry.x) are left alone.
@compute @workgroup_size(64)
fn fill_bricks_rays(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) cell: u32) {
    let slot = frame.carry.x + wg.y * DISPATCH_X + wg.x;
    if slot >= min(atomicLoad(&counters.bricks), frame.mesh.y) {
        return;
    }
    let x = brick_point(slot, cell);
    for (var w = 0u; w < frame.size.w; w++) {
        pool[(slot * frame.size.w + w) * 64u + cell] = ray_bits(x, w);
    }
}

// By its bits: a compiler may assume `x != x` false.
fn is_nan(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7fffffffu) > 0x7f800000u;
}

fn f32_at(i: u32) -> f32 {
    return bitcast<f32>(changes[i]);
}

// Whether o + t d, 0 <= t <= t_end, can meet swept box k: the slab test
// (`SweptBox::meets_grown` on the CPU) against the box as uploaded, grown.
fn meets_swept(k: u32, o: vec3<f32>, d: vec3<f32>, t_end: f32) -> bool {
    let at = frame.size.w + 8u * k;
    let lo = vec3<f32>(f32_at(at), f32_at(at + 1u), f32_at(at + 2u));
    let hi = vec3<f32>(f32_at(at + 4u), f32_at(at + 5u), f32_at(at + 6u));
    var t0 = 0.0;
    var t1 = t_end;
    for (var a = 0u; a < 3u; a++) {
        if d[a] == 0.0 {
            if o[a] < lo[a] || o[a] > hi[a] {
                return false;
            }
        } else {
            let inv = 1.0 / d[a];
            let ta = (lo[a] - o[a]) * inv;
            let tb = (hi[a] - o[a]) * inv;
            // 0 * inf (a denormal d on a face): say it may meet, as the
            // conservative answer (min and max of a NaN are undefined).
            if is_nan(ta) || is_nan(tb) {
                return true;
            }
            t0 = max(t0, min(ta, tb));
            t1 = min(t1, max(ta, tb));
            if t0 > t1 {
                return false;
            }
        }
    }
    return true;
}

// Whether the segment from x to light i (the ray without end towards a
// directional light) can meet a swept box: its bit may have changed.
fn crosses_swept(x: vec3<f32>, i: u32) -> bool {
    let l = lights[i];
    var d = l.origin.xyz;
    var t_end = F32_MAX;
    if l.origin.w != 0.0 {
        d = l.origin.xyz - x;
        t_end = 1.0;
    }
    for (var k = 0u; k < frame.carry.y; k++) {
        if meets_swept(k, x, d, t_end) {
            return true;
        }
    }
    return false;
}

// The carried bricks (slots below frame.carry.x) brought to this frame: the
// bits of the moved lights, and those whose segment can meet a swept box,
// traced again; every other bit is kept, as no moved object came near its
// segment. Counts the bits traced.
@compute @workgroup_size(64)
fn retrace_bricks(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) cell: u32) {
    let slot = wg.y * DISPATCH_X + wg.x;
    if slot >= frame.carry.x {
        return;
    }
    let x = brick_point(slot, cell);
    var traced = 0u;
    for (var w = 0u; w < frame.size.w; w++) {
        var redo = changes[w];
        let first = 32u * w;
        for (var b = 0u; b < 32u && first + b < frame.size.z; b++) {
            if (redo & (1u << b)) == 0u && crosses_swept(x, first + b) {
                redo |= 1u << b;
            }
        }
        if redo == 0u {
            continue;
        }
        let at = (slot * frame.size.w + w) * 64u + cell;
        var bits = pool[at] & ~redo;
        for (var b = 0u; b < 32u && first + b < frame.size.z; b++) {
            if (redo & (1u << b)) != 0u && visible_ray(x, first + b) {
                bits |= 1u << b;
            }
        }
        pool[at] = bits;
        traced += countOneBits(redo);
    }
    if traced > 0u {
        atomicAdd(&counters.retraced, traced);
    }
}
