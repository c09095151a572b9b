//! Mirror-reflected shading points and the reuse of mask groups across pixels.

use super::*;

#[test]
fn mirror_reflected_shading_points_use_the_light_mesh() {
    // The sphere over the plane and a vertical mirror quad at x = 3 facing -x,
    // with no light of its own (black, no highlight): what a mirror pixel
    // shows is only the reflected floor, around the shadow edge at x = 2.07.
    let plane = Arc::new(floor(6.0, 0.0));
    let mirror = Arc::new(quad(
        Vec3::new(3.0, 0.0, -3.0),
        Vec3::new(3.0, 3.0, -3.0),
        Vec3::new(3.0, 3.0, 3.0),
        Vec3::new(3.0, 0.0, 3.0),
    ));
    let mut scene = scene(
        vec![
            mesh_object("plane", &plane, 0, Affine3A::IDENTITY),
            sphere_object(
                "ball",
                Vec3::new(0.0, BALL_Y, 0.0),
                BALL_R,
                0,
                Affine3A::IDENTITY,
            ),
            mesh_object("mirror", &mirror, 1, Affine3A::IDENTITY),
        ],
        vec![
            Material::diffuse("white", Vec3::splat(0.8)),
            Material {
                albedo_texture: None,
                name: "mirror".into(),
                albedo: Vec3::ZERO,
                ks: 0.0,
                n: 1.0,
                kr: 0.9,
            },
        ],
        one_light(),
    );
    // From x = 1, the mirror's points at heights 0.5 - 0.8 reflect the floor
    // at x = 1.7 - 2.5, across the edge.
    scene.camera = Camera {
        position: Vec3::new(1.0, 2.0, 0.0),
        look_at: Vec3::new(3.0, 0.7, 0.0),
        up: Vec3::Y,
        hfov_deg: 60.0,
        width: 24,
        height: 24,
    };
    scene.validate().unwrap();
    let accel = SceneAccel::build(&scene);
    let mesh = mesh_for(&scene, &mesh_settings(0.05, 4.0));
    let (rrta, _, _) = render_method(&scene, &accel, Method::Rrta, None);
    let (lmm, counts, stats) = render_method(&scene, &accel, Method::Lmm, Some(&mesh));

    let hits = primary_hits(&scene, &accel);
    let primary = hits.iter().flatten().count() as u64;
    assert!(counts.reflection > 50, "{counts:?}");
    assert!(counts.shading_points > primary, "{counts:?}");
    assert_eq!(
        stats.shading_points, counts.shading_points,
        "every shading point, primary or reflected, uses the mesh"
    );
    // The mirror's own light is zero in both methods, so a mirror pixel that
    // differs shows a soft shadow seen in the mirror.
    let mirror_differs = hits
        .iter()
        .enumerate()
        .filter(|(px, h)| {
            h.is_some_and(|(hit, _)| hit.instance == 2) && rrta.pixels[*px] != lmm.pixels[*px]
        })
        .count();
    assert!(
        mirror_differs > 3,
        "{mirror_differs} mirror pixels show the soft shadow"
    );
}

