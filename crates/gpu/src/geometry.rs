//! The scene's geometry as the GPU reads it: every distinct mesh once
//! (positions, per-vertex normals and texture coordinates, indices into one
//! global vertex array), each object a record with its placement, and the
//! draw groups (one draw per distinct mesh, one instance per object using it).
//! Spheres are drawn as one shared proxy polyhedron that encloses the unit
//! sphere; the fragment shaders intersect the exact sphere.

use std::collections::HashMap;
use std::sync::Arc;

use glam::{DVec3, Vec3};
use lightmesh_core::accel::Placement;
use lightmesh_core::scene::{Filter, Scene, Shape, Texture, Wrap};
use lightmesh_core::shape::TriangleMesh;

use crate::layout;

/// One draw: a range of global triangles, instanced over a range of
/// [`SceneGeometry::instances`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DrawGroup {
    pub first_triangle: u32,
    pub triangles: u32,
    pub first_instance: u32,
    pub instances: u32,
}

/// What identifies the uploaded geometry: the meshes (by address and size)
/// and textures of a scene, in object order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Signature {
    shapes: Vec<(usize, usize, usize)>,
    textures: Vec<Option<usize>>,
}

impl Signature {
    pub fn of(scene: &Scene) -> Self {
        Self {
            shapes: scene
                .objects
                .iter()
                .map(|o| match &o.shape {
                    Shape::Mesh(m) => (Arc::as_ptr(m) as usize, m.positions.len(), m.indices.len()),
                    Shape::Sphere(_) => (0, 0, 0),
                })
                .collect(),
            textures: scene
                .materials
                .iter()
                .map(|m| m.albedo_texture.as_ref().map(|t| Arc::as_ptr(t) as usize))
                .collect(),
        }
    }
}

/// The static part of a scene on the GPU (meshes, textures, draw groups).
#[derive(Clone, Debug, Default)]
pub struct SceneGeometry {
    pub positions: Vec<f32>,
    /// Per vertex: normal (zero for meshes without), u, v (zero without).
    pub attributes: Vec<f32>,
    pub indices: Vec<u32>,
    /// Object indices, grouped by draw.
    pub instances: Vec<u32>,
    pub groups: Vec<DrawGroup>,
    /// Texels of every texture, rgb.
    pub texels: Vec<f32>,
    /// Per material: first texel, width, height of its texture.
    pub texture_of: Vec<Option<(u32, u32, u32)>>,
    pub signature: Signature,
    pub triangles: u64,
}

/// Subdivisions of the octahedron whose normalised vertices make the
/// sphere proxy (8 * 4^3 = 512 faces).
const PROXY_SUBDIVISIONS: u32 = 3;

