//! The built-in scenes, generated in code: the three reference scenes of
//! `assets/reference/scenes/README.md` (`base`, `many`, `leaves`), equal within `f32`
//! rounding to the JSON beside it, and the procedural [`street`](crate::street::street()).
//!
//! Geometry is computed in `f64`, as the README prescribes, and rounded to
//! `f32` once. Materials are listed sorted by name, as the file loaders list
//! them.

use std::collections::HashMap;
use std::sync::Arc;

use lightmesh_core::camera::Camera;
use lightmesh_core::glam::{Affine3A, DMat3, DVec3, Vec3};
use lightmesh_core::scene::{Light, LightKind, Material, Object, Scene, Shape};
use lightmesh_core::shape::Sphere;

use crate::mesh::MeshBuilder;

/// Objects and lights gathered by name, for a [`Scene`] with its materials
/// sorted by name.
pub(crate) struct Parts {
    pub materials: Vec<Material>,
    pub objects: Vec<(String, Shape, &'static str, Affine3A)>,
    pub lights: Vec<Light>,
}

impl Parts {
    pub fn new(materials: Vec<Material>) -> Self {
        Self {
            materials,
            objects: Vec::new(),
            lights: Vec::new(),
        }
    }

    pub fn add(&mut self, name: impl Into<String>, shape: Shape, material: &'static str) {
        self.add_placed(name, shape, material, Affine3A::IDENTITY);
    }

    pub fn add_placed(
        &mut self,
        name: impl Into<String>,
        shape: Shape,
        material: &'static str,
        world_from_object: Affine3A,
    ) {
        self.objects
            .push((name.into(), shape, material, world_from_object));
    }

    pub fn finish(
        mut self,
        name: &str,
        camera: Camera,
        background: Vec3,
        soft_light_radius: Option<f32>,
    ) -> Scene {
        self.materials.sort_by(|a, b| a.name.cmp(&b.name));
        let ids: HashMap<&str, u32> = self
            .materials
            .iter()
            .enumerate()
            .map(|(i, m)| (m.name.as_str(), i as u32))
            .collect();
        let objects = self
            .objects
            .into_iter()
            .map(|(name, shape, material, world_from_object)| Object {
                name,
                shape,
                material: *ids.get(material).unwrap_or_else(|| {
                    panic!("built-in scene names an unknown material {material:?}")
                }),
                world_from_object,
            })
            .collect();
        Scene {
            name: name.to_string(),
            camera,
            background,
            max_depth: 5,
            materials: self.materials,
            objects,
            lights: self.lights,
            soft_light_radius,
            light_mesh: Default::default(),
        }
    }
}

pub(crate) fn material(name: &str, albedo: [f32; 3], ks: f32, n: f32, kr: f32) -> Material {
    Material {
        albedo_texture: None,
        name: name.to_string(),
        albedo: Vec3::from_array(albedo),
        ks,
        n,
        kr,
    }
}

/// The eight materials of the reference scenes (README section 2).
fn reference_materials() -> Vec<Material> {
    vec![
        material("ground", [0.75, 0.75, 0.75], 0.0, 1.0, 0.0),
        material("mirror", [0.10, 0.10, 0.10], 0.6, 100.0, 0.8),
        material("red", [0.80, 0.12, 0.10], 0.4, 40.0, 0.0),
        material("blue", [0.12, 0.25, 0.80], 0.4, 40.0, 0.0),
        material("green", [0.20, 0.65, 0.25], 0.2, 20.0, 0.0),
        material("yellow", [0.80, 0.70, 0.20], 0.2, 20.0, 0.0),
        material("trunk", [0.35, 0.22, 0.12], 0.0, 1.0, 0.0),
        material("leaf", [0.25, 0.60, 0.15], 0.0, 1.0, 0.0),
    ]
}

fn reference_camera(position: Vec3, look_at: Vec3) -> Camera {
    Camera {
        position,
        look_at,
        up: Vec3::Y,
        hfov_deg: 60.0,
        width: 640,
        height: 480,
    }
}

/// The ground square y = 0, x, z in [-50, 50].
fn ground() -> Shape {
    let mut m = MeshBuilder::new();
    m.add_rectangle(DVec3::ZERO, [100.0, 100.0], DVec3::Y);
    Shape::Mesh(Arc::new(m.build()))
}

fn box_shape(center: [f64; 3], half: [f64; 3], rotation: DMat3) -> Shape {
    let mut m = MeshBuilder::new();
    m.add_oriented_box(DVec3::from_array(center), DVec3::from_array(half), rotation);
    Shape::Mesh(Arc::new(m.build()))
}

fn sphere(center: [f32; 3], radius: f32) -> Shape {
    Shape::Sphere(Sphere {
        center: Vec3::from_array(center),
        radius,
    })
}

/// The geometry of `base` and `many` (README section 3).
fn base_parts() -> Parts {
    let mut p = Parts::new(reference_materials());
    p.add("ground", ground(), "ground");
    p.add("mirror_sphere", sphere([0.0, 1.0, 0.0], 1.0), "mirror");
    p.add("red_sphere", sphere([-2.4, 0.7, 1.3], 0.7), "red");
    p.add("blue_sphere_floating", sphere([1.9, 1.3, 1.8], 0.5), "blue");
    p.add(
        "green_box",
        box_shape([2.15, 0.75, -1.65], [0.75; 3], DMat3::IDENTITY),
        "green",
    );
    p.add(
        "yellow_tall_box",
        box_shape(
            [-1.3, 1.2, -2.2],
            [0.4, 1.2, 0.4],
            DMat3::from_rotation_y(30f64.to_radians()),
        ),
        "yellow",
    );
    p
}

fn light(position: [f64; 3], color: [f32; 3], intensity: f32) -> Light {
    Light {
        kind: LightKind::Point,
        range: None,
        radius: None,
        position: DVec3::from_array(position).as_vec3(),
        color: Vec3::from_array(color),
        intensity,
    }
}

/// `base`: three spheres (one a mirror), two boxes on a ground square, three
/// point lights.
pub fn base() -> Scene {
    let mut p = base_parts();
    p.lights = vec![
        light([4.0, 7.0, 5.0], [1.0, 0.95, 0.85], 160.0),
        light([-6.0, 5.0, 3.0], [0.55, 0.65, 1.0], 70.0),
        light([2.0, 6.0, -6.0], [1.0, 0.75, 0.5], 70.0),
    ];
    p.finish(
        "base",
        reference_camera(Vec3::new(0.0, 3.2, 9.5), Vec3::new(0.0, 0.9, 0.0)),
        Vec3::ZERO,
        Some(0.5),
    )
}

/// `many`: the geometry of `base` under 32 white lights of 8 W/sr on a
/// circle of radius 6 at height 5.
pub fn many() -> Scene {
    let mut p = base_parts();
    p.lights = (0..32)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 32.0;
            light([6.0 * a.cos(), 5.0, 6.0 * a.sin()], [1.0; 3], 8.0)
        })
        .collect();
    p.finish(
        "many",
        reference_camera(Vec3::new(0.0, 3.2, 9.5), Vec3::new(0.0, 0.9, 0.0)),
        Vec3::ZERO,
        Some(0.5),
    )
}

