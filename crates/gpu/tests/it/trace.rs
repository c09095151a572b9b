//! The GPU's BVH traversal (`GpuTracer`, `shaders/trace.wgsl`) against the
//! CPU's (`SceneAccel`) and brute force: random triangle soups, instances
//! of shared meshes with transforms, spheres, and the built-in scenes'
//! camera and shadow rays. Closest hits must name the same object and
//! triangle at the same distance, and any-hit answers must agree, except
//! on rays whose answer a rounding decides (checked: the CPU's answer
//! changes when the ray's end moves by a relative 1e-4, or the two hits
//! lie at the same distance on neighbouring triangles).

use crate::common;
#[path = "../../../core/tests/it/common/mod.rs"]
mod core_common;

use core_common::{Rng, geometry_scene, icosphere, mesh_object, sphere_object, triangle_soup};
use lightmesh_core::accel::{Accelerator, BruteForce};
use lightmesh_core::prelude::*;
use lightmesh_gpu::{GpuError, GpuTracer};
use std::sync::Arc;

/// A tracer for `scene`, or `None` (with a message) where no adapter exists;
/// with `LIGHTMESH_REQUIRE_GPU=1` a missing adapter fails the test.
fn tracer(scene: &Scene) -> Option<GpuTracer> {
    match GpuTracer::new(scene) {
        Ok(t) => Some(t),
        Err(GpuError::NoAdapter(why)) => {
            common::no_adapter(&why);
            None
        }
        Err(e) => panic!("GpuTracer::new: {e}"),
    }
}

/// Rays from inside and around `bounds`, half of them aimed at points of
/// the scene, a third of them segments that end before `t_max = inf`.
fn rays(rng: &mut Rng, scene: &Scene, n: usize) -> Vec<(Ray, f32)> {
    let accel = SceneAccel::build(scene);
    let b = accel.bounds();
    let grown = Aabb::new(b.min - b.extent() * 0.2, b.max + b.extent() * 0.2);
    (0..n)
        .map(|k| {
            let o = rng.in_box(grown);
            let d = if k % 2 == 0 {
                rng.unit_vector()
            } else {
                (rng.in_box(b) - o).normalize_or(Vec3::X)
            };
            let t = if k % 3 == 0 {
                rng.range(0.0, b.diagonal())
            } else {
                f32::INFINITY
            };
            (Ray::new(o, d), t)
        })
        .collect()
}

/// Whether the CPU's any-hit answer for the segment flips when its end
/// moves by a relative 1e-4 either way, or when its direction is nudged:
/// a hit that grazes an edge or ends on a surface.
fn any_is_borderline(accel: &SceneAccel, ray: &Ray, t: f32) -> bool {
    let a = accel.occluded(ray, t);
    let t_far = if t.is_finite() { t * 1.0001 } else { t };
    let t_near = if t.is_finite() { t * 0.9999 } else { t };
    let hit_near = accel.intersect(ray, t_far).map(|h| h.t);
    hit_near.is_some_and(|h| h >= t_near) || edge_grazing(accel, ray, t, a)
}

/// Whether small turns of the ray's direction change the CPU's answer.
fn edge_grazing(accel: &SceneAccel, ray: &Ray, t: f32, answer: bool) -> bool {
    let scale = 1e-4;
    let (u, v) = ray.d.any_orthonormal_pair();
    [u, -u, v, -v].iter().any(|&w| {
        let r = Ray::new(ray.o, (ray.d + w * (scale * ray.d.length())).normalize());
        accel.occluded(&r, t) != answer
    })
}

/// What [`compare`] found.
#[derive(Debug, Default)]
struct Agreement {
    rays: usize,
    hits: usize,
    same: usize,
    borderline: usize,
    any_same: usize,
    any_borderline: usize,
}

