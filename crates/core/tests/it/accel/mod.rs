//! Every accelerator against the brute-force oracle, one generic suite
//! (svenstaro/bvh `testbase`), plus `validate()` after build and after
//! `set_transform` (obvhs) and degenerate inputs that must not break the build.

use crate::common;

use std::sync::Arc;

use common::*;
use lightmesh_core::accel::{Blas, MeshBvh, Placement, ShadowHint};
use lightmesh_core::integrator::Whitted;
use lightmesh_core::prelude::*;
use lightmesh_core::shape::{RayShear, intersect_triangle};

mod degenerate;
mod hints;

/// The bottom-level BVH of a single mesh, used on its own: an accelerator for
/// scenes that are one untransformed mesh.
struct MeshOnly(MeshBvh);

impl Accelerator for MeshOnly {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        self.0.intersect(ray, t_max).map(|(t, prim, b1, b2)| Hit {
            t,
            instance: 0,
            prim,
            b1,
            b2,
        })
    }

    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.0.occluded(ray, t_max)
    }

    fn placement(&self, _object: u32) -> Placement {
        Placement::new(Affine3A::IDENTITY)
    }
}

fn close(a: f32, b: f32) -> bool {
    a == b || (a - b).abs() <= 1e-4 * a.abs().max(b.abs())
}

/// Distance at which `ray` meets primitive `prim` of object `instance` alone.
fn prim_t(scene: &Scene, ray: &Ray, instance: u32, prim: u32) -> Option<f32> {
    let o = &scene.objects[instance as usize];
    let r = Placement::new(o.world_from_object).object_ray(ray);
    match &o.shape {
        Shape::Sphere(s) => s.intersect(&r, f32::INFINITY),
        Shape::Mesh(m) => {
            intersect_triangle(&r, &RayShear::new(r.d), m.triangle(prim), f32::INFINITY)
                .map(|h| h.t)
        }
    }
}

fn describe(ray: &Ray) -> String {
    format!("ray o = {:?}, d = {:?}", ray.o.to_array(), ray.d.to_array())
}

/// Compares two nearest-hit answers: the same primitive at the same distance,
/// or (a tie between primitives) the same distance and a hit that really lies
/// on the primitive it names.
fn assert_same_hit(what: &str, scene: &Scene, ray: &Ray, got: Option<Hit>, want: Option<Hit>) {
    match (got, want) {
        (None, None) => {}
        (Some(g), Some(w)) => {
            assert!(
                close(g.t, w.t),
                "{what}: t = {} but brute force says {} ({:?} vs {:?}); {}",
                g.t,
                w.t,
                g,
                w,
                describe(ray)
            );
            if (g.instance, g.prim) == (w.instance, w.prim) {
                assert!(
                    (g.b1 - w.b1).abs() < 1e-4 && (g.b2 - w.b2).abs() < 1e-4,
                    "{what}: barycentrics {g:?} vs {w:?}"
                );
            } else {
                let t = prim_t(scene, ray, g.instance, g.prim);
                assert!(
                    t.is_some_and(|t| close(t, g.t)),
                    "{what}: tie resolved to {g:?}, which the ray meets at {t:?}; {}",
                    describe(ray)
                );
            }
            assert!(
                g.b1 >= -1e-6 && g.b2 >= -1e-6 && g.b1 + g.b2 <= 1.0 + 1e-5,
                "{what}: barycentrics out of the triangle: {g:?}"
            );
        }
        _ => panic!(
            "{what}: intersect gives {got:?}, brute force {want:?}; {}",
            describe(ray)
        ),
    }
}

