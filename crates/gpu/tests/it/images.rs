//! GPU LMM1 images against the CPU's LMM1 (the oracle) on the reference
//! scenes without mirrors, and on scenes with what the reference scenes lack
//! (spot, directional and ranged lights, placed and scaled objects, a
//! texture, a mesh region, more than 32 lights).
//!
//! Tolerance, from `Film` values in linear RGB: the mean absolute error over
//! pixels and channels is below 1% of the CPU image's mean, at most 1% of the
//! pixels differ by more than 0.05 in some channel (a penumbra's masks may
//! differ within a texel of an occluder's silhouette; 96x72 images with
//! 256-texel maps), and FLIP (`lightmesh_metrics`) stays below 0.03.

use crate::common;

use std::sync::Arc;

use common::*;
use lightmesh_core::prelude::*;
use lightmesh_core::scene::{Filter, LightKind, Wrap};
use lightmesh_gpu::GpuSettings;

const W: u32 = 96;
const H: u32 = 72;

struct Diff {
    mae: f64,
    mean: f64,
    bad: f64,
    flip: f64,
}

fn diff(cpu: &Film, gpu: &Film) -> Diff {
    let n = cpu.pixels.len() as f64;
    let mut mae = 0.0;
    let mut bad = 0;
    for (a, b) in cpu.pixels.iter().zip(&gpu.pixels) {
        let d = (*a - *b).abs();
        mae += d.element_sum() as f64 / 3.0;
        bad += (d.max_element() > 0.05) as usize;
    }
    let mean = cpu
        .pixels
        .iter()
        .map(|p| p.element_sum() as f64 / 3.0)
        .sum::<f64>()
        / n;
    Diff {
        mae: mae / n,
        mean,
        bad: bad as f64 / n,
        flip: lightmesh_metrics::compare_films(cpu, gpu)
            .unwrap()
            .metrics
            .flip,
    }
}

/// Renders `scene` on both and checks the tolerance; returns the GPU film.
fn agree(name: &str, scene: &Scene, settings: GpuSettings) -> Option<Film> {
    let mut gpu = renderer(scene, settings)?;
    let (film, t) = gpu.render(&sized(scene, W, H)).unwrap();
    let cpu = cpu_lmm1(scene, W, H);
    let d = diff(&cpu, &film);
    eprintln!(
        "{name}: mean {:.4}, MAE {:.5} ({:.3}% of the mean), {:.2}% pixels off by > 0.05, FLIP {:.4}; {:?}",
        d.mean,
        d.mae,
        100.0 * d.mae / d.mean,
        100.0 * d.bad,
        d.flip,
        t.stats
    );
    assert_eq!(t.stats.overflow, 0, "{name}");
    assert!(d.mean > 0.01, "{name}: the CPU image is black");
    assert!(
        d.mae <= 0.01 * d.mean,
        "{name}: MAE {} of mean {}",
        d.mae,
        d.mean
    );
    assert!(d.bad <= 0.01, "{name}: {:.2}% of pixels off", 100.0 * d.bad);
    assert!(d.flip <= 0.03, "{name}: FLIP {}", d.flip);
    Some(film)
}

#[test]
fn base_matches_the_cpu() {
    agree("base", &without_mirrors("base"), small());
}

/// With its mirror sphere: the reflected shading points are traced through
/// the BVH, touched and shaded as the camera's are.
#[test]
fn base_with_its_mirror_matches_the_cpu() {
    let scene = lightmesh_scene::builtin("base").unwrap();
    assert!(scene.materials.iter().any(|m| m.kr > 0.0));
    agree("base with its mirror", &scene, small());
}

#[test]
fn many_matches_the_cpu() {
    agree("many", &without_mirrors("many"), small());
}

#[test]
fn leaves_matches_the_cpu() {
    // Leaves are 10 cm wide 7 m from the lamp, where a 256-texel face's
    // texels are 5 cm: measured at 96x72, 1024 texels leave 1.5% of the
    // pixels off (MAE 1.05% of the mean), 2048 1.07% (0.77%), 4096 0.16%
    // (0.43%). One light: 4096 is cheap.
    let settings = GpuSettings {
        cube_resolution: 4096,
        batch_bytes: 6 * 4096 * 4096 * 4,
        ..small()
    };
    agree("leaves", &without_mirrors("leaves"), settings);
}

/// `base`'s geometry under `n` white lights on two rings (more than 32:
/// masks of several words).
fn ring_of(n: usize) -> Scene {
    let mut s = without_mirrors("many");
    s.lights = (0..n)
        .map(|k| {
            let a = std::f32::consts::TAU * k as f32 / n as f32;
            let (r, y) = if k % 2 == 0 { (6.0, 5.0) } else { (4.0, 6.5) };
            Light::point(
                Vec3::new(r * a.cos(), y, r * a.sin()),
                Vec3::ONE,
                200.0 / n as f32,
            )
        })
        .collect();
    s
}

