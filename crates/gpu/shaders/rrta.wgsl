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

// `V(i, P)` by a shadow segment (`light_segment`): towards the light's
// position, or without end towards a directional light.
fn visible_from(s: Surf, i: u32) -> bool {
    let l = lights[i];
    // One call of the traversal (the compiler inlines each call site).
    var o: vec3<f32>;
    var dir: vec3<f32>;
    var t_max = F32_MAX;
    if l.origin.w == 0.0 {
        dir = l.origin.xyz;
        o = offset_origin(s, dir);
    } else {
        o = offset_origin(s, l.origin.xyz - s.p);
        let v = l.origin.xyz - o;
        t_max = sqrt(dot3(v, v));
        dir = v / t_max;
    }
    return !trace_any(o, dir, t_max);
}

// Formula (1) at s: sum_i V(i, P) Q(i, P).
fn direct_rays(s: Surf) -> vec3<f32> {
    let mat = materials[s.material];
    var albedo = mat.albedo.xyz;
    if (mat.tex.w & 1u) != 0u {
        albedo = albedo * sample_texture(mat.tex, s.uv);
    }
    var sum = vec3<f32>(0.0);
    for (var i = 0u; i < frame.size.z; i++) {
        let q = light_q(mat, albedo, s, i);
        if any(q != vec3<f32>(0.0)) && visible_from(s, i) {
            sum += q;
        }
    }
    return sum;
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
        sum += weight * direct_rays(s);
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