/// The generic suite: `accel` must answer every query on `rays` as the
/// brute-force oracle does. Returns how many rays hit something.
fn check_accel<A: Accelerator>(what: &str, scene: &Scene, accel: &A, rays: &[Ray]) -> usize {
    let oracle = BruteForce { scene };
    let mut hits = 0;
    // One hint carried over every query: whatever an earlier ray left in it,
    // the hinted answer must be the plain one.
    let mut hint = ShadowHint::default();
    for (k, ray) in rays.iter().enumerate() {
        let what = format!("{what}, ray {k}");
        for t in [f32::INFINITY, 0.5 + (k as f32 * 0.381_966).fract() * 10.0] {
            assert_eq!(
                accel.occluded_hinted(ray, t, &mut hint),
                accel.occluded(ray, t),
                "{what}: occluded_hinted({t}) with hint {hint:?}; {}",
                describe(ray)
            );
        }
        let want = oracle.intersect(ray, f32::INFINITY);
        assert_same_hit(&what, scene, ray, accel.intersect(ray, f32::INFINITY), want);

        // Occlusion with an infinite segment agrees with the nearest hit.
        let occluded = accel.occluded(ray, f32::INFINITY);
        assert_eq!(
            occluded,
            want.is_some(),
            "{what}: occluded(inf); {}",
            describe(ray)
        );
        assert_eq!(oracle.occluded(ray, f32::INFINITY), want.is_some());

        if let Some(w) = want {
            hits += 1;
            // Segments that stop just short of / just past the nearest hit.
            let short = w.t * (1.0 - 1e-3);
            let long = w.t * (1.0 + 1e-3);
            assert!(
                !accel.occluded(ray, short),
                "{what}: occluded short of the nearest hit at {}; {}",
                w.t,
                describe(ray)
            );
            assert!(
                accel.intersect(ray, short).is_none(),
                "{what}: intersect(short)"
            );
            assert!(
                accel.occluded(ray, long),
                "{what}: not occluded past the nearest hit at {}; {}",
                w.t,
                describe(ray)
            );
            assert_same_hit(&what, scene, ray, accel.intersect(ray, long), Some(w));
        }

        // A segment of arbitrary length.
        let t_max = 0.5 + (k as f32 * 0.618_034).fract() * 30.0;
        assert_eq!(
            accel.occluded(ray, t_max),
            oracle.occluded(ray, t_max),
            "{what}: occluded({t_max}); {}",
            describe(ray)
        );
        assert_same_hit(
            &format!("{what}, t_max {t_max}"),
            scene,
            ray,
            accel.intersect(ray, t_max),
            oracle.intersect(ray, t_max),
        );
    }
    hits
}

/// Runs the generic suite on every accelerator that can hold `scene`, after
/// checking each one's invariants. Returns the number of rays that hit.
fn check_all(what: &str, scene: &Scene, rays: &[Ray]) -> usize {
    let accel = SceneAccel::build(scene);
    accel
        .validate()
        .unwrap_or_else(|e| panic!("{what}: SceneAccel::validate after build: {e}"));
    let hits = check_accel(&format!("{what} (SceneAccel)"), scene, &accel, rays);
    if let [o] = scene.objects.as_slice() {
        if let Shape::Mesh(m) = &o.shape {
            if o.world_from_object == Affine3A::IDENTITY {
                let mesh = MeshOnly(MeshBvh::build(m));
                assert_eq!(
                    check_accel(&format!("{what} (MeshBvh)"), scene, &mesh, rays),
                    hits
                );
            }
        }
    }
    hits
}

/// Points worth aiming at: world-space vertices and edge midpoints of the
/// meshes, and points on the spheres.
fn targets(scene: &Scene, rng: &mut Rng, n: usize) -> Vec<Vec3> {
    let mut out = Vec::new();
    for o in &scene.objects {
        let xf = o.world_from_object;
        match &o.shape {
            Shape::Mesh(m) if !m.indices.is_empty() => {
                for _ in 0..n {
                    let [a, b, c] = m.triangle(rng.below(m.indices.len()) as u32);
                    let p = match rng.below(3) {
                        0 => a,
                        1 => (a + b) * 0.5,
                        _ => a + (b - a) * rng.f32() + (c - a) * (0.5 * rng.f32()),
                    };
                    out.push(xf.transform_point3(p));
                }
            }
            Shape::Sphere(s) => {
                for _ in 0..n / 4 + 1 {
                    out.push(xf.transform_point3(s.center + rng.unit_vector() * s.radius));
                }
            }
            Shape::Mesh(_) => {}
        }
    }
    out.retain(|p| p.is_finite());
    out
}