/// LMM1 reuses a neighbourhood's mask groups where a pixel's candidates are
/// those of the last pixel lit through it: every pixel still gets exactly
/// what a fresh worker (with nothing to reuse) gives it, with one mask word
/// and with two.
#[test]
fn reused_mask_groups_light_pixels_as_fresh_ones_do() {
    let ring = |n: usize| -> Vec<Light> {
        (0..n)
            .map(|i| {
                let a = i as f32 / n as f32 * std::f32::consts::TAU;
                light(Vec3::new(3.0 * a.cos(), 8.0, 3.0 * a.sin()), 2.0)
            })
            .collect()
    };
    for lights in [two_lights(), ring(70)] {
        // Pixels 3 cm apart, a tenth of the mesh step.
        let scene = ball_scene(lights, 100, 1.5);
        let accel = SceneAccel::build(&scene);
        let mesh = mesh_for(&scene, &mesh_settings(0.3, 2.0));
        let (film, _, stats) = render_method(&scene, &accel, Method::Lmm1, Some(&mesh));
        let what = format!("{} lights", scene.lights.len());
        assert!(
            stats.reused * 10 > stats.shading_points && stats.updated * 10 > stats.shading_points,
            "{what}: {} of {} points reused groups, {} updated them",
            stats.reused,
            stats.shading_points,
            stats.updated
        );
        let lmm1 = Whitted::with_method(&scene, &accel, Method::Lmm1, Some(&mesh));
        let frame = scene.camera.frame();
        let (w, h) = (scene.camera.width, scene.camera.height);
        let brightest = film.pixels.iter().map(|p| p.x).fold(0.0, f32::max);
        let mut shadowed = 0;
        for j in 0..h {
            for i in 0..w {
                let mut fresh = Worker::default();
                let want = lmm1.radiance_in(&frame.ray(i, j, 0.5, 0.5), 0, &mut fresh);
                assert_eq!(fresh.lmm.reused, 0);
                let got = film.pixels[(j * w + i) as usize];
                assert_eq!(bits(got), bits(want), "{what}, pixel ({i}, {j})");
                shadowed += (want.x < 0.9 * brightest) as u32;
            }
        }
        assert!(
            shadowed > 100,
            "{what}: the view holds shade ({shadowed} pixels)"
        );
    }
}

/// A worker that updates its groups (LMM1) lights every pixel as a fresh
/// worker does, in whatever order it meets them: row order, reversed,
/// shuffled within windows (neighbours out of order) and fully shuffled;
/// with 1, 2 and 3 mask words.
#[test]
fn lmm1_group_updates_match_fresh_workers_in_any_pixel_order() {
    let ring = |n: usize, seed: u64| -> Vec<Light> {
        let mut r = lightmesh_core::rng::SplitMix64::new(seed);
        (0..n)
            .map(|i| {
                let a = i as f32 / n as f32 * std::f32::consts::TAU;
                let rad = 1.0 + 3.0 * r.f32();
                light(
                    Vec3::new(rad * a.cos(), 5.0 + 4.0 * r.f32(), rad * a.sin()),
                    2.0,
                )
            })
            .collect()
    };
    let mut updates = 0;
    for (n, seed) in [(9usize, 2u64), (65, 4), (150, 7)] {
        let scene = ball_scene(ring(n, seed), 40, 1.5);
        let accel = SceneAccel::build(&scene);
        let mesh = mesh_for(&scene, &mesh_settings(0.3, 2.0));
        let lmm1 = Whitted::with_method(&scene, &accel, Method::Lmm1, Some(&mesh));
        let frame = scene.camera.frame();
        let (w, h) = (scene.camera.width, scene.camera.height);
        let ray = |p: u32| frame.ray(p % w, p / w, 0.5, 0.5);
        let want: Vec<[u32; 3]> = (0..w * h)
            .map(|p| bits(lmm1.radiance_in(&ray(p), 0, &mut Worker::default())))
            .collect();
        let mut rng = lightmesh_core::rng::SplitMix64::new(seed * 77);
        let mut shuffle = |v: &mut [u32]| {
            for k in (1..v.len()).rev() {
                v.swap(k, (rng.next_u64() % (k as u64 + 1)) as usize);
            }
        };
        for order in ["rows", "reversed", "windows of 50", "shuffled"] {
            let mut pixels: Vec<u32> = (0..w * h).collect();
            match order {
                "reversed" => pixels.reverse(),
                "windows of 50" => pixels.chunks_mut(50).for_each(&mut shuffle),
                "shuffled" => shuffle(&mut pixels),
                _ => {}
            }
            let mut worker = Worker::default();
            for &p in &pixels {
                let got = lmm1.radiance_in(&ray(p), 0, &mut worker);
                assert_eq!(
                    bits(got),
                    want[p as usize],
                    "{n} lights, {order}, pixel {p}"
                );
            }
            updates += worker.lmm.updated;
        }
    }
    assert!(updates > 1000, "{updates} group updates");
}
