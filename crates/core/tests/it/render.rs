//! Whole renders: the image does not depend on the number of threads (nor on
//! the accelerator), and degenerate but legal geometry renders without NaN.

use crate::common;

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::*;
use lightmesh_core::prelude::*;

/// Floor, a soup of triangles large enough for a parallel BVH build, shared
/// icosphere instances, spheres (some transformed), a mirror sphere and a
/// mirror quad, three lights.
fn busy_scene(soup_size: usize) -> Scene {
    let mut rng = Rng::new(7);
    let floor_mesh = Arc::new(floor(30.0, 0.0));
    let mut soup = triangle_soup(&mut rng, soup_size, 2.0, 0.25);
    for p in &mut soup.positions {
        *p += Vec3::new(-2.5, 2.5, -1.0);
    }
    let soup = Arc::new(soup);
    let ball = Arc::new(icosphere(3));
    let mirror_quad = Arc::new(quad(
        Vec3::new(-6.0, 0.0, -4.0),
        Vec3::new(-6.0, 5.0, -4.0),
        Vec3::new(6.0, 5.0, -5.0),
        Vec3::new(6.0, 0.0, -5.0),
    ));
    let mut objects = vec![
        mesh_object("floor", &floor_mesh, 0, Affine3A::IDENTITY),
        mesh_object("soup", &soup, 1, Affine3A::IDENTITY),
        mesh_object("mirror quad", &mirror_quad, 2, Affine3A::IDENTITY),
        sphere_object(
            "mirror ball",
            Vec3::new(0.0, 1.0, 0.0),
            1.0,
            2,
            Affine3A::IDENTITY,
        ),
    ];
    for k in 0..3 {
        objects.push(mesh_object(
            &format!("ball {k}"),
            &ball,
            3,
            Affine3A::from_scale_rotation_translation(
                Vec3::new(0.6, 0.4 + 0.2 * k as f32, 0.6),
                rng.rotation(),
                Vec3::new(1.5 + 1.2 * k as f32, 0.6, 1.0),
            ),
        ));
    }
    for k in 0..8 {
        let xf = if k % 2 == 0 {
            Affine3A::IDENTITY
        } else {
            rng.transform(0.5, 1.5, 0.0)
        };
        objects.push(sphere_object(
            &format!("sphere {k}"),
            Vec3::new(-4.0 + k as f32, 0.35, 2.5),
            0.35,
            1 + (k % 3),
            xf,
        ));
    }
    let materials = vec![
        Material::diffuse("ground", Vec3::splat(0.75)),
        Material {
            albedo_texture: None,
            name: "red".into(),
            albedo: Vec3::new(0.8, 0.12, 0.1),
            ks: 0.4,
            n: 40.0,
            kr: 0.0,
        },
        Material {
            albedo_texture: None,
            name: "mirror".into(),
            albedo: Vec3::splat(0.1),
            ks: 0.6,
            n: 100.0,
            kr: 0.8,
        },
        Material {
            albedo_texture: None,
            name: "blue".into(),
            albedo: Vec3::new(0.12, 0.25, 0.8),
            ks: 0.4,
            n: 40.0,
            kr: 0.0,
        },
    ];
    let lights = vec![
        Light {
            kind: LightKind::Point,
            range: None,
            radius: None,
            position: Vec3::new(4.0, 7.0, 5.0),
            color: Vec3::new(1.0, 0.95, 0.85),
            intensity: 160.0,
        },
        Light {
            kind: LightKind::Point,
            range: None,
            radius: None,
            position: Vec3::new(-6.0, 5.0, 3.0),
            color: Vec3::new(0.55, 0.65, 1.0),
            intensity: 70.0,
        },
        Light {
            kind: LightKind::Point,
            range: None,
            radius: None,
            position: Vec3::new(2.0, 6.0, -3.0),
            color: Vec3::new(1.0, 0.75, 0.5),
            intensity: 70.0,
        },
    ];
    let mut s = scene(objects, materials, lights);
    s.camera = Camera {
        position: Vec3::new(0.0, 3.2, 9.5),
        look_at: Vec3::new(0.0, 0.9, 0.0),
        up: Vec3::Y,
        hfov_deg: 60.0,
        width: 48,
        height: 36,
    };
    s.validate().unwrap();
    s
}

fn render_in_pool(scene: &Scene, threads: usize, settings: &RenderSettings) -> (Film, RayCounts) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        // The bottom level of the soup (> 4096 triangles) is itself built in parallel.
        let accel = SceneAccel::build(scene);
        accel.validate().unwrap();
        let rows = AtomicUsize::new(0);
        let options = RenderOptions {
            progress: Some(&rows),
            ..Default::default()
        };
        let out = render_with(scene, &accel, settings, options).unwrap();
        assert_eq!(rows.load(Ordering::Relaxed), scene.camera.height as usize);
        split(out)
    })
}

/// The image and the ray counts of a render.
fn split(out: RenderOutput) -> (Film, RayCounts) {
    (out.film, out.rays)
}