/// Traces `rays` on the GPU and the CPU and checks every disagreement:
/// closest hits on the same object and triangle at a distance within a
/// relative 1e-4 (or, where they differ, at the same distance or at a
/// grazing edge), any-hit answers equal except where borderline.
///
/// With `brute`, the CPU's closest hits are first checked against brute
/// force (on scenes without coincident objects: where two surfaces coincide,
/// as on `street`, either may be the closest).
fn compare(name: &str, scene: &Scene, rays: &[(Ray, f32)], brute: bool) -> Option<Agreement> {
    let gpu = tracer(scene)?;
    let accel = SceneAccel::build(scene);
    let oracle = BruteForce { scene };
    let closest = gpu.intersect(rays).unwrap();
    let any = gpu.occluded(rays).unwrap();
    let mut a = Agreement {
        rays: rays.len(),
        ..Default::default()
    };
    let mut unexplained = Vec::new();
    for (k, ((ray, t), (g, any_g))) in rays.iter().zip(closest.iter().zip(&any)).enumerate() {
        let c = accel.intersect(ray, *t);
        // The CPU's BVH and brute force agree (the core's tests say so in
        // general; here it pins the oracle for these rays).
        if brute {
            let b = oracle.intersect(ray, *t);
            assert_eq!(
                c.map(|h| (h.instance, h.prim)),
                b.map(|h| (h.instance, h.prim)),
                "{name}: the CPU's BVH and brute force differ on ray {k}"
            );
        }
        a.hits += c.is_some() as usize;
        let same = match (g, &c) {
            (None, None) => true,
            (Some(g), Some(c)) => {
                g.instance == c.instance
                    && g.prim == c.prim
                    && (g.t - c.t).abs() <= 1e-4 * c.t.max(1e-3)
                    && (g.b1 - c.b1).abs() <= 1e-3
                    && (g.b2 - c.b2).abs() <= 1e-3
            }
            _ => false,
        };
        if same {
            a.same += 1;
        } else {
            // Two hits at the same distance (neighbouring triangles across an
            // edge, or a vertex), or a hit that a rounding decides.
            let tie = match (g, &c) {
                (Some(g), Some(c)) => (g.t - c.t).abs() <= 1e-4 * c.t,
                _ => false,
            };
            if tie || any_is_borderline(&accel, ray, *t) {
                a.borderline += 1;
            } else {
                unexplained.push((k, *g, c));
            }
        }
        let any_c = accel.occluded(ray, *t);
        assert_eq!(
            any_c,
            c.is_some(),
            "{name}: CPU occluded and intersect disagree on ray {k}"
        );
        if *any_g == any_c {
            a.any_same += 1;
        } else if any_is_borderline(&accel, ray, *t) {
            a.any_borderline += 1;
        } else {
            unexplained.push((
                k,
                None,
                Some(Hit {
                    t: f32::NAN,
                    instance: u32::MAX,
                    prim: any_c as u32,
                    b1: 0.0,
                    b2: 0.0,
                }),
            ));
        }
    }
    eprintln!(
        "{name} on {} (BVH {} levels deep): {a:?}",
        gpu.adapter().name,
        gpu.depth()
    );
    assert!(
        unexplained.is_empty(),
        "{name}: {} disagreements that no rounding explains (ray, gpu, cpu): {:?}",
        unexplained.len(),
        &unexplained[..unexplained.len().min(8)]
    );
    // Borderline rays are rare: at most 1 in 500.
    assert!(
        (a.borderline + a.any_borderline) * 500 <= a.rays,
        "{name}: {a:?}"
    );
    Some(a)
}

#[test]
fn triangle_soups_match_the_cpu_and_brute_force() {
    let mut rng = Rng::new(1);
    for (n, size) in [(1, 1.0), (40, 0.5), (3000, 0.1)] {
        let mesh = Arc::new(triangle_soup(&mut rng, n, 1.0, size));
        let scene = geometry_scene(vec![mesh_object("soup", &mesh, 0, Affine3A::IDENTITY)]);
        let rays = rays(&mut rng, &scene, 4000);
        if let Some(a) = compare(&format!("soup of {n}"), &scene, &rays, true) {
            assert!(a.hits > 100, "soup of {n}: {a:?}");
        }
    }
}