/// A polyhedron that encloses the unit sphere: a subdivided octahedron whose
/// vertices are pushed out so that every face's plane is at distance >= 1.
pub fn sphere_proxy() -> TriangleMesh {
    let mut tris: Vec<[DVec3; 3]> = Vec::new();
    let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
    for sx in [1.0, -1.0] {
        for sy in [1.0, -1.0] {
            for sz in [1.0, -1.0] {
                tris.push([x * sx, y * sy, z * sz]);
            }
        }
    }
    for _ in 0..PROXY_SUBDIVISIONS {
        let mut next = Vec::with_capacity(tris.len() * 4);
        for [a, b, c] in tris {
            let (ab, bc, ca) = (
                (a + b).normalize(),
                (b + c).normalize(),
                (c + a).normalize(),
            );
            next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        tris = next;
    }
    // The nearest face plane to the centre sets the scale (with a margin for
    // the f32 rounding of the vertices and the transforms).
    let nearest = tris
        .iter()
        .map(|[a, b, c]| (b - a).cross(c - a).normalize().dot(*a).abs())
        .fold(f64::INFINITY, f64::min);
    let scale = 1.002 / nearest;
    let mut positions = Vec::new();
    let mut index: HashMap<[u64; 3], u32> = HashMap::new();
    let mut indices = Vec::new();
    for t in &tris {
        let mut tri = [0u32; 3];
        for (k, v) in t.iter().enumerate() {
            let key = v.to_array().map(f64::to_bits);
            tri[k] = *index.entry(key).or_insert_with(|| {
                positions.push((*v * scale).as_vec3());
                positions.len() as u32 - 1
            });
        }
        indices.push(tri);
    }
    TriangleMesh::new(positions, indices)
}

fn rows(m: glam::Mat3A, t: Vec3) -> [[f32; 4]; 3] {
    std::array::from_fn(|r| [m.x_axis[r], m.y_axis[r], m.z_axis[r], t[r]])
}

fn wrap_code(w: Wrap) -> u32 {
    match w {
        Wrap::Repeat => 0,
        Wrap::ClampToEdge => 1,
        Wrap::MirroredRepeat => 2,
    }
}

/// The record of object `i` of `scene` for the shaders.
pub fn object_record(scene: &Scene, i: usize) -> layout::Object {
    let o = &scene.objects[i];
    let p = Placement::new(o.world_from_object);
    let (kind, sphere) = match &o.shape {
        Shape::Mesh(_) => (0, [0.0; 4]),
        Shape::Sphere(s) => (1, [s.center.x, s.center.y, s.center.z, s.radius]),
    };
    layout::Object {
        world_from_object: rows(
            p.world_from_object.matrix3,
            p.world_from_object.translation.into(),
        ),
        object_from_world: rows(
            p.object_from_world.matrix3,
            p.object_from_world.translation.into(),
        ),
        normal_from_object: rows(p.normal_world_from_object, Vec3::ZERO),
        sphere,
        info: [kind, o.material, p.identity as u32, 0],
    }
}

/// The records of `scene`'s materials, textures placed as in `geometry`.
pub fn material_records(scene: &Scene, geometry: &SceneGeometry) -> Vec<layout::Material> {
    scene
        .materials
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let tex = match (
                geometry.texture_of.get(i).copied().flatten(),
                &m.albedo_texture,
            ) {
                (Some((first, w, h)), Some(t)) => [
                    first,
                    w,
                    h,
                    layout::TEX_ON
                        | wrap_code(t.wrap_u) << layout::TEX_WRAP_U_SHIFT
                        | wrap_code(t.wrap_v) << layout::TEX_WRAP_V_SHIFT
                        | if t.filter == Filter::Nearest {
                            layout::TEX_NEAREST
                        } else {
                            0
                        },
                ],
                _ => [0; 4],
            };
            layout::Material {
                albedo: [m.albedo.x, m.albedo.y, m.albedo.z, m.ks],
                params: [m.n, m.kr, 0.0, 0.0],
                tex,
            }
        })
        .collect()
}

impl SceneGeometry {
    /// Each of the scene's `objects` objects' first triangle in
    /// [`SceneGeometry::indices`] (its mesh's, or the sphere proxy's).
    pub fn first_triangles(&self, objects: usize) -> Vec<u32> {
        let mut first = vec![0; objects];
        for g in &self.groups {
            let range = g.first_instance as usize..(g.first_instance + g.instances) as usize;
            for &o in &self.instances[range] {
                first[o as usize] = g.first_triangle;
            }
        }
        first
    }