/// Random rays for a scene: from inside and outside its bounds, along the axes,
/// at `targets`, and with directions that are not unit length.
fn random_rays(rng: &mut Rng, bounds: Aabb, targets: &[Vec3], n: usize) -> Vec<Ray> {
    let bounds = if bounds.is_empty() {
        Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0))
    } else {
        bounds
    };
    let grown = Aabb::new(
        bounds.min - bounds.extent() * 0.1,
        bounds.max + bounds.extent() * 0.1,
    );
    let radius = bounds.diagonal() * 0.5 + 1.0;
    let axes = [
        Vec3::X,
        -Vec3::X,
        Vec3::Y,
        -Vec3::Y,
        Vec3::Z,
        -Vec3::Z,
        Vec3::new(1.0, 1.0, 0.0).normalize(),
        Vec3::new(0.0, -1.0, 1.0).normalize(),
    ];
    (0..n)
        .map(|k| match k % 10 {
            0..=2 => Ray::new(rng.in_box(grown), rng.unit_vector()),
            3..=5 => {
                let o = bounds.center() + rng.unit_vector() * (2.0 * radius);
                Ray::new(o, (rng.in_box(bounds) - o).normalize())
            }
            6 => Ray::new(rng.in_box(grown), axes[rng.below(axes.len())]),
            7 | 8 if !targets.is_empty() => {
                let o = if rng.chance(0.5) {
                    rng.in_box(grown)
                } else {
                    bounds.center() + rng.unit_vector() * (2.0 * radius)
                };
                let d = (targets[rng.below(targets.len())] - o).normalize_or(Vec3::X);
                Ray::new(o, d)
            }
            _ => Ray::new(
                rng.in_box(grown),
                rng.unit_vector() * 10f32.powf(rng.range(-2.0, 2.0)),
            ),
        })
        .collect()
}

fn rays_for(scene: &Scene, rng: &mut Rng, n: usize) -> Vec<Ray> {
    let bounds = SceneAccel::build(scene).bounds();
    let t = targets(scene, rng, 200);
    random_rays(rng, bounds, &t, n)
}

fn soup_scene(rng: &mut Rng, n: usize, reach: f32, size: f32) -> Scene {
    let mesh = Arc::new(triangle_soup(rng, n, reach, size));
    geometry_scene(vec![mesh_object("soup", &mesh, 0, Affine3A::IDENTITY)])
}

#[test]
fn random_triangle_soups_match_brute_force() {
    let mut rng = Rng::new(1);
    for (n, reach, size, rays) in [
        (2, 1.0, 1.0, 400),
        (100, 3.0, 1.0, 1000),
        (1000, 5.0, 1.0, 1000),
        (10_000, 10.0, 0.5, 300),
    ] {
        let scene = soup_scene(&mut rng, n, reach, size);
        let rays = rays_for(&scene, &mut rng, rays);
        let hits = check_all(&format!("soup of {n}"), &scene, &rays);
        assert!(
            hits > rays.len() / 10 && hits < rays.len(),
            "soup of {n}: {hits} of {} rays hit; the rays test too little",
            rays.len()
        );
    }
}

/// Objects drawn over one another (an OBJ's groups on the same vertices,
/// duplicated objects): meshes equal in content share one structure, and
/// instances that coincide bit for bit enter the top level once, the first
/// in scene order being the one hit; n of them cost one per ray, not n.
#[test]
fn coincident_objects_enter_the_top_level_once() {
    let n = 2000;
    let square = || {
        Arc::new(quad(
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-1.0, 1.0, 0.0),
        ))
    };
    let lift = Affine3A::from_translation(Vec3::new(0.0, 0.0, 0.5));
    let mut objects: Vec<Object> = (0..n)
        // A mesh of its own each (as an OBJ's groups are), equal in content.
        .map(|i| mesh_object(&format!("g{i}"), &square(), 0, Affine3A::IDENTITY))
        .collect();
    // Not coincident: the same mesh elsewhere, and a sphere twice.
    objects.push(mesh_object("lifted", &square(), 0, lift));
    objects.push(sphere_object(
        "s",
        Vec3::new(3.0, 0.0, 0.0),
        0.5,
        0,
        Affine3A::IDENTITY,
    ));
    objects.push(sphere_object(
        "s again",
        Vec3::new(3.0, 0.0, 0.0),
        0.5,
        0,
        Affine3A::IDENTITY,
    ));
    let scene = geometry_scene(objects);
    let (meshes, _) = lightmesh_core::accel::distinct_meshes(&scene.objects);
    assert_eq!(meshes.len(), 1, "equal meshes share one structure");
    let accel = SceneAccel::build(&scene);
    accel.validate().unwrap();
    let single = SceneAccel::build(&geometry_scene(scene.objects[..1].to_vec()));
    // The stack of n squares once, the lifted square, one sphere.
    assert_eq!(accel.top_len(), 2 * single.top_len() + 1);

    let down = Ray::new(Vec3::new(0.2, 0.3, 5.0), Vec3::NEG_Z);
    let hit = accel.intersect(&down, f32::INFINITY).unwrap();
    assert_eq!(hit.instance, n as u32, "the lifted square is nearer");
    let up = Ray::new(Vec3::new(0.2, 0.3, -5.0), Vec3::Z);
    let hit = accel.intersect(&up, f32::INFINITY).unwrap();
    assert_eq!(hit.instance, 0, "the first of the stack is the one seen");
    let side = Ray::new(Vec3::new(3.0, 0.0, 5.0), Vec3::NEG_Z);
    assert_eq!(
        accel.intersect(&side, f32::INFINITY).unwrap().instance,
        n as u32 + 1
    );
    let mut rng = Rng::new(12);
    let rays = rays_for(&scene, &mut rng, 300);
    check_all("coincident squares", &scene, &rays);
}