/// Shared meshes placed many times (rotated, scaled, mirrored), spheres
/// and ellipsoids: the top level and the object-space rays.
#[test]
fn instances_and_spheres_match_the_cpu() {
    let mut rng = Rng::new(2);
    let ball = Arc::new(icosphere(2));
    let soup = Arc::new(triangle_soup(&mut rng, 300, 1.0, 0.4));
    let mut objects = vec![mesh_object("ball", &ball, 0, Affine3A::IDENTITY)];
    for k in 0..6 {
        let xf = rng.transform(0.3, 2.5, 6.0);
        objects.push(mesh_object(&format!("ball {k}"), &ball, 0, xf));
    }
    for k in 0..4 {
        let xf = rng.transform(0.5, 2.0, 6.0);
        objects.push(mesh_object(&format!("soup {k}"), &soup, 0, xf));
    }
    objects.push(mesh_object(
        "mirrored soup",
        &soup,
        0,
        Affine3A::from_scale(Vec3::new(-1.0, 1.5, 1.0)),
    ));
    for k in 0..8 {
        let xf = if k % 2 == 0 {
            Affine3A::IDENTITY
        } else {
            rng.transform(0.4, 2.0, 5.0)
        };
        let c = rng.vec_range(-4.0, 4.0);
        let r = rng.range(0.2, 1.5);
        objects.push(sphere_object(&format!("sphere {k}"), c, r, 0, xf));
    }
    let scene = geometry_scene(objects);
    let rays = rays(&mut rng, &scene, 6000);
    if let Some(a) = compare("instances", &scene, &rays, true) {
        assert!(a.hits > 1000, "{a:?}");
    }
}

/// The built-in scenes: every pixel's camera ray at 48x36, and the shadow
/// segments from where they land to each light.
#[test]
fn builtin_scenes_camera_and_shadow_rays_match_the_cpu() {
    for name in ["base", "many", "leaves", "street"] {
        let scene = lightmesh_scene::builtin(name).unwrap();
        let accel = SceneAccel::build(&scene);
        let (w, h) = (48, 36);
        let mut scene = scene;
        scene.camera.width = w;
        scene.camera.height = h;
        let cam = scene.camera.frame();
        let mut rays = Vec::new();
        for j in 0..h {
            for i in 0..w {
                let ray = cam.ray(i, j, 0.5, 0.5);
                rays.push((ray, f32::INFINITY));
                if let Some(hit) = accel.intersect(&ray, f32::INFINITY) {
                    let p = ray.at(hit.t);
                    for l in scene.lights.iter().step_by(scene.lights.len().div_ceil(8)) {
                        let to = l.position - p;
                        let d = to.length();
                        rays.push((Ray::new(p + to / d * 1e-3, to / d), d * (1.0 - 1e-3)));
                    }
                }
            }
        }
        if let Some(a) = compare(name, &scene, &rays, false) {
            assert!(a.hits > 200, "{name}: {a:?}");
        }
    }
}

/// An empty scene, a scene of one sphere, and NaN rays: no hit, no hang.
#[test]
fn degenerate_scenes_and_rays_give_no_hit() {
    let one = geometry_scene(vec![sphere_object(
        "s",
        Vec3::ZERO,
        1.0,
        0,
        Affine3A::IDENTITY,
    )]);
    let rays = vec![
        (Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z), f32::INFINITY),
        (Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z), 3.0),
        (Ray::new(Vec3::new(0.0, 0.0, -5.0), -Vec3::Z), f32::INFINITY),
        (Ray::new(Vec3::splat(f32::NAN), Vec3::Z), f32::INFINITY),
    ];
    let Some(gpu) = tracer(&one) else { return };
    let hits = gpu.intersect(&rays).unwrap();
    assert_eq!(hits[0].map(|h| (h.instance, h.t)), Some((0, 4.0)));
    assert!(hits[1].is_none() && hits[2].is_none() && hits[3].is_none());
    assert_eq!(
        gpu.occluded(&rays).unwrap(),
        vec![true, false, false, false]
    );
    let empty = geometry_scene(Vec::new());
    let gpu = tracer(&empty).unwrap();
    assert!(gpu.intersect(&rays).unwrap().iter().all(Option::is_none));
    assert!(gpu.occluded(&rays).unwrap().iter().all(|b| !b));
}
