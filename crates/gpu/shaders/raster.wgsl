// Rasterisation (appended to common.wgsl): the scene's triangles, pulled from
// storage buffers (no vertex buffers), each object placed by its
// world_from_object; spheres are drawn as a proxy polyhedron that encloses
// them, and each fragment intersects the exact sphere (a miss is discarded).
//
// - vs + fs_gbuffer: the camera's visibility buffer (object + 1, triangle),
//   with reverse depth near / (distance along f): pixel centres are exactly
//   the CPU camera's rays.
// - vs + fs_shadow: a cube-map face of a light (or a directional light's
//   orthographic map) storing (distance + bias) / far.

@group(0) @binding(0) var<uniform> frame: Frame;
@group(0) @binding(1) var<storage, read> positions: array<f32>;
@group(0) @binding(2) var<storage, read> indices: array<u32>;
@group(0) @binding(3) var<storage, read> objects: array<Object>;
// Object index of each instance, grouped by mesh (one draw per group).
@group(0) @binding(4) var<storage, read> instances: array<u32>;

@group(1) @binding(0) var<uniform> view: View;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) @interpolate(flat) object: u32,
    @location(2) @interpolate(flat) triangle: u32,
}

fn vertex_world(o: Object, v: u32) -> vec3<f32> {
    var p = vec3<f32>(positions[3u * v], positions[3u * v + 1u], positions[3u * v + 2u]);
    if o.info.x == 1u {
        // The proxy of a sphere is a polyhedron around the unit sphere.
        p = o.sphere.xyz + p * o.sphere.w;
    }
    return transform_point(o.world_from_object, p);
}

@vertex
fn vs(@builtin(vertex_index) vi: u32, @builtin(instance_index) ii: u32) -> VsOut {
    let object = instances[ii];
    let o = objects[object];
    let tri = vi / 3u;
    let p = vertex_world(o, indices[vi]);
    let q = p - view.origin.xyz;
    var out: VsOut;
    if view.info.y == 1.0 {
        out.clip = vec4<f32>(dot(q, view.right.xyz) * view.right.w, dot(q, view.up.xyz) * view.up.w, 0.5, 1.0);
    } else {
        // z = near, w = distance along forward: depth near / w, clipped
        // where w < near.
        out.clip = vec4<f32>(dot(q, view.right.xyz) * view.right.w, dot(q, view.up.xyz) * view.up.w, view.origin.w, dot(q, view.fwd.xyz));
    }
    out.world = p;
    out.object = object;
    out.triangle = tri;
    return out;
}

// The exact sphere of object `o` along the world ray (eye, d): the hit's
// distance along d (|d| = 1), negative for a miss.
fn sphere_along(o: Object, eye: vec3<f32>, d: vec3<f32>) -> f32 {
    var ro = eye;
    var rd = d;
    if o.info.z == 0u {
        ro = transform_point(o.object_from_world, eye);
        rd = transform_vector(o.object_from_world, d);
    }
    return sphere_hit(ro, rd, o.sphere.xyz, o.sphere.w);
}

struct GOut {
    @location(0) vis: vec2<u32>,
    @builtin(frag_depth) depth: f32,
}

@fragment
fn fs_gbuffer(in: VsOut) -> GOut {
    let o = objects[in.object];
    var depth = in.clip.z;
    if o.info.x == 1u {
        let d = camera_dir(frame, in.clip.xy);
        let t = sphere_along(o, frame.cam_origin.xyz, d);
        let along = t * dot3(d, frame.cam_f.xyz);
        if t <= 0.0 || along < frame.cam_origin.w {
            discard;
        }
        depth = frame.cam_origin.w / along;
    }
    var out: GOut;
    out.vis = vec2<u32>(in.object + 1u, in.triangle);
    out.depth = depth;
    return out;
}

@fragment
fn fs_shadow(in: VsOut) -> @builtin(frag_depth) f32 {
    // The triangle's normal from the derivatives of its plane's points
    // (either orientation), before any non-uniform branch.
    var n = cross(dpdx(in.world), dpdy(in.world));
    let o = objects[in.object];
    let ortho = view.info.y == 1.0;
    var p = in.world;
    if o.info.x == 1u {
        var eye = view.origin.xyz;
        var d = view.fwd.xyz;
        if ortho {
            eye = p - d * dot(p - view.origin.xyz, d);
        } else {
            d = normalize(p - eye);
        }
        let t = sphere_along(o, eye, d);
        if t <= 0.0 {
            discard;
        }
        p = eye + d * t;
        var po = p;
        if o.info.z == 0u {
            po = transform_point(o.object_from_world, p);
        }
        n = transform_vector(o.normal_from_object, po - o.sphere.xyz);
    }
    var dist = 0.0;
    var w = view.fwd.xyz;
    var texel = view.info.x;
    if ortho {
        dist = dot(p - view.origin.xyz, w);
    } else {
        dist = length(p - view.origin.xyz);
        w = (p - view.origin.xyz) / max(dist, 1e-30);
        texel = texel * dist;
    }
    let nn = normalize(n);
    var cos_theta = 1.0;
    if dot(nn, nn) > 0.5 {
        cos_theta = dot(nn, w);
    }
    let biased = dist + depth_bias(texel, cos_theta);
    // Depth 1 means "nothing": keep every surface just below it.
    return min(biased / view.fwd.w, 0.99999994);
}
