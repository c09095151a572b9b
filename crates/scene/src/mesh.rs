//! Building triangle meshes in double precision: boxes in the vertex order of
//! the reference scenes, rectangles, closed cylinders. Geometry is computed in
//! `f64` and rounded to the core's `f32` once, in [`MeshBuilder::build`].

use lightmesh_core::glam::{DAffine3, DMat3, DQuat, DVec3};
use lightmesh_core::shape::TriangleMesh;

/// The 12 triangles of a box over its 8 corners, corner `4 ix + 2 iy + iz`
/// lying at `center + (±hx, ±hy, ±hz)` (`i = 0` for minus, `1` for plus):
/// the layout of the boxes in `assets/reference/scenes/*.json`.
pub const BOX_TRIANGLES: [[u32; 3]; 12] = [
    [0, 1, 3],
    [0, 3, 2],
    [4, 6, 7],
    [4, 7, 5],
    [0, 4, 5],
    [0, 5, 1],
    [2, 3, 7],
    [2, 7, 6],
    [0, 2, 6],
    [0, 6, 4],
    [1, 5, 7],
    [1, 7, 3],
];

/// An indexed triangle mesh under construction, in `f64`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshBuilder {
    pub positions: Vec<DVec3>,
    pub indices: Vec<[u32; 3]>,
}

impl MeshBuilder {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn triangle_count(&self) -> usize {
        self.indices.len()
    }

    /// Adds a vertex and returns its index.
    pub fn vertex(&mut self, p: DVec3) -> u32 {
        self.positions.push(p);
        (self.positions.len() - 1) as u32
    }

    /// A quadrilateral `v0 v1 v2 v3` as the triangles `(v0, v1, v2)`, `(v0, v2, v3)`.
    pub fn quad(&mut self, v: [DVec3; 4]) {
        let b = self.positions.len() as u32;
        self.positions.extend_from_slice(&v);
        self.indices.push([b, b + 1, b + 2]);
        self.indices.push([b, b + 2, b + 3]);
    }

    /// An axis-aligned box, 8 corners and [`BOX_TRIANGLES`].
    pub fn add_box(&mut self, center: DVec3, half_extents: DVec3) {
        self.add_oriented_box(center, half_extents, DMat3::IDENTITY);
    }

    /// A box whose corner `k` lies at `center + rotation * (±hx, ±hy, ±hz)`
    /// (see [`BOX_TRIANGLES`] for the order). `rotation` may be any matrix;
    /// its columns are the box's axes scaled by nothing.
    pub fn add_oriented_box(&mut self, center: DVec3, half_extents: DVec3, rotation: DMat3) {
        let b = self.positions.len() as u32;
        for k in 0..8 {
            let s = DVec3::new(
                if k & 4 != 0 { 1.0 } else { -1.0 },
                if k & 2 != 0 { 1.0 } else { -1.0 },
                if k & 1 != 0 { 1.0 } else { -1.0 },
            );
            self.positions.push(center + rotation * (s * half_extents));
        }
        self.indices
            .extend(BOX_TRIANGLES.iter().map(|t| t.map(|i| i + b)));
    }

    /// A rectangle of `size = (sx, sz)` centred at `center`, in the plane
    /// through it with normal `normal`: laid out in the xz-plane with corners
    /// `(-x,-z) (-x,+z) (+x,+z) (+x,-z)` and turned by the shortest rotation
    /// taking +Y to `normal` (which must not be zero).
    pub fn add_rectangle(&mut self, center: DVec3, size: [f64; 2], normal: DVec3) {
        let rot = DQuat::from_rotation_arc(DVec3::Y, normal.normalize());
        let (hx, hz) = (size[0] * 0.5, size[1] * 0.5);
        self.quad(
            [(-hx, -hz), (-hx, hz), (hx, hz), (hx, -hz)]
                .map(|(x, z)| center + rot * DVec3::new(x, 0.0, z)),
        );
    }