#[test]
fn long_slivers_match_brute_force() {
    // Needle-like triangles: huge boxes around tiny areas.
    let mut rng = Rng::new(2);
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    for k in 0..2000u32 {
        let a = rng.vec_range(-5.0, 5.0);
        let dir = rng.unit_vector() * rng.range(1.0, 8.0);
        let side = rng.unit_vector() * rng.range(1e-4, 0.05);
        positions.extend([a, a + dir, a + dir * 0.5 + side]);
        indices.push([3 * k, 3 * k + 1, 3 * k + 2]);
    }
    let mesh = Arc::new(TriangleMesh::new(positions, indices));
    let scene = geometry_scene(vec![mesh_object("slivers", &mesh, 0, Affine3A::IDENTITY)]);
    let rays = rays_for(&scene, &mut rng, 1000);
    assert!(check_all("slivers", &scene, &rays) > 50);
}

#[test]
fn single_triangle_matches_brute_force() {
    let mesh = Arc::new(TriangleMesh::new(
        vec![
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.5, 0.5),
        ],
        vec![[0, 1, 2]],
    ));
    let scene = geometry_scene(vec![mesh_object("tri", &mesh, 0, Affine3A::IDENTITY)]);
    let mut rng = Rng::new(3);
    let rays = rays_for(&scene, &mut rng, 2000);
    let hits = check_all("single triangle", &scene, &rays);
    assert!(hits > 200, "{hits}");
    // Straight through the middle, from both sides.
    let accel = SceneAccel::build(&scene);
    for (o, d) in [
        (Vec3::new(0.0, 0.5, 5.0), -Vec3::Z),
        (Vec3::new(0.0, 0.5, -5.0), Vec3::Z),
    ] {
        let hit = accel.intersect(&Ray::new(o, d), f32::INFINITY).unwrap();
        assert_eq!((hit.instance, hit.prim), (0, 0));
        assert!((o + d * hit.t - Vec3::new(0.0, 0.5, 1.0 / 6.0)).length() < 1e-5);
    }
}

#[test]
fn empty_scenes_never_hit() {
    let empty_mesh = Arc::new(TriangleMesh::default());
    let no_triangles = Arc::new(TriangleMesh::new(vec![Vec3::ONE, Vec3::ZERO], vec![]));
    let mut rng = Rng::new(4);
    for (what, scene) in [
        ("no objects", geometry_scene(vec![])),
        (
            "meshes without triangles",
            geometry_scene(vec![
                mesh_object("empty", &empty_mesh, 0, Affine3A::IDENTITY),
                mesh_object(
                    "no triangles",
                    &no_triangles,
                    0,
                    Affine3A::from_rotation_x(1.0),
                ),
            ]),
        ),
    ] {
        let accel = SceneAccel::build(&scene);
        accel.validate().unwrap();
        assert!(accel.bounds().is_empty(), "{what}");
        let rays = rays_for(&scene, &mut rng, 200);
        assert_eq!(check_all(what, &scene, &rays), 0, "{what}");
        for r in &rays {
            assert!(accel.intersect(r, f32::INFINITY).is_none());
            assert!(!accel.occluded(r, f32::INFINITY));
        }
    }
}