fn frac(x: f64) -> f64 {
    x - x.floor()
}

/// The four corners of leaf `k` of `leaves` (README section 5), in `f64`.
pub fn leaf_corners(k: u32) -> [DVec3; 4] {
    const G: f64 = 1.220_744_084_605_759_5; // real root of x^4 = x + 1
    const P: f64 = 1.324_717_957_244_746; // plastic number, root of x^3 = x + 1
    const H: f64 = 0.10 / 2.0;
    let k = k as f64;
    let tau = std::f64::consts::TAU;
    let t1 = frac(0.5 + k / G);
    let t2 = frac(0.5 + k / (G * G));
    let t3 = frac(0.5 + k / (G * G * G));
    let rho = t1.powf(1.0 / 3.0);
    let ct = 1.0 - 2.0 * t2;
    let st = (1.0 - ct * ct).max(0.0).sqrt();
    let phi = tau * t3;
    let c = DVec3::new(0.0, 3.6, 0.0)
        + DVec3::new(
            1.8 * rho * st * phi.cos(),
            1.1 * rho * ct,
            1.8 * rho * st * phi.sin(),
        );
    let u1 = frac(0.5 + k / P);
    let u2 = frac(0.5 + k / (P * P));
    let ca = u1;
    let sa = (1.0 - ca * ca).max(0.0).sqrt();
    let beta = tau * u2;
    let n = DVec3::new(sa * beta.cos(), ca, sa * beta.sin());
    let e = if n.z.abs() < 0.9 { DVec3::Z } else { DVec3::X };
    let t = n.cross(e).normalize();
    let b = n.cross(t);
    [
        c - H * t - H * b,
        c + H * t - H * b,
        c + H * t + H * b,
        c - H * t + H * b,
    ]
}

/// `leaves`: a tree of 2000 square leaves under one lamp high above.
pub fn leaves() -> Scene {
    let mut p = Parts::new(reference_materials());
    p.add("ground", ground(), "ground");
    p.add(
        "trunk",
        box_shape([0.0, 1.5, 0.0], [0.12, 1.5, 0.12], DMat3::IDENTITY),
        "trunk",
    );
    let mut m = MeshBuilder::new();
    for k in 0..2000 {
        m.quad(leaf_corners(k));
    }
    p.add("leaves", Shape::Mesh(Arc::new(m.build())), "leaf");
    p.lights = vec![light([1.5, 10.0, 1.0], [1.0; 3], 300.0)];
    p.finish(
        "leaves",
        reference_camera(Vec3::new(0.0, 3.0, 10.0), Vec3::new(0.0, 2.0, 0.0)),
        Vec3::ZERO,
        Some(0.5),
    )
}

/// The built-in scenes: name and a one-line description.
pub const BUILTINS: &[(&str, &str)] = &[
    (
        "base",
        "reference scene: mirror, red and blue spheres, two boxes, three point lights",
    ),
    (
        "many",
        "reference scene: the base geometry under 32 lights of 8 W/sr in a ring",
    ),
    (
        "leaves",
        "reference scene: a tree of 2000 leaves under one high lamp (soft-shadow test)",
    ),
    (
        "street",
        "a night street of about 1M triangles (instanced trees and cars) under 64 street lamps",
    ),
];

/// The built-in scene called `name`, if there is one (see [`BUILTINS`]).
pub fn builtin(name: &str) -> Option<Scene> {
    match name {
        "base" => Some(base()),
        "many" => Some(many()),
        "leaves" => Some(leaves()),
        "street" => Some(crate::street::street(crate::street::DEFAULT_LAMPS)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_builtin_exists_and_validates() {
        for (name, _) in BUILTINS {
            let s = builtin(name).unwrap_or_else(|| panic!("{name} is listed but not built"));
            s.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(&s.name, name);
            assert!(s.materials.windows(2).all(|w| w[0].name < w[1].name));
        }
        assert!(builtin("nope").is_none());
    }
}
