//! More than 64 lights: masks of several words, and LMM without a fitting mesh.

use super::*;

#[test]
fn a_hundred_lights_use_masks_of_two_words() {
    // Four clusters of 25 lights round the sphere, interleaved (light i is in
    // cluster i % 4), so both mask words hold lit and shadowed bits.
    let bases = [
        Vec3::new(3.0, 9.0, 0.0),
        Vec3::new(-3.0, 9.0, 0.0),
        Vec3::new(0.0, 9.0, 3.0),
        Vec3::new(0.0, 9.0, -3.0),
    ];
    let lights: Vec<Light> = (0..100)
        .map(|i| {
            let j = i / 4;
            let jitter = Vec3::new(0.02 * (j % 5) as f32, 0.0, 0.02 * (j / 5) as f32);
            light(bases[i % 4] + jitter, 2.0)
        })
        .collect();
    let scene = ball_scene(lights, 32, 4.5);
    let accel = SceneAccel::build(&scene);
    let (h, k) = (0.1, 2.0);
    let mesh = mesh_for(&scene, &mesh_settings(h, k));
    assert_eq!((mesh.lights(), mesh.words()), (100, 2));
    let r = mesh.outer().unwrap().radius;
    let (rrta, _, _) = render_method(&scene, &accel, Method::Rrta, None);
    let (lmm, _, stats) = render_method(&scene, &accel, Method::Lmm, Some(&mesh));
    assert_eq!(stats.mesh.segments, stats.mesh.computed * 100);

    // Whether x sees light i depends on dist(C, segment x L_i) - R, which is
    // 1-Lipschitz in x: a pixel whose margin exceeds r (+ h + 2 cm) for every
    // light has candidates that all agree with it.
    let centre = Vec3::new(0.0, BALL_Y, 0.0);
    let (mut compared, mut mixed_high, mut mixed_low, mut differ) = (0, 0, 0, 0);
    for (px, hit) in primary_hits(&scene, &accel).iter().enumerate() {
        let Some((hit, sp)) = hit else { continue };
        if hit.instance != PLANE {
            continue;
        }
        let clearance: Vec<f32> = scene
            .lights
            .iter()
            .map(|l| segment_distance(centre, sp.p, l.position) - BALL_R)
            .collect();
        let (a, b) = (rrta.pixels[px], lmm.pixels[px]);
        if bits(a) != bits(b) {
            differ += 1;
        }
        if clearance.iter().all(|c| c.abs() > r + h + 0.02) {
            compared += 1;
            assert_eq!(bits(a), bits(b), "pixel {px} at {}: {a} vs {b}", sp.p);
            let mixed = |lo: usize, hi: usize| {
                let c = &clearance[lo..hi];
                c.iter().any(|&c| c > 0.0) && c.iter().any(|&c| c < 0.0)
            };
            mixed_low += mixed(0, 64) as u32;
            mixed_high += mixed(64, 100) as u32;
        }
    }
    assert!(compared > 200, "{compared} pixels compared");
    assert!(
        mixed_low > 20 && mixed_high > 20,
        "pixels compared with lit and shadowed lights in word 0: {mixed_low}, in word 1: {mixed_high}"
    );
    assert!(differ > 10, "{differ} pixels differ near the shadow edges");
}

#[test]
fn lmm_without_a_fitting_mesh_is_an_error() {
    let scene = ball_scene(two_lights(), 4, 3.5);
    let accel = SceneAccel::build(&scene);
    let rows = AtomicUsize::new(0);
    let one = LightMesh::new(&mesh_settings(0.1, 2.0), scene.bounds(), &one_light()).unwrap();
    for method in [Method::Lmm, Method::Lmm1] {
        for mesh in [None, Some(&one)] {
            let options = RenderOptions {
                mesh,
                progress: Some(&rows),
                ..Default::default()
            };
            let e = render_with(&scene, &accel, &RenderSettings::new(method, 1), options)
                .expect_err("LMM needs a mesh over the scene's lights");
            assert_eq!(e.path, "light_mesh", "{e}");
            assert!(
                e.message
                    .contains("needs a light mesh over the scene's 2 lights")
            );
        }
    }
    assert_eq!(
        rows.load(std::sync::atomic::Ordering::Relaxed),
        0,
        "nothing was rendered"
    );
    // RRTA needs none.
    let options = RenderOptions {
        progress: Some(&rows),
        ..Default::default()
    };
    assert!(
        render_with(
            &scene,
            &accel,
            &RenderSettings::new(Method::Rrta, 1),
            options
        )
        .is_ok()
    );
}