/// Two shared meshes placed several times each (rotation, non-uniform scale,
/// translation, one mirrored), an untransformed copy, and spheres, some of
/// them transformed into ellipsoids.
fn instanced_scene(rng: &mut Rng) -> Scene {
    let ball = Arc::new(icosphere(2));
    let soup = Arc::new(triangle_soup(rng, 300, 1.0, 0.4));
    let mut objects = vec![mesh_object("ball", &ball, 0, Affine3A::IDENTITY)];
    for k in 0..6 {
        objects.push(mesh_object(
            &format!("ball {k}"),
            &ball,
            0,
            rng.transform(0.3, 2.5, 6.0),
        ));
    }
    for k in 0..4 {
        objects.push(mesh_object(
            &format!("soup {k}"),
            &soup,
            0,
            rng.transform(0.5, 2.0, 6.0),
        ));
    }
    objects.push(mesh_object(
        "mirrored soup",
        &soup,
        0,
        Affine3A::from_scale(Vec3::new(-1.0, 1.5, 1.0)) * Affine3A::from_translation(Vec3::X * 2.0),
    ));
    for k in 0..8 {
        let xf = if k % 2 == 0 {
            Affine3A::IDENTITY
        } else {
            rng.transform(0.4, 2.0, 5.0)
        };
        objects.push(sphere_object(
            &format!("sphere {k}"),
            rng.vec_range(-4.0, 4.0),
            rng.range(0.2, 1.5),
            0,
            xf,
        ));
    }
    geometry_scene(objects)
}

#[test]
fn instances_of_shared_meshes_and_spheres_match_brute_force() {
    for seed in 10..14 {
        let mut rng = Rng::new(seed);
        let scene = instanced_scene(&mut rng);
        let rays = rays_for(&scene, &mut rng, 1500);
        let hits = check_all(&format!("instances, seed {seed}"), &scene, &rays);
        assert!(hits > 300 && hits < rays.len(), "seed {seed}: {hits} hits");

        // Placements of one mesh share one bottom-level structure.
        let accel = SceneAccel::build(&scene);
        let blas_of = |i: usize| match &accel.instances[i].blas {
            Blas::Mesh(m) => m.clone(),
            Blas::Sphere(_) => panic!("object {i} is a mesh"),
        };
        for i in 1..7 {
            assert!(
                Arc::ptr_eq(&blas_of(0), &blas_of(i)),
                "ball {i} was rebuilt"
            );
        }
        assert!(Arc::ptr_eq(&blas_of(7), &blas_of(11)));
        assert!(!Arc::ptr_eq(&blas_of(0), &blas_of(7)));
    }
}

#[test]
fn rays_from_inside_spheres_and_ellipsoids_match_brute_force() {
    let mut rng = Rng::new(20);
    let objects: Vec<Object> = (0..150)
        .map(|k| {
            let xf = if k % 3 == 0 {
                Affine3A::IDENTITY
            } else {
                rng.transform(0.3, 3.0, 8.0)
            };
            sphere_object(
                &format!("s{k}"),
                rng.vec_range(-3.0, 3.0),
                rng.range(0.05, 2.0),
                0,
                xf,
            )
        })
        .collect();
    let scene = geometry_scene(objects);
    let mut rays = rays_for(&scene, &mut rng, 1000);
    // Rays starting at the centres of the spheres.
    for o in &scene.objects {
        if let Shape::Sphere(s) = &o.shape {
            let c = o.world_from_object.transform_point3(s.center);
            rays.push(Ray::new(c, rng.unit_vector()));
        }
    }
    let hits = check_all("spheres", &scene, &rays);
    assert!(hits > 400, "{hits}");
}