#[test]
fn seventy_lights_match_the_cpu() {
    agree("70 lights", &ring_of(70), small());
}

#[test]
fn forty_lights_in_batches_of_four_match_the_cpu() {
    // 4 lights per batch: batches fill parts of a mask word.
    let settings = GpuSettings {
        batch_bytes: 4 * 6 * 256 * 256 * 4,
        ..small()
    };
    agree("40 lights", &ring_of(40), settings);
}

/// Spot, directional and ranged lights; a rotated, scaled box, an ellipsoid
/// (a sphere under a non-uniform scale), a textured floor scaled down to
/// 16 m (the directional light's orthographic map spans the scene's bounds)
/// and a region of a finer mesh.
fn assorted() -> Scene {
    let mut s = without_mirrors("base");
    s.lights = vec![
        Light {
            kind: LightKind::Spot {
                direction: Vec3::new(-0.3, -1.0, -0.2).normalize(),
                inner_cone: 0.3,
                outer_cone: 0.7,
            },
            ..Light::point(Vec3::new(1.5, 6.0, 2.0), Vec3::new(1.0, 0.9, 0.8), 150.0)
        },
        Light {
            kind: LightKind::Directional {
                direction: Vec3::new(0.4, -1.0, -0.3).normalize(),
            },
            ..Light::point(Vec3::ZERO, Vec3::new(0.6, 0.7, 1.0), 1.5)
        },
        Light {
            range: Some(9.0),
            ..Light::point(Vec3::new(-3.0, 3.0, 3.0), Vec3::new(1.0, 0.6, 0.4), 40.0)
        },
    ];
    let yellow = s.material_id("yellow").unwrap();
    let red = s.material_id("red").unwrap();
    // The unit cube centred at the origin, corners in the reference order.
    let cube = lightmesh_scene::mesh::box_mesh(
        lightmesh_core::glam::DVec3::ZERO,
        lightmesh_core::glam::DVec3::splat(0.5),
    );
    s.objects.push(Object {
        name: "placed box".into(),
        shape: Shape::Mesh(Arc::new(cube)),
        material: yellow,
        world_from_object: Affine3A::from_scale_rotation_translation(
            Vec3::new(1.2, 0.5, 0.8),
            glam::Quat::from_euler(glam::EulerRot::YXZ, 0.7, 0.3, 0.2),
            Vec3::new(0.5, 1.6, 2.4),
        ),
    });
    s.objects.push(Object {
        name: "ellipsoid".into(),
        shape: Shape::Sphere(Sphere {
            center: Vec3::new(0.2, 0.0, 0.0),
            radius: 0.5,
        }),
        material: red,
        world_from_object: Affine3A::from_scale_rotation_translation(
            Vec3::new(1.6, 0.6, 1.0),
            glam::Quat::from_rotation_z(0.4),
            Vec3::new(-0.8, 2.6, 1.2),
        ),
    });
    // A checker texture on the ground.
    let ground = s.material_id("ground").unwrap() as usize;
    s.materials[ground].albedo_texture = Some(Arc::new(Texture {
        name: "checker".into(),
        width: 4,
        height: 4,
        texels: (0..16)
            .map(|k| {
                if (k + k / 4) % 2 == 0 {
                    Vec3::ONE
                } else {
                    Vec3::new(0.3, 0.5, 0.8)
                }
            })
            .collect(),
        wrap_u: Wrap::Repeat,
        wrap_v: Wrap::MirroredRepeat,
        filter: Filter::Linear,
    }));
    for o in &mut s.objects {
        if o.name == "ground" {
            let Shape::Mesh(m) = &o.shape else { panic!() };
            let mut m = (**m).clone();
            m.uvs = Some(
                m.positions
                    .iter()
                    .map(|p| glam::Vec2::new(p.x, p.z) * 0.05)
                    .collect(),
            );
            o.shape = Shape::Mesh(Arc::new(m));
            o.world_from_object = Affine3A::from_scale(Vec3::new(0.16, 1.0, 0.16));
        }
    }
    s.light_mesh.regions.push(MeshRegion {
        name: "fine".into(),
        bounds: lightmesh_core::geometry::Aabb::new(
            Vec3::new(-3.0, 0.0, -3.0),
            Vec3::new(0.0, 3.0, 3.0),
        ),
        step: Some(0.05),
        k: None,
        penumbra: None,
    });
    s
}

#[test]
fn assorted_lights_objects_texture_and_region_match_the_cpu() {
    let settings = GpuSettings {
        cube_resolution: 512,
        ..small()
    };
    agree("assorted", &assorted(), settings);
}