    /// Every distinct mesh of `scene` once, the sphere proxy if there are
    /// spheres, and the draw groups.
    pub fn build(scene: &Scene) -> Self {
        let mut g = SceneGeometry {
            signature: Signature::of(scene),
            ..Default::default()
        };
        // Distinct meshes in order of first use; spheres share the proxy.
        let mut mesh_of: HashMap<usize, usize> = HashMap::new();
        let mut meshes: Vec<(Option<Arc<TriangleMesh>>, Vec<u32>)> = Vec::new();
        let mut proxy_slot = None;
        for (i, o) in scene.objects.iter().enumerate() {
            let slot = match &o.shape {
                Shape::Mesh(m) => *mesh_of.entry(Arc::as_ptr(m) as usize).or_insert_with(|| {
                    meshes.push((Some(m.clone()), Vec::new()));
                    meshes.len() - 1
                }),
                Shape::Sphere(_) => *proxy_slot.get_or_insert_with(|| {
                    meshes.push((None, Vec::new()));
                    meshes.len() - 1
                }),
            };
            meshes[slot].1.push(i as u32);
        }
        let proxy = proxy_slot.map(|_| Arc::new(sphere_proxy()));
        for (mesh, objects) in &meshes {
            let m = mesh
                .as_ref()
                .or(proxy.as_ref())
                .expect("a mesh or the proxy");
            let base = (g.positions.len() / 3) as u32;
            let first_triangle = (g.indices.len() / 3) as u32;
            for (k, p) in m.positions.iter().enumerate() {
                g.positions.extend_from_slice(&p.to_array());
                let n = m.normals.as_ref().map_or(Vec3::ZERO, |n| n[k]);
                let uv = m.uvs.as_ref().map_or(glam::Vec2::ZERO, |t| t[k]);
                g.attributes.extend_from_slice(&[n.x, n.y, n.z, uv.x, uv.y]);
            }
            for t in &m.indices {
                g.indices.extend(t.iter().map(|&v| base + v));
            }
            g.groups.push(DrawGroup {
                first_triangle,
                triangles: m.indices.len() as u32,
                first_instance: g.instances.len() as u32,
                instances: objects.len() as u32,
            });
            g.instances.extend_from_slice(objects);
            g.triangles += m.indices.len() as u64 * objects.len() as u64;
        }
        // Textures, each image once (textures of one image share its texels).
        let mut placed: HashMap<usize, (u32, u32, u32)> = HashMap::new();
        for m in &scene.materials {
            let at = m.albedo_texture.as_ref().map(|t: &Arc<Texture>| {
                *placed.entry(t.texels.as_ptr() as usize).or_insert_with(|| {
                    let first = (g.texels.len() / 3) as u32;
                    for c in t.texels.iter() {
                        g.texels.extend_from_slice(&c.to_array());
                    }
                    (first, t.width, t.height)
                })
            });
            g.texture_of.push(at);
        }
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_proxy_encloses_the_unit_sphere_closely() {
        let m = sphere_proxy();
        assert_eq!(m.indices.len(), 512);
        for t in &m.indices {
            let [a, b, c] = [0, 1, 2].map(|k| m.positions[t[k] as usize]);
            let n = (b - a).cross(c - a).normalize();
            let d = n.dot(a).abs();
            assert!((1.0..1.1).contains(&d), "face plane at {d}");
        }
    }
}

/// One indirect draw: `wgpu::util::DrawIndirectArgs`'s layout.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct DrawArgs {
    pub vertex_count: u32,
    pub instance_count: u32,
    pub first_vertex: u32,
    pub first_instance: u32,
}

/// The draws of every view of a frame: per view a range of `draws`, whose
/// instances index `instances` (object ids).
#[derive(Clone, Debug, Default)]
pub struct DrawLists {
    pub instances: Vec<u32>,
    pub draws: Vec<DrawArgs>,
    /// Per view (six per light, then the camera): first draw and count.
    pub views: Vec<(u32, u32)>,
}

/// Whether the box `[lo, hi]` (relative to a light) can meet cube face `f`:
/// the face sees `s d_a >= |d_b|` and `s d_a >= |d_c|`; the box misses it
/// when one of those four planes has the whole box behind it.
pub fn box_meets_face(lo: Vec3, hi: Vec3, f: u32) -> bool {
    let a = (f / 2) as usize;
    let along = if f & 1 == 0 { hi[a] } else { -lo[a] };
    let (b, c) = ((a + 1) % 3, (a + 2) % 3);
    along - lo[b] >= 0.0 && along + hi[b] >= 0.0 && along - lo[c] >= 0.0 && along + hi[c] >= 0.0
}