#[test]
fn images_do_not_depend_on_the_thread_count() {
    let scene = sized(busy_scene(5000), 48, 36);
    let settings = RenderSettings::new(Method::Rrta, 4);
    let (film1, counts1) = render_in_pool(&scene, 1, &settings);

    // The image is worth comparing: lit, shadowed, with reflections.
    assert!(film1.pixels.iter().all(|p| p.is_finite()));
    let lit = film1
        .pixels
        .iter()
        .filter(|p| p.max_element() > 0.05)
        .count();
    assert!(lit > film1.pixels.len() / 2, "{lit} lit pixels");
    assert_eq!(counts1.camera, 48 * 36 * 4);
    assert!(
        counts1.reflection > 500 && counts1.shadow > counts1.camera,
        "{counts1:?}"
    );

    for threads in [2, 3] {
        let (film, counts) = render_in_pool(&scene, threads, &settings);
        assert_eq!(counts, counts1, "ray counts with {threads} threads");
        assert_eq!((film.width, film.height), (48, 36));
        for (k, (a, b)) in film.pixels.iter().zip(&film1.pixels).enumerate() {
            assert_eq!(
                a.to_array().map(f32::to_bits),
                b.to_array().map(f32::to_bits),
                "pixel {k} differs with {threads} threads: {a:?} vs {b:?}"
            );
        }
    }
}

#[test]
fn the_accelerator_does_not_change_the_image() {
    let scene = sized(busy_scene(300), 32, 24);
    let settings = RenderSettings::new(Method::Rrta, 1);
    let accel = SceneAccel::build(&scene);
    let rows = AtomicUsize::new(0);
    let options = RenderOptions {
        progress: Some(&rows),
        ..Default::default()
    };
    let (a, ca) = split(render_with(&scene, &accel, &settings, options).unwrap());
    let brute = BruteForce { scene: &scene };
    let (b, cb) = split(render_with(&scene, &brute, &settings, options).unwrap());
    assert_eq!(rows.load(Ordering::Relaxed), 48);
    assert_eq!(ca.camera, cb.camera);
    // Ties between primitives may resolve differently; allow a few pixels.
    let differ = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .filter(|(p, q)| (**p - **q).abs().max_element() > 1e-4)
        .count();
    assert!(differ <= a.pixels.len() / 100, "{differ} pixels differ");
    assert!(ca.shadow.abs_diff(cb.shadow) <= ca.shadow / 100);
}

/// The SSE (portable) traversal, whatever the CPU: what machines without AVX2 run.
struct Portable<'a>(&'a SceneAccel);

impl Accelerator for Portable<'_> {
    fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        self.0.intersect_portable(ray, t_max)
    }
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.0.occluded_portable(ray, t_max)
    }
    fn placement(&self, object: u32) -> lightmesh_core::accel::Placement {
        self.0.placement(object)
    }
}

#[test]
fn the_portable_traversal_gives_the_same_hits_and_image() {
    let scene = busy_scene(3000);
    let accel = SceneAccel::build(&scene);
    let portable = Portable(&accel);
    let mut rng = Rng::new(91);
    let bounds = accel.bounds();
    for k in 0..20_000 {
        let o = rng.in_box(bounds);
        let d = rng.unit_vector();
        let t_max = if k % 2 == 0 {
            f32::INFINITY
        } else {
            rng.range(0.01, 10.0)
        };
        let ray = Ray::new(o, d);
        assert_eq!(
            accel.intersect(&ray, t_max),
            portable.intersect(&ray, t_max),
            "ray {k}: {ray:?}"
        );
        assert_eq!(
            accel.occluded(&ray, t_max),
            portable.occluded(&ray, t_max),
            "ray {k}: {ray:?}"
        );
    }
    let settings = RenderSettings::new(Method::Rrta, 1);
    let (a, ca) = split(render(&scene, &accel, &settings).unwrap());
    let (b, cb) = split(render(&scene, &portable, &settings).unwrap());
    assert_eq!(ca, cb);
    assert!(
        a.pixels == b.pixels,
        "the two traversals give different images"
    );
}

#[test]
fn moving_an_object_in_the_accelerator_moves_it_in_the_image() {
    // A white floor at y = 0 under a light at 2 m; the camera looks straight down.
    let floor_mesh = Arc::new(floor(5.0, 0.0));
    let mut scene = scene(
        vec![mesh_object("floor", &floor_mesh, 0, Affine3A::IDENTITY)],
        vec![Material::diffuse("white", Vec3::ONE)],
        vec![light(Vec3::new(0.0, 2.0, 0.0), 10.0)],
    );
    scene.camera = Camera {
        position: Vec3::new(0.0, 1.5, 0.0),
        look_at: Vec3::ZERO,
        up: Vec3::Z,
        hfov_deg: 10.0,
        width: 3,
        height: 3,
    };
    let mut accel = SceneAccel::build(&scene);
    let settings = RenderSettings::default();
    let centre = |accel: &SceneAccel| render(&scene, accel, &settings).unwrap().film.get(1, 1).x;
    let before = centre(&accel);
    assert!(
        (before - 10.0 / (4.0 * std::f32::consts::PI)).abs() < 1e-3,
        "{before}"
    );
    // Raise the floor by 0.5 m through the accelerator alone: the light is now
    // 1.5 m away, so the centre brightens by (2 / 1.5)^2.
    accel.set_transform(0, Affine3A::from_translation(Vec3::new(0.0, 0.5, 0.0)));
    let after = centre(&accel);
    let expected = 10.0 / (std::f32::consts::PI * 1.5 * 1.5);
    assert!(
        (after - expected).abs() < 1e-3,
        "{after} instead of {expected}"
    );
}
