// Rays in, hits out: the traversal of trace.wgsl on a list of rays, for
// `GpuTracer` (tests against the CPU, and the rays-per-second benchmark).
// Follows common.wgsl and trace.wgsl.

@group(0) @binding(4) var<storage, read> objects: array<Object>;

// A ray: origin and t_max, direction.
struct RayIn {
    o: vec4<f32>,
    d: vec4<f32>,
}

// Rays in this dispatch, threads per row of the dispatch grid, 0, 0.
struct RayCount {
    info: vec4<u32>,
}

@group(1) @binding(0) var<uniform> ray_count: RayCount;
@group(1) @binding(1) var<storage, read> rays: array<RayIn>;
// Per ray two words of four: (t, instance, prim, b1) and (b2, 0, 0, 0) for
// `closest` (floats as bits; prim NONE on a miss), (occluded, 0, 0, 0) for
// `any`.
@group(1) @binding(2) var<storage, read_write> hits: array<vec4<u32>>;

fn ray_index(gid: vec3<u32>) -> u32 {
    return gid.x + gid.y * ray_count.info.y;
}

@compute @workgroup_size(64)
fn closest_rays(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = ray_index(gid);
    if k >= ray_count.info.x {
        return;
    }
    let r = rays[k];
    let h = trace_closest(r.o.xyz, r.d.xyz, r.o.w);
    hits[2u * k] = vec4<u32>(bitcast<u32>(h.t), h.instance, h.prim, bitcast<u32>(h.b1));
    hits[2u * k + 1u] = vec4<u32>(bitcast<u32>(h.b2), 0u, 0u, 0u);
}

@compute @workgroup_size(64)
fn any_rays(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = ray_index(gid);
    if k >= ray_count.info.x {
        return;
    }
    let r = rays[k];
    hits[2u * k] = vec4<u32>(select(0u, 1u, trace_any(r.o.xyz, r.d.xyz, r.o.w)), 0u, 0u, 0u);
}