    /// A closed cylinder from `base` to `base + axis` (sides and two fan caps),
    /// `segments` (at least 3) around.
    pub fn add_cylinder(&mut self, base: DVec3, axis: DVec3, radius: f64, segments: u32) {
        let n = segments.max(3);
        let dir = axis.normalize();
        let u = dir.any_orthonormal_vector();
        let v = dir.cross(u);
        let b = self.positions.len() as u32;
        for k in 0..n {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            let off = (u * a.cos() + v * a.sin()) * radius;
            self.positions.push(base + off);
            self.positions.push(base + axis + off);
        }
        let bot = |k: u32| b + 2 * (k % n);
        let top = |k: u32| b + 2 * (k % n) + 1;
        for k in 0..n {
            self.indices.push([bot(k), bot(k + 1), top(k + 1)]);
            self.indices.push([bot(k), top(k + 1), top(k)]);
        }
        for k in 1..n - 1 {
            self.indices.push([bot(0), bot(k + 1), bot(k)]);
            self.indices.push([top(0), top(k), top(k + 1)]);
        }
    }

    /// Appends `other` with its vertices moved by `m`.
    pub fn append_transformed(&mut self, other: &MeshBuilder, m: DAffine3) {
        let b = self.positions.len() as u32;
        self.positions
            .extend(other.positions.iter().map(|&p| m.transform_point3(p)));
        self.indices
            .extend(other.indices.iter().map(|t| t.map(|i| i + b)));
    }

    /// Rounds to the core's single-precision mesh (no per-vertex normals).
    pub fn build(&self) -> TriangleMesh {
        TriangleMesh::new(
            self.positions.iter().map(|p| p.as_vec3()).collect(),
            self.indices.clone(),
        )
    }
}

/// An axis-aligned box as a mesh of 8 vertices and 12 triangles.
pub fn box_mesh(center: DVec3, half_extents: DVec3) -> TriangleMesh {
    let mut m = MeshBuilder::new();
    m.add_box(center, half_extents);
    m.build()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_corners_follow_the_reference_order() {
        let mut m = MeshBuilder::new();
        m.add_box(DVec3::new(2.15, 0.75, -1.65), DVec3::splat(0.75));
        assert_eq!(m.positions.len(), 8);
        assert!((m.positions[0] - DVec3::new(1.4, 0.0, -2.4)).length() < 1e-12);
        assert!((m.positions[3] - DVec3::new(1.4, 1.5, -0.9)).length() < 1e-12);
        assert!((m.positions[4] - DVec3::new(2.9, 0.0, -2.4)).length() < 1e-12);
        assert_eq!(m.indices, BOX_TRIANGLES.to_vec());
    }

    #[test]
    fn rectangle_with_up_normal_matches_the_reference_ground() {
        let mut m = MeshBuilder::new();
        m.add_rectangle(DVec3::ZERO, [100.0, 100.0], DVec3::Y);
        let expect = [
            DVec3::new(-50.0, 0.0, -50.0),
            DVec3::new(-50.0, 0.0, 50.0),
            DVec3::new(50.0, 0.0, 50.0),
            DVec3::new(50.0, 0.0, -50.0),
        ];
        for (p, e) in m.positions.iter().zip(expect) {
            assert!((*p - e).length() < 1e-12, "{p} != {e}");
        }
        assert_eq!(m.indices, vec![[0, 1, 2], [0, 2, 3]]);
        // A downward normal flips the plane over without degenerating.
        let mut m = MeshBuilder::new();
        m.add_rectangle(DVec3::ZERO, [2.0, 2.0], -DVec3::Y);
        assert!(
            m.positions
                .iter()
                .all(|p| p.y.abs() < 1e-12 && p.is_finite())
        );
    }

    #[test]
    fn cylinder_is_closed() {
        let mut m = MeshBuilder::new();
        m.add_cylinder(DVec3::ZERO, DVec3::new(0.0, 2.0, 0.0), 0.5, 16);
        assert_eq!(m.triangle_count(), 2 * 16 + 2 * 14);
        // Every edge is shared by exactly two triangles.
        let mut edges = std::collections::HashMap::new();
        for t in &m.indices {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        assert!(edges.values().all(|&c| c == 2));
        for p in &m.positions {
            assert!(((p.x * p.x + p.z * p.z).sqrt() - 0.5).abs() < 1e-12);
        }
    }
}