/// Formula (1) with depth-map shadows alone over a lit plane: no pixel
/// shadows itself, at light angles from 0 to 80 degrees off the normal (the
/// bias policy).
#[test]
fn lit_surfaces_do_not_shadow_themselves() {
    let plane = lightmesh_core::shape::TriangleMesh::new(
        vec![
            Vec3::new(-8.0, 0.0, -8.0),
            Vec3::new(-8.0, 0.0, 8.0),
            Vec3::new(8.0, 0.0, 8.0),
            Vec3::new(8.0, 0.0, -8.0),
        ],
        vec![[0, 1, 2], [0, 2, 3]],
    );
    for deg in [0.0f32, 30.0, 60.0, 80.0] {
        let a = deg.to_radians();
        let scene = Scene {
            name: "plane".into(),
            camera: Camera {
                position: Vec3::new(0.0, 6.0, 6.0),
                look_at: Vec3::ZERO,
                up: Vec3::Y,
                hfov_deg: 50.0,
                width: W,
                height: H,
            },
            background: Vec3::ZERO,
            max_depth: 1,
            materials: vec![Material::diffuse("white", Vec3::ONE)],
            objects: vec![Object {
                name: "plane".into(),
                shape: Shape::Mesh(Arc::new(plane.clone())),
                material: 0,
                world_from_object: Affine3A::IDENTITY,
            }],
            // 4 m from the origin, `deg` off the normal.
            lights: vec![Light::point(
                Vec3::new(4.0 * a.sin(), 4.0 * a.cos(), 0.0),
                Vec3::ONE,
                50.0,
            )],
            soft_light_radius: None,
            light_mesh: Default::default(),
        };
        let settings = GpuSettings {
            shadow_maps_only: true,
            ..small()
        };
        let Some(mut gpu) = renderer(&scene, settings) else {
            return;
        };
        let (film, t) = gpu.render(&sized(&scene, W, H)).unwrap();
        assert_eq!(t.stats.fallback_points as usize, film.pixels.len());
        // The CPU's RRTA: nothing shadows the plane.
        let cpu = cpu_image(&scene, W, H, Method::Rrta);
        let dark = film
            .pixels
            .iter()
            .zip(&cpu.pixels)
            .filter(|(g, c)| (**g - **c).abs().max_element() > 1e-3 * c.max_element().max(1e-3))
            .count();
        assert_eq!(dark, 0, "{deg} degrees: {dark} pixels shadow themselves");
    }
}

/// Shadows are cast at all: depth-map shadows of `base` against RRTA.
#[test]
fn shadow_maps_alone_match_rrta() {
    let scene = without_mirrors("base");
    let settings = GpuSettings {
        shadow_maps_only: true,
        cube_resolution: 512,
        ..small()
    };
    let Some(mut gpu) = renderer(&scene, settings) else {
        return;
    };
    let (film, _) = gpu.render(&sized(&scene, W, H)).unwrap();
    let cpu = cpu_image(&scene, W, H, Method::Rrta);
    let d = diff(&cpu, &film);
    eprintln!(
        "shadow maps vs RRTA: MAE {:.5} of mean {:.4}, {:.2}% off, FLIP {:.4}",
        d.mae,
        d.mean,
        100.0 * d.bad,
        d.flip
    );
    // Sharp shadows: a pixel on a shadow's edge can go either way.
    assert!(d.bad <= 0.03, "{:.2}% of pixels off", 100.0 * d.bad);
    assert!(d.mae <= 0.02 * d.mean);
}

/// Shading points outside the mesh (a box over part of `base`) get formula
/// (1), on the CPU with shadow rays, on the GPU with the depth maps at P.
#[test]
fn points_outside_the_mesh_fall_back_to_formula_1() {
    let mut scene = without_mirrors("base");
    scene.light_mesh.bounds = Some(lightmesh_core::geometry::Aabb::new(
        Vec3::new(-3.0, 0.0, -3.0),
        Vec3::new(0.0, 2.5, 3.0),
    ));
    let settings = GpuSettings {
        cube_resolution: 512,
        ..small()
    };
    let Some(mut gpu) = renderer(&scene, settings) else {
        return;
    };
    let (film, t) = gpu.render(&sized(&scene, W, H)).unwrap();
    assert!(
        t.stats.fallback_points as usize > film.pixels.len() / 2,
        "{:?}",
        t.stats
    );
    assert!(t.stats.bricks > 0, "{:?}", t.stats);
    let d = diff(&cpu_lmm1(&scene, W, H), &film);
    eprintln!(
        "outside the mesh: MAE {:.5} of mean {:.4}, {:.2}% off, FLIP {:.4}; {:?}",
        d.mae,
        d.mean,
        100.0 * d.bad,
        d.flip,
        t.stats
    );
    // Sharp shadows where formula (1) applies: edge pixels go either way.
    assert!(d.bad <= 0.03, "{:.2}% of pixels off", 100.0 * d.bad);
    assert!(d.mae <= 0.02 * d.mean);
}
