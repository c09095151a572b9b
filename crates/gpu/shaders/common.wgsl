// Shared by every pipeline of lightmesh-gpu: the layout structs (each mirrored
// by the `#[repr(C)]` struct of the same name in src/layout.rs, checked by a
// test), and the pure functions both the raster and the compute passes use.
// The Rust mirrors of these functions live in src/mirror.rs.

// The frame: the camera of `crates/core/src/camera.rs` (its `CameraFrame`),
// the image and the mesh's sizes.
struct Frame {
    // Camera position; w: near plane of the G-buffer's projection.
    cam_origin: vec4<f32>,
    // Camera basis f, r, u; f.w = t = tan(hfov / 2), r.w = tv = t H / W.
    cam_f: vec4<f32>,
    cam_r: vec4<f32>,
    cam_u: vec4<f32>,
    // Radiance of rays that leave the scene.
    background: vec4<f32>,
    // Width, height, lights, mask words (ceil(lights / 32)).
    size: vec4<u32>,
    // Mesh levels, brick capacity of the pool, fallback capacity, mode
    // (0: LMM1, 1: formula (1) with cube-map shadows everywhere, 2: LMM1
    // with masks and fallback points by rays).
    mesh: vec4<u32>,
    // Cube-map resolution, lights per batch, shading points per pixel (the
    // scene's max depth where a material reflects, else 1), step 3 (1: LMM).
    cube: vec4<u32>,
    // The reference method (RRTA's pass with sphere lights): on (1), the
    // sample grid's columns and rows (`reference::sample_grid`), 0.
    reference: vec4<u32>,
    // Masks carried from the last frame (masks by rays): the bricks kept
    // (pool slots below it; this frame's start after them), the swept boxes
    // of `changes`, 0, 0.
    carry: vec4<u32>,
}

// One scene object (an instance): its placement as rows of 3x4 matrices.
struct Object {
    world_from_object: array<vec4<f32>, 3>,
    object_from_world: array<vec4<f32>, 3>,
    // Rows of the inverse transpose of the linear part (w unused).
    normal_from_object: array<vec4<f32>, 3>,
    // A sphere's centre and radius in object space.
    sphere: vec4<f32>,
    // Kind (0 mesh, 1 sphere), material, identity placement (1), 0.
    info: vec4<u32>,
}

// The Whitted material; tex: first texel, width, height, flags
// (bit 0: textured, bits 1-2: wrap u, bits 3-4: wrap v, bit 5: nearest).
struct Material {
    // rgb: albedo, w: ks.
    albedo: vec4<f32>,
    // x: Phong exponent n, y: kr.
    params: vec4<f32>,
    tex: vec4<u32>,
}

// A light as `light_term` needs it.
struct Light {
    // xyz: position, or minus the direction of a directional light;
    // w: 1 for a point or spot light, 0 for a directional one.
    origin: vec4<f32>,
    // rgb: colour, w: intensity.
    color: vec4<f32>,
    // xyz: spot direction (zero for a point light), w: cone scale.
    spot: vec4<f32>,
    // x: cone offset, y: 1 / range^2 (0: no range), z: the sphere's radius
    // (`Scene::light_radii`, for the reference method).
    extra: vec4<f32>,
    // Kind (0 point, 1 spot, 2 directional), 0, 0, 0.
    info: vec4<u32>,
}

// One level of the light mesh: the lattice origin + h (i, j, k) of
// `lightmesh::Level`, and where its brick table starts.
struct Level {
    // xyz: lattice origin (point (0, 0, 0)), w: step h.
    origin: vec4<f32>,
    // x: 1 / h (as the CPU computes it), y: radius r = h kI.
    params: vec4<f32>,
    // xyz: lattice points per axis, w: first entry of its brick table.
    dims: vec4<u32>,
    // xyz: bricks per axis (ceil(dims / 4)).
    bricks: vec4<u32>,
    // Where the level applies (`Level::bounds`).
    bounds_min: vec4<f32>,
    bounds_max: vec4<f32>,
}

// A view to rasterise: the camera, a cube-map face of a light, or the
// orthographic map of a directional light.
struct View {
    // xyz: eye (camera, light, or the ortho map's plane centre), w: near.
    origin: vec4<f32>,
    // xyz: forward, w: far (depth 1 of the map; unused by the camera).
    fwd: vec4<f32>,
    // xyz: right, w: NDC x scale.
    right: vec4<f32>,
    // xyz: up, w: NDC y scale.
    up: vec4<f32>,
    // x: texel size factor (perspective: world texel per unit distance,
    // 2 / res; ortho: the texel's world size), y: 1 for orthographic,
    // z: 1 for a shadow map (0: the camera), w: resolution.
    info: vec4<f32>,
}

// One batch of the mesh fill: the lights whose maps are in the depth array.
struct Batch {
    // First light, lights in the batch, mask word, first bit in the word.
    lights: vec4<u32>,
}

const PI: f32 = 3.1415927;
const F32_MAX: f32 = 3.40282347e38;
const F32_EPSILON: f32 = 1.1920929e-7;
const NONE: u32 = 0xffffffffu;