impl DrawLists {
    /// Triangles drawn by the views before the last (the lights' maps).
    pub fn map_triangles(&self) -> u64 {
        let maps = &self.views[..self.views.len().saturating_sub(1)];
        maps.iter()
            .flat_map(|&(first, n)| &self.draws[first as usize..(first + n) as usize])
            .map(|d| (d.vertex_count / 3) as u64 * d.instance_count as u64)
            .sum()
    }

    /// The draws of the six faces of each light (a face keeps the objects
    /// whose world box can meet its frustum; a directional light's one map
    /// keeps all) and of the camera (all objects).
    pub fn build(scene: &Scene, geometry: &SceneGeometry) -> Self {
        let bounds: Vec<(Vec3, Vec3)> = scene
            .objects
            .iter()
            .map(|o| {
                let b = match &o.shape {
                    Shape::Mesh(m) => m.bounds(),
                    Shape::Sphere(s) => s.bounds(),
                }
                .transformed(&o.world_from_object);
                (b.min, b.max)
            })
            .collect();
        let mut out = DrawLists::default();
        let view = |out: &mut DrawLists, keep: &dyn Fn(usize) -> bool| {
            let first = out.draws.len() as u32;
            for g in &geometry.groups {
                let start = out.instances.len() as u32;
                let objects = &geometry.instances
                    [g.first_instance as usize..(g.first_instance + g.instances) as usize];
                out.instances
                    .extend(objects.iter().copied().filter(|&i| keep(i as usize)));
                let n = out.instances.len() as u32 - start;
                if n > 0 {
                    out.draws.push(DrawArgs {
                        vertex_count: 3 * g.triangles,
                        instance_count: n,
                        first_vertex: 3 * g.first_triangle,
                        first_instance: start,
                    });
                }
            }
            out.views.push((first, out.draws.len() as u32 - first));
        };
        for l in &scene.lights {
            for f in 0..6 {
                if l.is_directional() {
                    if f == 0 {
                        view(&mut out, &|_| true);
                    } else {
                        out.views.push((0, 0));
                    }
                    continue;
                }
                let p = l.position;
                view(&mut out, &|i| {
                    let (lo, hi) = bounds[i];
                    !(lo.is_finite() && hi.is_finite()) || box_meets_face(lo - p, hi - p, f)
                });
            }
        }
        view(&mut out, &|_| true);
        out
    }
}

#[cfg(test)]
mod cull_tests {
    use super::*;
    use crate::mirror::cube_texel;

    #[test]
    fn a_box_meets_exactly_the_faces_its_points_fall_in() {
        let mut rng = 1u64;
        let mut next = || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((rng >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        };
        for _ in 0..2000 {
            let c = Vec3::new(next(), next(), next()) * 3.0;
            let h = Vec3::new(next().abs(), next().abs(), next().abs()) * 0.5;
            let (lo, hi) = (c - h, c + h);
            // Faces of points sampled in the box: each must be kept.
            for k in 0..64 {
                let t = Vec3::new((k & 3) as f32, ((k >> 2) & 3) as f32, (k >> 4) as f32) / 3.0;
                let p = lo + (hi - lo) * t;
                if p == Vec3::ZERO {
                    continue;
                }
                let (_, _, f) = cube_texel(p, 64);
                assert!(
                    box_meets_face(lo, hi, f),
                    "box {lo}..{hi}, point {p} on face {f}"
                );
            }
        }
        // A box entirely on +x misses -x.
        assert!(!box_meets_face(
            Vec3::new(1.0, -0.5, -0.5),
            Vec3::new(2.0, 0.5, 0.5),
            1
        ));
        assert!(box_meets_face(
            Vec3::new(1.0, -0.5, -0.5),
            Vec3::new(2.0, 0.5, 0.5),
            0
        ));
    }
}
