//! Geometric properties under proptest (pbrt's `Watertight` and `Reintersect`):
//! closed meshes are never missed from inside, and rays spawned from a hit
//! do not hit the surface they leave.
//!
//! The cases come from a fixed seed, the same every run (a CI run cannot
//! fail on a case the last one never drew); `LIGHTMESH_PROPTEST_SEED=random`
//! draws fresh ones (the seed is printed), `LIGHTMESH_PROPTEST_SEED=N` those
//! of seed N.

use crate::common;

use std::f32::consts::TAU;
use std::sync::Arc;

use common::*;
use lightmesh_core::accel::Placement;
use lightmesh_core::glam::{DVec3, Quat};
use lightmesh_core::integrator::Whitted;
use lightmesh_core::prelude::*;
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

/// `cases` cases from the seed `LIGHTMESH_PROPTEST_SEED` names (the module's
/// doc); failures are not persisted to files.
fn config(cases: u32) -> ProptestConfig {
    let seed = match std::env::var("LIGHTMESH_PROPTEST_SEED").as_deref() {
        Err(_) => 1,
        Ok("random") => {
            use std::hash::{BuildHasher, RandomState};
            RandomState::new().hash_one(std::process::id())
        }
        Ok(n) => n
            .parse()
            .expect("LIGHTMESH_PROPTEST_SEED is unset, random, or an integer"),
    };
    eprintln!("LIGHTMESH_PROPTEST_SEED={seed}");
    ProptestConfig {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn unit() -> impl Strategy<Value = Vec3> {
    (-1.0f32..1.0, 0.0f32..TAU).prop_map(|(z, phi)| {
        let s = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(s * phi.cos(), s * phi.sin(), z)
    })
}

fn rotation() -> impl Strategy<Value = Quat> {
    (unit(), 0.0f32..TAU).prop_map(|(axis, angle)| Quat::from_axis_angle(axis, angle))
}

fn scale3(lo: f32, hi: f32) -> impl Strategy<Value = Vec3> {
    (lo..hi, lo..hi, lo..hi).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// A point 50 to 1000 units from the origin.
fn far_point() -> impl Strategy<Value = Vec3> {
    (unit(), 50.0f32..1000.0).prop_map(|(u, r)| u * r)
}

fn rotated(mesh: &TriangleMesh, q: Quat) -> TriangleMesh {
    TriangleMesh::new(
        mesh.positions.iter().map(|&p| q * p).collect(),
        mesh.indices.clone(),
    )
}

/// Where a ray from inside a closed mesh is aimed: a random direction, a
/// vertex, or a point on an edge (the cases a non-watertight test misses).
#[derive(Clone, Copy, Debug)]
enum Aim {
    Direction(Vec3),
    Vertex(u32),
    Edge(u32, u32, f32),
}

fn aim() -> impl Strategy<Value = Aim> {
    prop_oneof![
        unit().prop_map(Aim::Direction),
        any::<u32>().prop_map(Aim::Vertex),
        (
            any::<u32>(),
            0u32..3,
            prop_oneof![Just(0.5f32), 0.0f32..1.0]
        )
            .prop_map(|(t, e, s)| Aim::Edge(t, e, s)),
    ]
}

proptest! {
    #![proptest_config(config(128))]

    #[test]
    fn closed_meshes_are_never_missed_from_inside(
        cube in any::<bool>(),
        bake in rotation(),
        rot in rotation(),
        scale in scale3(0.1, 10.0),
        offset in prop_oneof![Just(Vec3::ZERO), far_point()],
        origins in proptest::collection::vec((unit(), 0.0f32..0.7), 4),
        aims in proptest::collection::vec(aim(), 24),
    ) {
        // A closed mesh (shared vertices), its vertices rotated by `bake`, placed
        // by a rotation, non-uniform scale and translation.
        let (base, inradius) = if cube {
            (subdivided_cube(12), 1.0)
        } else {
            (icosphere(3), 0.98)
        };
        prop_assert!(is_closed(&base));
        let mesh = Arc::new(rotated(&base, bake));
        let xf = Affine3A::from_scale_rotation_translation(scale, rot, offset);
        let scene = geometry_scene(vec![mesh_object("closed", &mesh, 0, xf)]);
        let accel = SceneAccel::build(&scene);
        let oracle = BruteForce { scene: &scene };
        let object_from_world = xf.inverse();
        for (k, a) in aims.iter().enumerate() {
            let (u, frac) = origins[k % origins.len()];
            let o_obj = u * (frac * inradius);
            let target_obj = match *a {
                Aim::Direction(d) => o_obj + d,
                Aim::Vertex(v) => mesh.positions[v as usize % mesh.positions.len()],
                Aim::Edge(t, e, s) => {
                    let tri = mesh.triangle(t % mesh.indices.len() as u32);
                    let (p, q) = (tri[e as usize], tri[(e as usize + 1) % 3]);
                    p + (q - p) * s
                }
            };
            let o = xf.transform_point3(o_obj);
            let d = (xf.transform_point3(target_obj) - o).normalize();
            let ray = Ray::new(o, d);
            let hit = accel.intersect(&ray, f32::INFINITY);
            prop_assert!(hit.is_some(), "SceneAccel missed from inside: {:?} aim {:?}", ray, a);
            prop_assert!(accel.occluded(&ray, f32::INFINITY), "occluded false: {:?} aim {:?}", ray, a);
            prop_assert!(oracle.intersect(&ray, f32::INFINITY).is_some(), "brute force missed: {:?}", ray);
            prop_assert!(oracle.occluded(&ray, f32::INFINITY));
            // The hit lies on the mesh's surface.
            let hit = hit.unwrap();
            let p_obj = bake.inverse() * object_from_world.transform_point3(ray.at(hit.t));
            let r = if cube { p_obj.abs().max_element() } else { p_obj.length() };
            prop_assert!(r > 0.9 * inradius && r < 1.01, "hit at object radius {}", r);
            prop_assert!(accel.occluded(&ray, hit.t * 1.001));
        }
    }
}

/// Checks the re-intersection properties of a single-primitive, convex-or-flat
/// scene at the hit of `ray`, seen from outside (or from either side of a flat
/// primitive): reflected and other rays leaving into the front hemisphere, and
/// shadow segments towards points in front, meet nothing.
fn check_front_side_spawns(
    scene: &Scene,
    accel: &SceneAccel,
    ray: &Ray,
    dirs: &[Vec3],
    flat: bool,
) -> Result<(), TestCaseError> {
    let hit = accel.intersect(ray, f32::INFINITY);
    prop_assert!(hit.is_some(), "aimed ray missed: {:?}", ray);
    let hit = hit.unwrap();
    let tracer = Whitted::new(scene, accel);
    let sp = tracer.shading_point(ray, &hit);
    prop_assert!(sp.n_geom.dot(ray.d) < 0.0, "normal does not face the ray");
    let oracle = BruteForce { scene };
    let none = |r: &Ray, t_max: f32| -> Result<(), TestCaseError> {
        let h = accel.intersect(r, t_max);
        prop_assert!(
            h.is_none(),
            "spawned {:?} re-hits at {:?} (from {:?})",
            r,
            h,
            ray
        );
        prop_assert!(!accel.occluded(r, t_max), "spawned {:?} occluded", r);
        prop_assert!(
            oracle.intersect(r, t_max).is_none(),
            "brute force: {:?} re-hits",
            r
        );
        Ok(())
    };
    let reflected = sp.spawn_ray(sp.rv);
    none(&reflected, f32::INFINITY)?;
    let reach = 1.0 + sp.p.abs().max_element();
    for &d in dirs {
        let cos = d.dot(sp.n_geom);
        if cos.abs() < 1e-3 {
            continue;
        }
        let d = if cos > 0.0 { d } else { -d };
        none(&sp.spawn_ray(d), f32::INFINITY)?;
        let (seg, t_max) = sp.spawn_segment(sp.p + d * (reach * 0.1));
        none(&seg, t_max)?;
        if flat {
            // Leaving through the back of a flat primitive.
            none(&sp.spawn_ray(-d), f32::INFINITY)?;
            let (seg, t_max) = sp.spawn_segment(sp.p - d * (reach * 0.1));
            none(&seg, t_max)?;
        }
    }
    Ok(())
}

/// Exact distances (in `f64`) at which `ray` meets the sphere of object 0.
fn sphere_roots(scene: &Scene, ray: &Ray) -> Option<(f64, f64)> {
    let o = &scene.objects[0];
    let Shape::Sphere(s) = &o.shape else {
        unreachable!()
    };
    let r = Placement::new(o.world_from_object).object_ray(ray);
    let (ro, rd, c) = (r.o.as_dvec3(), r.d.as_dvec3(), s.center.as_dvec3());
    let oc: DVec3 = ro - c;
    let a = rd.length_squared();
    let b = oc.dot(rd);
    let cc = oc.length_squared() - (s.radius as f64).powi(2);
    let disc = b * b - a * cc;
    (disc >= 0.0).then(|| ((-b - disc.sqrt()) / a, (-b + disc.sqrt()) / a))
}

proptest! {
    #![proptest_config(config(512))]

    #[test]
    fn spawned_rays_do_not_rehit_a_triangle(
        center in far_point(),
        edges in (unit(), unit(), unit()),
        frac in 0.001f32..0.5,
        placed in any::<bool>(),
        rot in rotation(),
        scale in scale3(0.25, 4.0),
        weights in (0.05f32..1.0, 0.05f32..1.0, 0.05f32..1.0),
        from in unit(),
        dist in 0.1f32..200.0,
        dirs in proptest::collection::vec(unit(), 6),
    ) {
        // A triangle far from the origin, either given in world space or
        // placed there by a transform.
        let (v, xf) = if placed {
            let size = 5.0 * frac;
            (
                [edges.0 * size, edges.1 * size, edges.2 * size],
                Affine3A::from_scale_rotation_translation(scale, rot, center),
            )
        } else {
            let size = frac * center.length();
            (
                [center + edges.0 * size, center + edges.1 * size, center + edges.2 * size],
                Affine3A::IDENTITY,
            )
        };
        let w = [v[0], v[1], v[2]].map(|p| xf.transform_point3(p));
        let normal = (w[1] - w[0]).cross(w[2] - w[0]);
        let longest = (w[1] - w[0]).length().max((w[2] - w[0]).length()).max((w[2] - w[1]).length());
        prop_assume!(normal.length() > 0.05 * longest * longest);
        let normal = normal.normalize();
        prop_assume!(from.dot(normal).abs() > 0.05);

        let mesh = Arc::new(TriangleMesh::new(v.to_vec(), vec![[0, 1, 2]]));
        let scene = geometry_scene(vec![mesh_object("tri", &mesh, 0, xf)]);
        let accel = SceneAccel::build(&scene);
        let sum = weights.0 + weights.1 + weights.2;
        let target = (w[0] * weights.0 + w[1] * weights.1 + w[2] * weights.2) / sum;
        let o = target + from * dist;
        let ray = Ray::new(o, (target - o).normalize());
        check_front_side_spawns(&scene, &accel, &ray, &dirs, true)?;
    }

    #[test]
    fn spawned_rays_do_not_rehit_a_sphere(
        center in far_point(),
        radius in 0.5f32..50.0,
        placed in any::<bool>(),
        rot in rotation(),
        scale in scale3(0.25, 4.0),
        u in unit(),
        k in 0.05f32..20.0,
        inside in any::<bool>(),
        dirs in proptest::collection::vec(unit(), 6),
    ) {
        // A sphere far from the origin, or an ellipsoid placed there.
        let (c_obj, xf, r_min) = if placed {
            (Vec3::ZERO, Affine3A::from_scale_rotation_translation(scale, rot, center),
             radius * scale.min_element())
        } else {
            (center, Affine3A::IDENTITY, radius)
        };
        let scene = geometry_scene(vec![sphere_object("ball", c_obj, radius, 0, xf)]);
        let accel = SceneAccel::build(&scene);
        let c = xf.transform_point3(c_obj);
        if !inside {
            let o = xf.transform_point3(c_obj + u * (radius * (1.0 + k)));
            // Aimed a hair inside the surface: a ray aimed at a surface point
            // on the silhouette only grazes it, and f32 cannot say whether it
            // meets it (a case found: closest approach 4.99959 to a radius of
            // 4.99962 at coordinates near 800).
            let aim_at =
                xf.transform_point3(c_obj + (u + dirs[0] * 0.9).normalize_or(u) * (radius * 0.99));
            for target in [c, aim_at] {
                let ray = Ray::new(o, (target - o).normalize());
                check_front_side_spawns(&scene, &accel, &ray, &dirs, false)?;
            }
            return Ok(());
        }

        // From inside: the normal faces inwards; rays spawned inwards meet the
        // sphere again only at the far side, rays spawned outwards never.
        let o = xf.transform_point3(c_obj + u * (radius * (k / 20.0) * 0.9));
        for &d0 in &dirs {
            let ray = Ray::new(o, d0);
            let hit = accel.intersect(&ray, f32::INFINITY);
            prop_assert!(hit.is_some(), "missed the sphere from inside: {:?}", ray);
            let hit = hit.unwrap();
            let tracer = Whitted::new(&scene, &accel);
            let sp = tracer.shading_point(&ray, &hit);
            prop_assert!(sp.n_geom.dot(ray.d) < 0.0);
            prop_assert!(sp.n_geom.dot(c - sp.p) > 0.0, "normal should face inwards");
            for d in [sp.rv, d0, -d0, dirs[0]] {
                let cos = d.dot(sp.n_geom);
                if cos.abs() < 0.2 {
                    continue;
                }
                let r = sp.spawn_ray(d);
                let h = accel.intersect(&r, f32::INFINITY);
                if cos < 0.0 {
                    prop_assert!(h.is_none(), "outward spawn re-hits: {:?} {:?}", r, h);
                    prop_assert!(!accel.occluded(&r, f32::INFINITY));
                    continue;
                }
                // Inwards: the next hit is the far side, at the exact distance.
                let (_, far) = sphere_roots(&scene, &r).expect("the line meets the sphere");
                prop_assert!(h.is_some(), "inward spawn escapes: {:?}", r);
                let t = h.unwrap().t as f64;
                prop_assert!(
                    (t - far).abs() <= 1e-3 * far + 1e-4 * (1.0 + center.length() as f64),
                    "inward spawn hits at {} instead of {} (tiny t = self-hit)", t, far
                );
                // A short segment inside the sphere meets nothing.
                let (seg, t_max) = sp.spawn_segment(sp.p + d.normalize() * (0.05 * r_min));
                prop_assert!(!accel.occluded(&seg, t_max), "inside segment occluded: {:?}", seg);
            }
        }
    }
}

/// A hit point rebuilt from barycentrics (and the triangle test's `v - o`)
/// carries an error of a few ulps of the *vertices'* magnitude, not of the hit
/// point's: on a large tilted triangle hit near the origin, an offset scaled by
/// `|p|` alone let about one spawned ray in seven re-hit the triangle when its
/// vertices were ~1000 from the origin. The offset now scales with the vertices.
#[test]
fn spawned_rays_do_not_rehit_a_large_triangle_near_the_origin() {
    let mut rng = common::Rng::new(1);
    let mut rehits = 0;
    for _ in 0..500 {
        let n = rng.unit_vector();
        let t = n.any_orthonormal_vector();
        let b = n.cross(t);
        let v = [
            t * 1000.0 + n * 0.3,
            b * 1000.0 - t * 700.0,
            -t * 600.0 - b * 900.0,
        ];
        let mesh = Arc::new(TriangleMesh::new(v.to_vec(), vec![[0, 1, 2]]));
        let scene = geometry_scene(vec![mesh_object("big", &mesh, 0, Affine3A::IDENTITY)]);
        let accel = SceneAccel::build(&scene);
        let target = n * 0.3 + t * rng.range(-1.0, 1.0) + b * rng.range(-1.0, 1.0);
        let o = target + rng.unit_vector() * 5.0;
        let ray = Ray::new(o, (target - o).normalize());
        let Some(hit) = accel.intersect(&ray, f32::INFINITY) else {
            continue;
        };
        let sp = Whitted::new(&scene, &accel).shading_point(&ray, &hit);
        for _ in 0..10 {
            let mut d = rng.unit_vector();
            if d.dot(sp.n_geom) < 0.0 {
                d = -d;
            }
            let r = sp.spawn_ray(d);
            rehits += usize::from(accel.intersect(&r, f32::INFINITY).is_some());
        }
    }
    assert_eq!(rehits, 0, "spawned rays re-hit the triangle they leave");
}