#[test]
fn set_transform_keeps_the_structure_valid_and_matches_the_moved_scene() {
    let mut rng = Rng::new(30);
    let mut scene = instanced_scene(&mut rng);
    let mut accel = SceneAccel::build(&scene);
    accel.validate().unwrap();
    let blas_before: Vec<_> = accel
        .instances
        .iter()
        .map(|i| match &i.blas {
            Blas::Mesh(m) => Some(Arc::as_ptr(m)),
            Blas::Sphere(_) => None,
        })
        .collect();
    for round in 0..4 {
        for _ in 0..3 {
            let i = rng.below(scene.objects.len());
            let xf = rng.transform(0.3, 2.5, 10.0);
            scene.objects[i].world_from_object = xf;
            accel.set_transform(i, xf);
            accel
                .validate()
                .unwrap_or_else(|e| panic!("validate after set_transform({i}): {e}"));
        }
        let rays = rays_for(&scene, &mut rng, 600);
        let hits = check_accel(&format!("moved, round {round}"), &scene, &accel, &rays);
        assert!(hits > 100, "{hits}");
    }
    // Moving instances rebuilt no bottom-level structure.
    for (inst, before) in accel.instances.iter().zip(blas_before) {
        if let Blas::Mesh(m) = &inst.blas {
            assert_eq!(Some(Arc::as_ptr(m)), before);
        }
    }
    // Moving an object far away changes the answers for rays aimed at it.
    let ray = Ray::new(Vec3::new(0.0, 0.0, 50.0), -Vec3::Z);
    accel.set_transform(0, Affine3A::IDENTITY);
    scene.objects[0].world_from_object = Affine3A::IDENTITY;
    assert!(accel.intersect(&ray, f32::INFINITY).is_some());
    for i in 0..scene.objects.len() {
        let far = Affine3A::from_translation(Vec3::new(1000.0, 0.0, 0.0));
        accel.set_transform(i, far);
        scene.objects[i].world_from_object = far;
    }
    accel.validate().unwrap();
    assert!(accel.intersect(&ray, f32::INFINITY).is_none());
    assert!(!accel.occluded(&ray, f32::INFINITY));
    assert!(!BruteForce { scene: &scene }.occluded(&ray, f32::INFINITY));
}

/// Round `round` of the edge-ray tests: 48 scaled, translated cubes and
/// spheres in a 4 x 4 x 3 block, near the origin, 37 m or 1000 m from it.
fn edge_scene(rng: &mut Rng, round: usize) -> Scene {
    let cube = Arc::new(subdivided_cube(4));
    let base = [0.0f32, 1000.0, 37.3][round % 3];
    let objects: Vec<Object> = (0..48)
        .map(|k| {
            let s = Vec3::new(
                rng.range(0.1, 3.0),
                rng.range(0.1, 3.0),
                rng.range(0.1, 3.0),
            );
            let t = Vec3::new(
                base + (k % 4) as f32 * 3.1 + rng.range(-0.5, 0.5),
                ((k / 4) % 4) as f32 * 2.9,
                (k / 16) as f32 * 3.3,
            );
            let xf = Affine3A::from_scale_rotation_translation(s, Default::default(), t);
            if k % 5 == 0 {
                sphere_object("sphere", Vec3::ZERO, 1.0, 0, xf)
            } else {
                mesh_object("cube", &cube, 0, xf)
            }
        })
        .collect();
    geometry_scene(objects)
}

/// A ray aimed a hair past an edge of one of `boxes`, its origin on the
/// plane of one of the box's faces and its direction nearly (or exactly)
/// parallel to it, with three segment lengths: unbounded, arbitrary, and
/// ending about at the edge.
fn edge_ray(rng: &mut Rng, boxes: &[Aabb]) -> (Ray, [f32; 3]) {
    let b = boxes[rng.below(boxes.len())];
    let a = rng.below(3);
    let (u, v) = ((a + 1) % 3, (a + 2) % 3);
    let mut target = Vec3::ZERO;
    target[a] = if rng.chance(0.5) { b.min[a] } else { b.max[a] };
    let cu = if rng.chance(0.5) { b.min[u] } else { b.max[u] };
    let cv = if rng.chance(0.5) { b.min[v] } else { b.max[v] };
    let eps = 10f32.powf(rng.range(-7.0, -3.0)) * (1.0 + cu.abs().max(cv.abs()));
    target[u] = cu + rng.range(-eps, eps);
    target[v] = cv + rng.range(-eps, eps);
    let angle = rng.range(0.0, std::f32::consts::TAU);
    let mut d = Vec3::ZERO;
    d[u] = angle.cos();
    d[v] = angle.sin();
    d[a] = [0.0f32, -0.0, 1e-30, -1e-30, 1e-7, 1e-36][rng.below(6)];
    let distance = rng.range(0.3, 8.0);
    // The origin on the face's plane (exactly, when d[a] is 0).
    let ray = Ray::new(target - d * distance, d);
    let t_max = [
        f32::INFINITY,
        distance * rng.range(0.5, 2.0),
        distance * (1.0 + rng.range(-1e-5, 1e-5)),
    ];
    (ray, t_max)
}
