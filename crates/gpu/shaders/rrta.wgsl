// RRTA on the GPU (`Whitted::radiance_in` with `Method::Rrta`): per pixel
// the camera ray is traced through the BVH (trace.wgsl), its shading point
// lit by formula (1) with one shadow segment per light whose Q is not zero,
// and mirrors followed to the scene's max depth. Follows after lmm1.wgsl,
// whose surface and light functions it uses; bound with the BVH in group 2.

// `geometry::RAY_OFFSET_ULPS`.
const RAY_OFFSET_ULPS: f32 = 64.0 * F32_EPSILON;

// `geometry::offset_ray_origin`: p pushed off its surface to the side of dir.
fn offset_origin(s: Surf, dir: vec3<f32>) -> vec3<f32> {
    let a = abs(s.p);
    let eps = RAY_OFFSET_ULPS * (1.0 + max(max(a.x, max(a.y, a.z)), s.scale));
    let side = select(1.0, -1.0, dot3(s.ng, dir) < 0.0);
    return s.p + s.ng * (eps * side);
}

// The shading point of the ray's closest hit (s.hit false on a miss).
fn trace_surface(o: vec3<f32>, d: vec3<f32>) -> Surf {
    let h = trace_closest(o, d, F32_MAX);
    if h.prim == NONE {
        var s: Surf;
        s.hit = false;
        return s;
    }
    var tri = 0u;
    if objects[h.instance].info.x == 0u {
        tri = bvh_instances[h.instance].info.z + h.prim;
    }
    return surface_of(o, d, h.instance, tri, vec4<f32>(h.t, h.b1, h.b2, 0.0));
}

@compute @workgroup_size(8, 8)
fn rrta(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= frame.size.x || gid.y >= frame.size.y {
        return;
    }
    let pix = gid.y * frame.size.x + gid.x;
    var o = frame.cam_origin.xyz;
    var d = camera_dir(frame, vec2<f32>(gid.xy) + vec2<f32>(0.5));
    var sum = vec3<f32>(0.0);
    var weight = vec3<f32>(1.0);
    let max_depth = frame.cube.z;
    for (var depth = 0u; depth < max_depth; depth++) {
        let s = trace_surface(o, d);
        if !s.hit {
            sum += weight * frame.background.xyz;
            break;
        }
        sum += weight * direct_spheres(s, gid.xy, depth, frame.reference.x == 1u);
        let kr = materials[s.material].params.y;
        if !(kr > 0.0) || depth + 1u >= max_depth {
            break;
        }
        weight *= kr;
        o = offset_origin(s, s.rv);
        d = s.rv;
    }
    film[3u * pix] = sum.x;
    film[3u * pix + 1u] = sum.y;
    film[3u * pix + 2u] = sum.z;
}

// The reference method's sample seeds (`render::sample_seed`,
// `Worker::sample_seed`) and `rng::SplitMix64`, in 64-bit arithmetic on
// (low, high) pairs of u32: WGSL has no u64.
fn u64_add(a: vec2<u32>, b: vec2<u32>) -> vec2<u32> {
    let lo = a.x + b.x;
    return vec2<u32>(lo, a.y + b.y + select(0u, 1u, lo < a.x));
}

// The full 64-bit product of two u32.
fn mul_wide(a: u32, b: u32) -> vec2<u32> {
    let a0 = a & 0xffffu;
    let a1 = a >> 16u;
    let b0 = b & 0xffffu;
    let b1 = b >> 16u;
    let p00 = a0 * b0;
    let p01 = a0 * b1;
    let p10 = a1 * b0;
    let p11 = a1 * b1;
    let mid = (p00 >> 16u) + (p01 & 0xffffu) + (p10 & 0xffffu);
    return vec2<u32>((p00 & 0xffffu) | (mid << 16u), p11 + (p01 >> 16u) + (p10 >> 16u) + (mid >> 16u));
}

// The low 64 bits of a * b (`u64::wrapping_mul`).
fn u64_mul(a: vec2<u32>, b: vec2<u32>) -> vec2<u32> {
    let p = mul_wide(a.x, b.x);
    return vec2<u32>(p.x, p.y + a.x * b.y + a.y * b.x);
}

// a >> k for 0 < k < 32.
fn u64_shr(a: vec2<u32>, k: u32) -> vec2<u32> {
    return vec2<u32>((a.x >> k) | (a.y << (32u - k)), a.y >> k);
}

// SplitMix64's next output; advances the state.
fn splitmix_next(state: ptr<function, vec2<u32>>) -> vec2<u32> {
    *state = u64_add(*state, vec2<u32>(0x7F4A7C15u, 0x9E3779B9u));
    var z = *state;
    z = u64_mul(z ^ u64_shr(z, 30u), vec2<u32>(0x1CE4E5B9u, 0xBF58476Du));
    z = u64_mul(z ^ u64_shr(z, 27u), vec2<u32>(0x133111EBu, 0x94D049BBu));
    return z ^ u64_shr(z, 31u);
}

// `SplitMix64::f32`: the top 24 bits over 2^24.
fn splitmix_f32(state: ptr<function, vec2<u32>>) -> f32 {
    return f32(splitmix_next(state).y >> 8u) / 16777216.0;
}

