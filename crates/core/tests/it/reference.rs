//! The reference method (sphere lights integrated by Monte Carlo) against a
//! closed form, its convergence, its limit as the lights shrink, and its
//! independence of the thread count.

use crate::common;

use std::f32::consts::PI;
use std::sync::Arc;

use common::{Rng, floor, mesh_object, scene, sphere_object};
use lightmesh_core::integrator::{ShadingPoint, Whitted, Worker};
use lightmesh_core::prelude::*;

/// A shading point on a horizontal plane of albedo 0.8 at `p`, seen from above.
fn plane_point(p: Vec3) -> ShadingPoint {
    ShadingPoint {
        p,
        n_geom: Vec3::Y,
        n: Vec3::Y,
        rv: Vec3::Y,
        material: 0,
        albedo: Vec3::splat(0.8),
        offset_scale: 1.0,
    }
}

/// RMS relative error of the reference estimate of an unoccluded sphere
/// light over a diffuse plane, against the closed form, over `configs`
/// random placements, with `samples` directions each.
fn rms_error(samples: u32, configs: u32) -> f32 {
    let mut rng = Rng::new(5);
    let mut sum = 0.0;
    for c in 0..configs {
        // A light of radius R fully above the plane's horizon: the irradiance
        // of a uniform sphere is then that of a point at its centre,
        // E = I cos(beta) / d^2, so the diffuse radiance is albedo E / pi.
        let radius = rng.range(0.2, 1.0);
        let center = Vec3::new(
            rng.range(-3.0, 3.0),
            radius + rng.range(0.3, 3.0),
            rng.range(-3.0, 3.0),
        );
        let intensity = rng.range(1.0, 50.0);
        let albedo = 0.8;
        let mut s = scene(
            // A far-away triangle: the structure is not empty, nothing occludes.
            vec![mesh_object(
                "far",
                &Arc::new(floor(0.1, -100.0)),
                0,
                Affine3A::IDENTITY,
            )],
            vec![Material::diffuse("white", Vec3::splat(albedo))],
            vec![common::light(center, intensity)],
        );
        s.soft_light_radius = Some(radius);
        let accel = SceneAccel::build(&s);
        let tracer = Whitted::with_method(&s, &accel, Method::Reference { samples }, None);
        let sp = plane_point(Vec3::ZERO);
        let mut w = Worker::default();
        w.seed = c as u64 * 7919;
        let got = tracer.direct_reference(&sp, samples, &mut w).x;
        let d = center.length();
        let want = albedo * intensity * (center.y / d) / (PI * d * d);
        sum += ((got - want) / want).powi(2);
    }
    (sum / configs as f32).sqrt()
}

#[test]
fn converges_to_the_closed_form_of_an_unoccluded_sphere_light() {
    let errors: Vec<f32> = [1, 4, 16, 64, 256].map(|n| rms_error(n, 200)).to_vec();
    for pair in errors.windows(2) {
        assert!(
            pair[1] < pair[0] * 0.8,
            "error does not fall with samples: {errors:?}"
        );
    }
    assert!(
        errors[4] < 0.01,
        "256 samples: {:.4} relative error",
        errors[4]
    );
    // Stratified: faster than the 1/sqrt(N) of plain Monte Carlo (x4 samples
    // would only halve it).
    assert!(errors[4] < errors[2] * 0.5, "{errors:?}");
}

/// A sphere floating over a plane, one light above; camera looking down.
fn floating_sphere(radius: Option<f32>) -> Scene {
    let mut s = scene(
        vec![
            mesh_object("ground", &Arc::new(floor(4.0, 0.0)), 0, Affine3A::IDENTITY),
            sphere_object("ball", Vec3::new(0.0, 1.0, 0.0), 0.5, 0, Affine3A::IDENTITY),
        ],
        vec![Material::diffuse("white", Vec3::splat(0.8))],
        vec![common::light(Vec3::new(3.0, 4.0, 0.2), 30.0)],
    );
    s.camera = Camera {
        position: Vec3::new(0.0, 8.0, 0.01),
        look_at: Vec3::ZERO,
        up: Vec3::Z,
        hfov_deg: 50.0,
        width: 48,
        height: 48,
    };
    s.soft_light_radius = radius;
    s
}