// Bias policy of the depth maps (docs/GPU.md): the stored distance is the
// surface's plus `texel * (BIAS_SLOPE * min(tan(theta), BIAS_TAN_MAX) +
// BIAS_CONST)`, where `texel` is a texel's world size at that distance and
// theta the angle between the surface's normal and the direction to the light.
const BIAS_SLOPE: f32 = 1.0;
const BIAS_CONST: f32 = 0.1;
const BIAS_TAN_MAX: f32 = 10.0;

// glam's `normalize`: v * (1 / |v|), |v| summed left to right.
fn normalize_cpu(v: vec3<f32>) -> vec3<f32> {
    let len2 = v.x * v.x + v.y * v.y + v.z * v.z;
    return v * (1.0 / sqrt(len2));
}

// glam's `normalize_or_zero`.
fn normalize_or_zero(v: vec3<f32>) -> vec3<f32> {
    let rcp = 1.0 / sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
    if rcp > 0.0 && rcp < F32_MAX {
        return v * rcp;
    }
    return vec3<f32>(0.0);
}

fn dot3(a: vec3<f32>, b: vec3<f32>) -> f32 {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

fn transform_point(m: array<vec4<f32>, 3>, p: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(
        dot3(m[0].xyz, p) + m[0].w,
        dot3(m[1].xyz, p) + m[1].w,
        dot3(m[2].xyz, p) + m[2].w,
    );
}

fn transform_vector(m: array<vec4<f32>, 3>, v: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot3(m[0].xyz, v), dot3(m[1].xyz, v), dot3(m[2].xyz, v));
}

// The camera ray through the pixel whose centre is `centre` (i + 1/2,
// j + 1/2): `CameraFrame::ray` at sub-pixel offset (1/2, 1/2).
fn camera_dir(frame: Frame, centre: vec2<f32>) -> vec3<f32> {
    let x = 2.0 * centre.x / f32(frame.size.x) - 1.0;
    let y = 1.0 - 2.0 * centre.y / f32(frame.size.y);
    return normalize_cpu(frame.cam_f.xyz + frame.cam_r.xyz * (x * frame.cam_f.w) + frame.cam_u.xyz * (y * frame.cam_r.w));
}

// Both roots of the ray's meeting with a sphere, nearer first (-1, -1 on a
// miss): `Sphere::intersect`'s arithmetic.
fn sphere_hit_both(o: vec3<f32>, d: vec3<f32>, center: vec3<f32>, radius: f32) -> vec2<f32> {
    let oc = o - center;
    let a = dot3(d, d);
    let b = dot3(oc, d);
    let perp = oc - d * (b / a);
    let disc = a * (radius * radius - dot3(perp, perp));
    if disc < 0.0 {
        return vec2<f32>(-1.0);
    }
    let c = dot3(oc, oc) - radius * radius;
    let q = -b - select(sqrt(disc), -sqrt(disc), b < 0.0);
    let t0 = c / q;
    let t1 = q / a;
    return select(vec2<f32>(t0, t1), vec2<f32>(t1, t0), t0 > t1);
}

// `Sphere::intersect` with t_max = infinity; a negative result is a miss.
fn sphere_hit(o: vec3<f32>, d: vec3<f32>, center: vec3<f32>, radius: f32) -> f32 {
    let t = sphere_hit_both(o, d, center, radius);
    if t.x > 0.0 {
        return t.x;
    }
    if t.y > 0.0 {
        return t.y;
    }
    return -1.0;
}

// Forward, right and up of cube face `f` (+x, -x, +y, -y, +z, -z):
// `mirror::face_basis`.
fn face_fwd(f: u32) -> vec3<f32> {
    var v = vec3<f32>(0.0);
    v[f / 2u] = select(1.0, -1.0, (f & 1u) == 1u);
    return v;
}

fn face_right(f: u32) -> vec3<f32> {
    var v = vec3<f32>(0.0);
    v[(f / 2u + 1u) % 3u] = 1.0;
    return v;
}

fn face_up(f: u32) -> vec3<f32> {
    let fw = face_fwd(f);
    let r = face_right(f);
    return cross(fw, r);
}

// The face and texel of the cube map of resolution `res` that direction `d`
// (not zero) falls in: `mirror::cube_texel`.
fn cube_texel(d: vec3<f32>, res: u32) -> vec3<u32> {
    let a = abs(d);
    var axis = 2u;
    if a.x >= a.y && a.x >= a.z {
        axis = 0u;
    } else if a.y >= a.z {
        axis = 1u;
    }
    let f = axis * 2u + select(0u, 1u, d[axis] < 0.0);
    let w = dot3(d, face_fwd(f));
    let u = dot3(d, face_right(f)) / w;
    let v = dot3(d, face_up(f)) / w;
    let n = f32(res);
    let tx = u32(clamp(floor((u * 0.5 + 0.5) * n), 0.0, n - 1.0));
    let ty = u32(clamp(floor((0.5 - v * 0.5) * n), 0.0, n - 1.0));
    return vec3<u32>(tx, ty, f);
}

// Distance a depth map adds to a surface at distance `dist` whose normal
// makes cos_theta with the direction to the light: the bias policy.
fn depth_bias(texel: f32, cos_theta: f32) -> f32 {
    let c = max(abs(cos_theta), 1e-6);
    let tan_theta = sqrt(max(1.0 - c * c, 0.0)) / c;
    return texel * (BIAS_SLOPE * min(tan_theta, BIAS_TAN_MAX) + BIAS_CONST);
}