// The seed of light li's samples at recursion `depth` of pixel px (its one
// camera sample, k = 0).
fn reference_seed(px: vec2<u32>, depth: u32, li: u32) -> vec2<u32> {
    // (j << 40) ^ (i << 16) ^ k
    var state = vec2<u32>(px.x << 16u, (px.y << 8u) ^ (px.x >> 16u));
    let seed = splitmix_next(&state);
    return seed ^ u64_mul(vec2<u32>(li, 0u), vec2<u32>(0x963EE407u, 0xA24BAED4u))
        ^ u64_mul(vec2<u32>(depth + 1u, 0u), vec2<u32>(0x1E98DF25u, 0x9FB21C65u));
}

// `reference::orthonormal_basis` (Duff et al. 2017): two unit vectors
// completing n.
fn basis_t1(n: vec3<f32>) -> vec3<f32> {
    let sign = select(-1.0, 1.0, n.z >= 0.0);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    return vec3<f32>(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
}

fn basis_t2(n: vec3<f32>) -> vec3<f32> {
    let sign = select(-1.0, 1.0, n.z >= 0.0);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    return vec3<f32>(b, sign + n.y * n.y * a, -n.y);
}

// `Whitted::direct_reference` at s (pixel px, recursion depth): each light
// a sphere of its radius, sampled on the stratified grid of its cone; a
// light without size, or whose sphere holds s, as a point light (one
// segment, formula (1)). With `spheres` false every light is a point light:
// RRTA's formula (1). One call site of the any-hit traversal.
fn direct_spheres(s: Surf, px: vec2<u32>, depth: u32, spheres: bool) -> vec3<f32> {
    let mat = materials[s.material];
    var albedo = mat.albedo.xyz;
    if (mat.tex.w & 1u) != 0u {
        albedo = albedo * sample_texture(mat.tex, s.uv);
    }
    var sum = vec3<f32>(0.0);
    for (var i = 0u; i < frame.size.z; i++) {
        let l = lights[i];
        let radius = l.extra.z;
        let to_c = l.origin.xyz - s.p;
        let d2 = dot3(to_c, to_c);
        let point = !spheres || d2 <= radius * radius || radius <= 0.0 || l.origin.w == 0.0;
        // A point light: its Q, and one sample (the segment to it).
        var q = vec3<f32>(0.0);
        var su = 1u;
        var sv = 1u;
        var one_minus_cos = 0.0;
        var axis = vec3<f32>(0.0);
        var t1 = vec3<f32>(0.0);
        var t2 = vec3<f32>(0.0);
        var state = vec2<u32>(0u);
        if point {
            q = light_q(mat, albedo, s, i);
            if all(q == vec3<f32>(0.0)) {
                continue;
            }
        } else {
            su = frame.reference.y;
            sv = frame.reference.z;
            let sin2 = radius * radius / d2;
            one_minus_cos = sin2 / (1.0 + sqrt(max(1.0 - sin2, 0.0)));
            axis = to_c / sqrt(d2);
            t1 = basis_t1(axis);
            t2 = basis_t2(axis);
            state = reference_seed(px, depth, i);
        }
        let inv_u = 1.0 / f32(su);
        let inv_v = 1.0 / f32(sv);
        var acc = vec3<f32>(0.0);
        for (var k = 0u; k < su * sv; k++) {
            var o: vec3<f32>;
            var dir: vec3<f32>;
            var t_max = F32_MAX;
            var f = q;
            if point {
                if l.origin.w == 0.0 {
                    dir = l.origin.xyz;
                    o = offset_origin(s, dir);
                } else {
                    o = offset_origin(s, l.origin.xyz - s.p);
                    let v = l.origin.xyz - o;
                    t_max = sqrt(dot3(v, v));
                    dir = v / t_max;
                }
            } else {
                let sx = k % su;
                let sy = k / su;
                let u = (f32(sx) + splitmix_f32(&state)) * inv_u;
                let v = (f32(sy) + splitmix_f32(&state)) * inv_v;
                let cos_t = 1.0 - u * one_minus_cos;
                let sin_t = sqrt(max(1.0 - cos_t * cos_t, 0.0));
                let phi = 2.0 * PI * v;
                dir = normalize_cpu(t1 * (sin_t * cos(phi)) + t2 * (sin_t * sin(phi)) + axis * cos_t);
                if dot3(s.ng, dir) <= 0.0 {
                    continue;
                }
                f = reflectance(mat, albedo, s, dir) * falloff(l, dir, d2);
                if all(f == vec3<f32>(0.0)) {
                    continue;
                }
                let b = dot3(dir, to_c);
                let t_sphere = b - sqrt(max(b * b - (d2 - radius * radius), 0.0));
                o = offset_origin(s, dir);
                t_max = t_sphere - dot3(o - s.p, dir);
            }
            if !trace_any(o, dir, t_max) {
                acc += f;
            }
        }
        if point {
            sum += acc;
        } else {
            let le = l.color.xyz * (l.color.w / (PI * radius * radius));
            sum += acc * le * (2.0 * PI * one_minus_cos / (PI * f32(su * sv)));
        }
    }
    return sum;
}