fn render_method(s: &Scene, method: Method) -> Film {
    let accel = SceneAccel::build(s);
    let settings = RenderSettings::new(method, 1);
    render(s, &accel, &settings).unwrap().film
}

#[test]
fn tiny_lights_give_rrta_and_large_ones_soften_the_shadow() {
    let rrta = render_method(&floating_sphere(None), Method::Rrta);
    let tiny = render_method(
        &floating_sphere(Some(1e-3)),
        Method::Reference { samples: 4 },
    );
    let large = render_method(
        &floating_sphere(Some(0.6)),
        Method::Reference { samples: 64 },
    );
    let diff = |a: &Film, b: &Film| -> (f32, usize) {
        let mut max = 0.0f32;
        let mut differ = 0;
        for (p, q) in a.pixels.iter().zip(&b.pixels) {
            let d = (*p - *q).abs().max_element();
            max = max.max(d / q.max_element().max(1e-3));
            differ += (d > 0.02 * q.max_element().max(0.05)) as usize;
        }
        (max, differ)
    };
    let (_, tiny_differ) = diff(&tiny, &rrta);
    let (_, large_differ) = diff(&large, &rrta);
    // A 1 mm light: only pixels right on the sharp edge may differ; a 0.6 m
    // one softens a band around it.
    assert!(tiny_differ <= 12, "{tiny_differ} pixels differ from RRTA");
    assert!(
        large_differ > 4 * tiny_differ.max(8),
        "a 0.6 m light left the shadow sharp ({large_differ} px against {tiny_differ})"
    );
    // Where RRTA's sharp shadow is, the sphere light lets some light in, and
    // the shadow stays darker than the lit ground around it.
    let lit = rrta.get(2, 2).x;
    let shadowed: Vec<usize> = (0..rrta.pixels.len())
        .filter(|&i| rrta.pixels[i].x == 0.0)
        .collect();
    assert!(shadowed.len() > 20, "no sharp shadow in view");
    let mean = shadowed.iter().map(|&i| large.pixels[i].x).sum::<f32>() / shadowed.len() as f32;
    assert!(
        mean > 0.0 && mean < 0.7 * lit,
        "mean {mean} in the shadow, {lit} lit"
    );
}

#[test]
fn the_image_does_not_depend_on_the_thread_count() {
    let s = floating_sphere(Some(0.5));
    let films: Vec<Film> = [1, 3]
        .map(|t| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap();
            pool.install(|| render_method(&s, Method::Reference { samples: 16 }))
        })
        .to_vec();
    assert!(films[0].pixels == films[1].pixels);
}

#[test]
fn takes_each_lights_radius_or_the_default_and_needs_some_samples() {
    let method = Method::Reference { samples: 16 };
    // No radius anywhere: the median object size over the default divisor.
    let s = floating_sphere(None);
    let typical = lightmesh_core::lightmesh::typical_object_size(&s).unwrap();
    let default = typical / lightmesh_core::scene::DEFAULT_LIGHT_RADIUS_DIVISOR;
    assert_eq!(s.light_radii(), vec![default]);
    let by_default = render_method(&s, method);
    assert!(by_default.pixels == render_method(&floating_sphere(Some(default)), method).pixels);
    // A light's own radius wins over the scene's.
    let mut own = floating_sphere(Some(0.1));
    own.lights[0].radius = Some(default);
    assert!(by_default.pixels == render_method(&own, method).pixels);
    // Radius 0: a point light, RRTA's image exactly.
    let mut point = floating_sphere(Some(0.5));
    point.lights[0].radius = Some(0.0);
    assert!(render_method(&point, method).pixels == render_method(&point, Method::Rrta).pixels);
    let bad = RenderSettings::new(Method::Reference { samples: 0 }, 1);
    let accel = SceneAccel::build(&point);
    let e = render(&point, &accel, &bad).unwrap_err();
    assert_eq!(e.path, "light-samples");
    // Any count is stratified: 2 = 2 x 1, 8 = 4 x 2, 12 = 4 x 3, 16 = 4 x 4.
    use lightmesh_core::integrator::sample_grid;
    assert_eq!(
        [1, 2, 7, 8, 12, 16].map(sample_grid),
        [(1, 1), (2, 1), (7, 1), (4, 2), (4, 3), (4, 4)]
    );
    let two = render_method(&point, Method::Reference { samples: 2 });
    assert!(two.pixels.iter().all(|p| p.is_finite()));
}
