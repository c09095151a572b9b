//! The per-frame records the shaders read: the lights with their depth-map
//! views and the camera's view, and the light mesh's levels.

use glam::Vec3;
use lightmesh_core::lightmesh::Lattice;
use lightmesh_core::scene::{LightKind, Scene};

use super::{CAMERA_NEAR, LIGHT_NEAR};
use crate::layout;
use crate::mirror::face_basis;

pub(super) fn v4(v: Vec3, w: f32) -> [f32; 4] {
    [v.x, v.y, v.z, w]
}

/// The light records and the six views per light (a directional light's
/// orthographic map at `6 i`), then the camera's view.
pub(super) fn light_views(
    scene: &Scene,
    res: u32,
    width: u32,
    height: u32,
) -> (Vec<layout::Light>, Vec<layout::View>) {
    let bounds = scene.bounds();
    let corners: Vec<Vec3> = if bounds.is_empty() {
        vec![Vec3::ZERO]
    } else {
        (0..8)
            .map(|k| {
                Vec3::new(
                    if k & 1 == 0 {
                        bounds.min.x
                    } else {
                        bounds.max.x
                    },
                    if k & 2 == 0 {
                        bounds.min.y
                    } else {
                        bounds.max.y
                    },
                    if k & 4 == 0 {
                        bounds.min.z
                    } else {
                        bounds.max.z
                    },
                )
            })
            .collect()
    };
    let mut lights = Vec::new();
    let mut views = Vec::new();
    let radii = scene.light_radii();
    for (l, &radius) in scene.lights.iter().zip(&radii) {
        let (scale, offset) = l.cone();
        let (origin, pw, kind) = match l.kind {
            LightKind::Directional { direction } => (-direction, 0.0, 2),
            LightKind::Spot { .. } => (l.position, 1.0, 1),
            LightKind::Point => (l.position, 1.0, 0),
        };
        lights.push(layout::Light {
            origin: v4(origin, pw),
            color: v4(l.color, l.intensity),
            spot: v4(l.direction(), scale),
            extra: [offset, l.range.map_or(0.0, |r| 1.0 / (r * r)), radius, 0.0],
            info: [kind, 0, 0, 0],
        });
        match l.kind {
            LightKind::Directional { direction } => {
                // An orthographic map over the scene's bounds, looking along
                // the light's direction from a plane before all of them.
                let fwd = direction.normalize();
                let right = fwd.any_orthonormal_vector();
                let up = fwd.cross(right);
                let center = if bounds.is_empty() {
                    Vec3::ZERO
                } else {
                    (bounds.min + bounds.max) * 0.5
                };
                let (mut hw, mut hh, mut hd) = (0.0f32, 0.0f32, 0.0f32);
                for c in &corners {
                    let q = *c - center;
                    hw = hw.max(q.dot(right).abs());
                    hh = hh.max(q.dot(up).abs());
                    hd = hd.max(q.dot(fwd).abs());
                }
                let (hw, hh) = (hw.max(1e-6) * 1.01, hh.max(1e-6) * 1.01);
                let hd = hd.max(1e-6) * 1.01;
                let texel = 2.0 * hw.max(hh) / res as f32;
                let origin = center - fwd * (hd + texel);
                let far = 2.0 * (hd + texel);
                views.push(layout::View {
                    origin: v4(origin, 0.0),
                    fwd: v4(fwd, far),
                    right: v4(right, 1.0 / hw),
                    up: v4(up, 1.0 / hh),
                    info: [texel, 1.0, 1.0, res as f32],
                });
                views.extend(std::iter::repeat_n(views[views.len() - 1], 5));
            }
            _ => {
                let far = corners
                    .iter()
                    .map(|c| (*c - l.position).length())
                    .fold(0.0f32, f32::max)
                    .max(1e-6)
                    * 1.01;
                for f in 0..6 {
                    let (fwd, right, up) = face_basis(f);
                    views.push(layout::View {
                        origin: v4(l.position, far * LIGHT_NEAR),
                        fwd: v4(fwd, far),
                        right: v4(right, 1.0),
                        up: v4(up, 1.0),
                        info: [2.0 / res as f32, 0.0, 1.0, res as f32],
                    });
                }
            }
        }
    }
    // The camera, exactly the CPU's frame at this resolution.
    let mut camera = scene.camera.clone();
    camera.width = width;
    camera.height = height;
    let fr = camera.frame();
    let reach = corners
        .iter()
        .map(|c| (*c - fr.origin).length())
        .fold(0.0f32, f32::max);
    let near = (reach * CAMERA_NEAR).max(1e-30);
    views.push(layout::View {
        origin: v4(fr.origin, near),
        fwd: v4(fr.f, 0.0),
        right: v4(fr.r, 1.0 / fr.t),
        up: v4(fr.u, 1.0 / fr.tv),
        info: [0.0, 0.0, 0.0, 0.0],
    });
    (lights, views)
}

/// The mesh's levels as records, with their brick tables laid end to end.
pub(super) fn level_records(lattice: &Lattice) -> (Vec<layout::Level>, u64) {
    let mut entries = 0u64;
    let records = lattice
        .levels()
        .iter()
        .map(|l| {
            let dims = l.dims();
            let bricks = dims.map(|d| d.div_ceil(4));
            let first = entries;
            entries += bricks.iter().map(|&b| b as u64).product::<u64>();
            layout::Level {
                origin: v4(l.point([0, 0, 0]), l.params.step),
                params: [1.0 / l.params.step, l.params.radius, 0.0, 0.0],
                dims: [dims[0], dims[1], dims[2], first.min(u32::MAX as u64) as u32],
                bricks: [bricks[0], bricks[1], bricks[2], 0],
                bounds_min: v4(l.bounds.min, 0.0),
                bounds_max: v4(l.bounds.max, 0.0),
            }
        })
        .collect();
    (records, entries)
}
