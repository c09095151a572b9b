//! Helpers shared by the integration tests: a small deterministic RNG, scene
//! builders and closed tessellated meshes.
//!
//! Each test module uses only some of these.
#![allow(dead_code)]

use std::collections::HashMap;
use std::f32::consts::TAU;
use std::sync::Arc;

use lightmesh_core::glam::Quat;
use lightmesh_core::prelude::*;

/// The core's SplitMix64 with the helpers the tests use.
pub struct Rng(lightmesh_core::rng::SplitMix64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(lightmesh_core::rng::SplitMix64::new(
            seed ^ 0x5DEE_CE66_D1CE_4E5B,
        ))
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in `[0, 1)`.
    pub fn f32(&mut self) -> f32 {
        self.0.f32()
    }

    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }

    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    pub fn chance(&mut self, p: f32) -> bool {
        self.f32() < p
    }

    /// Uniform on the unit sphere.
    pub fn unit_vector(&mut self) -> Vec3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, TAU);
        let s = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(s * phi.cos(), s * phi.sin(), z)
    }

    pub fn vec_range(&mut self, lo: f32, hi: f32) -> Vec3 {
        Vec3::new(self.range(lo, hi), self.range(lo, hi), self.range(lo, hi))
    }

    pub fn in_box(&mut self, b: Aabb) -> Vec3 {
        Vec3::new(
            self.range(b.min.x, b.max.x),
            self.range(b.min.y, b.max.y),
            self.range(b.min.z, b.max.z),
        )
    }

    pub fn rotation(&mut self) -> Quat {
        Quat::from_axis_angle(self.unit_vector(), self.range(0.0, TAU))
    }

    /// A rotation, a non-uniform scale in `[lo, hi]` per axis and a translation
    /// of up to `reach` per axis.
    pub fn transform(&mut self, lo: f32, hi: f32, reach: f32) -> Affine3A {
        Affine3A::from_scale_rotation_translation(
            self.vec_range(lo, hi),
            self.rotation(),
            self.vec_range(-reach, reach),
        )
    }
}

pub fn camera() -> Camera {
    Camera {
        position: Vec3::new(0.0, 0.0, 10.0),
        look_at: Vec3::ZERO,
        up: Vec3::Y,
        hfov_deg: 60.0,
        width: 8,
        height: 6,
    }
}

pub fn scene(objects: Vec<Object>, materials: Vec<Material>, lights: Vec<Light>) -> Scene {
    Scene {
        name: "test".into(),
        camera: camera(),
        background: Vec3::ZERO,
        max_depth: 5,
        materials,
        objects,
        lights,
        soft_light_radius: None,
        light_mesh: Default::default(),
    }
}

/// A scene of objects that all use one white diffuse material, without lights.
pub fn geometry_scene(objects: Vec<Object>) -> Scene {
    scene(objects, vec![Material::diffuse("white", Vec3::ONE)], vec![])
}

pub fn mesh_object(name: &str, mesh: &Arc<TriangleMesh>, material: u32, xf: Affine3A) -> Object {
    Object {
        name: name.into(),
        shape: Shape::Mesh(mesh.clone()),
        material,
        world_from_object: xf,
    }
}

pub fn sphere_object(name: &str, center: Vec3, radius: f32, material: u32, xf: Affine3A) -> Object {
    Object {
        name: name.into(),
        shape: Shape::Sphere(Sphere { center, radius }),
        material,
        world_from_object: xf,
    }
}

pub fn light(position: Vec3, intensity: f32) -> Light {
    Light {
        kind: LightKind::Point,
        range: None,
        radius: None,
        position,
        color: Vec3::ONE,
        intensity,
    }
}

/// `n` independent triangles with centres uniform in `[-reach, reach]^3` and
/// vertices up to `size` from the centre.
pub fn triangle_soup(rng: &mut Rng, n: usize, reach: f32, size: f32) -> TriangleMesh {
    let mut positions = Vec::with_capacity(3 * n);
    let mut indices = Vec::with_capacity(n);
    for k in 0..n as u32 {
        let c = rng.vec_range(-reach, reach);
        let s = size * rng.range(0.05, 1.0);
        for _ in 0..3 {
            positions.push(c + rng.unit_vector() * s);
        }
        indices.push([3 * k, 3 * k + 1, 3 * k + 2]);
    }
    TriangleMesh::new(positions, indices)
}

/// The quad `a b c d` as two triangles.
pub fn quad(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> TriangleMesh {
    TriangleMesh::new(vec![a, b, c, d], vec![[0, 1, 2], [0, 2, 3]])
}

/// The square `y = height`, `x, z` in `[-half, half]`.
pub fn floor(half: f32, height: f32) -> TriangleMesh {
    quad(
        Vec3::new(-half, height, -half),
        Vec3::new(-half, height, half),
        Vec3::new(half, height, half),
        Vec3::new(half, height, -half),
    )
}

/// Unit icosphere (radius 1, centred at the origin) with shared vertices: a
/// closed mesh of `20 * 4^subdivisions` triangles.
pub fn icosphere(subdivisions: u32) -> TriangleMesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut positions: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut indices: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut midpoint = |a: u32, b: u32, positions: &mut Vec<Vec3>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push(((positions[a as usize] + positions[b as usize]) * 0.5).normalize());
                positions.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(indices.len() * 4);
        for [a, b, c] in indices {
            let ab = midpoint(a, b, &mut positions);
            let bc = midpoint(b, c, &mut positions);
            let ca = midpoint(c, a, &mut positions);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        indices = next;
    }
    TriangleMesh::new(positions, indices)
}

/// The cube `[-1, 1]^3` with each face cut into an `n x n` grid of quads (two
/// triangles each), vertices shared along the cube's edges: a closed mesh of
/// `12 n^2` triangles.
pub fn subdivided_cube(n: u32) -> TriangleMesh {
    let mut positions = Vec::new();
    let mut index_of: HashMap<[u32; 3], u32> = HashMap::new();
    let mut indices = Vec::new();
    let coord = |i: u32| -1.0 + 2.0 * i as f32 / n as f32;
    for axis in 0..3 {
        for side in [-1.0f32, 1.0] {
            let (u_axis, v_axis) = ((axis + 1) % 3, (axis + 2) % 3);
            let mut vertex = |i: u32, j: u32| -> u32 {
                let mut p = Vec3::ZERO;
                p[axis] = side;
                p[u_axis] = coord(i);
                p[v_axis] = coord(j);
                let key = p.to_array().map(f32::to_bits);
                *index_of.entry(key).or_insert_with(|| {
                    positions.push(p);
                    positions.len() as u32 - 1
                })
            };
            for i in 0..n {
                for j in 0..n {
                    let a = vertex(i, j);
                    let b = vertex(i + 1, j);
                    let c = vertex(i + 1, j + 1);
                    let d = vertex(i, j + 1);
                    indices.push([a, b, c]);
                    indices.push([a, c, d]);
                }
            }
        }
    }
    TriangleMesh::new(positions, indices)
}

/// Whether every edge of `mesh` is shared by exactly two triangles.
pub fn is_closed(mesh: &TriangleMesh) -> bool {
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    for &[a, b, c] in &mesh.indices {
        for (p, q) in [(a, b), (b, c), (c, a)] {
            *edges.entry((p.min(q), p.max(q))).or_default() += 1;
        }
    }
    edges.values().all(|&n| n == 2)
}

/// `scene` with its camera at `width x height`: renders take their size
/// from the camera.
pub fn sized(mut scene: Scene, width: u32, height: u32) -> Scene {
    scene.camera.width = width;
    scene.camera.height = height;
    scene
}
