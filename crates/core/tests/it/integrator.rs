//! Analytic scenes for the Whitted integrator (pbrt-v4 `integrators_test`):
//! every expected value follows from the shading model of
//! `assets/reference/scenes/README.md`,
//! `L = sum Vis Li [albedo max(0, N.w) + ks max(0, w.Rv)^n] + kr L(reflected)`
//! with `Li = I c / (pi d^2)`.

use crate::common;

use std::f32::consts::PI;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::*;
use lightmesh_core::film::linear_to_srgb8;
use lightmesh_core::integrator::Whitted;
use lightmesh_core::prelude::*;

fn assert_close(what: &str, got: Vec3, want: Vec3, tol: f32) {
    let err = (got - want).abs().max_element();
    assert!(
        err <= tol * want.abs().max_element().max(1.0),
        "{what}: got {got:?}, want {want:?} (error {err:e})"
    );
}

/// Renders the single pixel of a 1x1 camera at `eye` looking at `look_at`: its
/// ray is exactly the view direction.
fn pixel(scene: &Scene, eye: Vec3, look_at: Vec3) -> (Vec3, RayCounts) {
    let mut s = scene.clone();
    let f = (look_at - eye).normalize();
    s.camera = Camera {
        position: eye,
        look_at,
        up: if f.y.abs() > 0.9 { Vec3::Z } else { Vec3::Y },
        hfov_deg: 30.0,
        width: 1,
        height: 1,
    };
    s.validate().expect("test scenes are valid");
    let accel = SceneAccel::build(&s);
    let rows = AtomicUsize::new(0);
    let options = RenderOptions {
        progress: Some(&rows),
        ..Default::default()
    };
    let out = render_with(&s, &accel, &RenderSettings::default(), options).unwrap();
    assert_eq!(rows.load(Ordering::Relaxed), 1);
    (out.film.get(0, 0), out.rays)
}

/// Radiance along one ray, straight from the integrator.
fn radiance(scene: &Scene, ray: Ray) -> Vec3 {
    let accel = SceneAccel::build(scene);
    Whitted::new(scene, &accel).radiance(&ray, 0, &mut RayCounts::default())
}

fn diffuse(albedo: Vec3) -> Material {
    Material::diffuse("diffuse", albedo)
}

fn plane_scene(material: Material, lights: Vec<Light>) -> Scene {
    let plane = Arc::new(floor(20.0, 0.0));
    scene(
        vec![mesh_object("plane", &plane, 0, Affine3A::IDENTITY)],
        vec![material],
        lights,
    )
}

/// `Li * albedo * cos(theta)` for a point light over the plane `y = 0` at `p`.
fn lambert(light: &Light, albedo: Vec3, p: Vec3) -> Vec3 {
    let to = light.position - p;
    let d2 = to.length_squared();
    let cos = to.y / d2.sqrt();
    light.color * albedo * (light.intensity * cos / (PI * d2))
}

#[test]
fn calibration_white_plane_under_a_10_w_sr_light_at_2_m() {
    let s = plane_scene(
        diffuse(Vec3::ONE),
        vec![light(Vec3::new(0.0, 2.0, 0.0), 10.0)],
    );
    let (l, counts) = pixel(&s, Vec3::new(0.0, 1.0, 0.0), Vec3::ZERO);
    let want = 10.0 / (4.0 * PI);
    assert!((want - 0.795_774_7).abs() < 1e-6);
    assert_close("linear", l, Vec3::splat(want), 1e-4);
    assert!((l.x - 0.7958).abs() < 1e-4);
    assert_eq!(linear_to_srgb8(l.x), 230);
    let film = Film {
        width: 1,
        height: 1,
        pixels: vec![l],
        alpha: None,
        aovs: None,
    };
    assert_eq!(film.to_srgb8(), vec![230, 230, 230]);
    assert_eq!(
        counts,
        RayCounts {
            camera: 1,
            shadow: 1,
            reflection: 0,
            shading_points: 1,
            ..Default::default()
        }
    );
}

#[test]
fn lambert_follows_inverse_square_and_cosine_falloff() {
    let albedo = Vec3::new(0.8, 0.6, 0.4);
    let lamp = Light {
        kind: LightKind::Point,
        range: None,
        radius: None,
        position: Vec3::new(0.0, 2.0, 0.0),
        color: Vec3::new(1.0, 0.5, 0.25),
        intensity: 30.0,
    };
    let s = plane_scene(diffuse(albedo), vec![lamp.clone()]);
    // Off-axis points, seen from oblique directions (diffuse: view independent).
    for p in [
        Vec3::new(0.5, 0.0, 0.0),
        Vec3::new(1.0, 0.0, -1.0),
        Vec3::new(-2.0, 0.0, 1.5),
        Vec3::new(3.0, 0.0, 4.0),
        Vec3::new(-6.0, 0.0, -5.0),
    ] {
        let want = lambert(&lamp, albedo, p);
        for eye in [p + Vec3::new(0.3, 1.0, 0.2), p + Vec3::new(-2.0, 0.5, 1.0)] {
            let (l, _) = pixel(&s, eye, p);
            assert_close(&format!("point {p:?} from {eye:?}"), l, want, 1e-4);
        }
    }
    // Inverse square: the light twice as high gives a quarter.
    let p = Vec3::ZERO;
    let eye = Vec3::new(0.5, 1.0, 0.0);
    let near = pixel(&s, eye, p).0;
    let mut far = s.clone();
    far.lights[0].position = Vec3::new(0.0, 4.0, 0.0);
    assert_close("inverse square", pixel(&far, eye, p).0 * 4.0, near, 1e-4);
    // Cosine: the same distance at 60 degrees from the normal gives a half.
    let mut tilted = s.clone();
    tilted.lights[0].position = Vec3::new(3f32.sqrt(), 1.0, 0.0);
    assert_close("cosine", pixel(&tilted, eye, p).0 * 2.0, near, 1e-4);
    // Grazing: a light in the plane's own plane contributes nothing.
    let mut grazing = s.clone();
    grazing.lights[0].position = Vec3::new(2.0, 0.0, 0.0);
    assert_eq!(pixel(&grazing, eye, p).0, Vec3::ZERO);
}

#[test]
fn phong_highlight_matches_the_unnormalised_lobe() {
    let (albedo, ks, n) = (0.2, 0.5, 20.0);
    let m = Material {
        albedo_texture: None,
        name: "shiny".into(),
        albedo: Vec3::splat(albedo),
        ks,
        n,
        kr: 0.0,
    };
    let lamp = light(Vec3::new(0.0, 2.0, 0.0), 10.0);
    let s = plane_scene(m, vec![lamp]);
    let li = 10.0 / (PI * 4.0);
    for beta_deg in [0.0f32, 10.0, 20.0, 45.0, 70.0] {
        // Viewer at angle beta from the normal: Rv is at angle beta on the
        // other side, so w . Rv = cos(beta) for the light straight above.
        let beta = beta_deg.to_radians();
        let v = Vec3::new(beta.sin(), beta.cos(), 0.0);
        let l = radiance(&s, Ray::new(v * 3.0, -v));
        let want = li * (albedo + ks * beta.cos().powf(n));
        assert_close(&format!("beta {beta_deg}"), l, Vec3::splat(want), 1e-4);

        // The light at the mirror direction: the full ks, and Lambert cos(beta).
        let mut at_mirror = s.clone();
        at_mirror.lights[0].position = Vec3::new(-beta.sin(), beta.cos(), 0.0) * 2.0;
        let l = radiance(&at_mirror, Ray::new(v * 3.0, -v));
        let want = li * (albedo * beta.cos() + ks);
        assert_close(
            &format!("mirror direction, beta {beta_deg}"),
            l,
            Vec3::splat(want),
            1e-4,
        );
    }
    // The same at 20 degrees as a literal (computed in f64):
    // (0.2 + 0.5 cos(20 deg)^20) 10 / (4 pi) = (0.2 + 0.144107) 0.795775 = 0.273832.
    let v = Vec3::new(20f32.to_radians().sin(), 20f32.to_radians().cos(), 0.0);
    let l = radiance(&s, Ray::new(v * 3.0, -v));
    assert_close("literal", l, Vec3::splat(0.273_832), 1e-5);
}

/// A diffuse floor lit from above and a vertical mirror quad in the plane
/// `x = 2`, facing -x.
fn mirror_scene(kr: f32, max_depth: u32) -> Scene {
    let floor_mesh = Arc::new(floor(20.0, 0.0));
    let mirror = Arc::new(quad(
        Vec3::new(2.0, 0.5, -3.0),
        Vec3::new(2.0, 4.0, -3.0),
        Vec3::new(2.0, 4.0, 3.0),
        Vec3::new(2.0, 0.5, 3.0),
    ));
    let mut s = scene(
        vec![
            mesh_object("floor", &floor_mesh, 0, Affine3A::IDENTITY),
            mesh_object("mirror", &mirror, 1, Affine3A::IDENTITY),
        ],
        vec![
            diffuse(Vec3::new(0.7, 0.5, 0.3)),
            Material {
                albedo_texture: None,
                name: "mirror".into(),
                albedo: Vec3::ZERO,
                ks: 0.0,
                n: 1.0,
                kr,
            },
        ],
        vec![light(Vec3::new(0.0, 3.0, 0.0), 20.0)],
    );
    s.max_depth = max_depth;
    s
}

#[test]
fn a_mirror_returns_kr_times_what_it_reflects() {
    let eye = Vec3::new(-1.0, 2.0, 0.5);
    let m = Vec3::new(2.0, 1.5, 0.2);
    // The reflected ray and the floor point it meets.
    let d = (m - eye).normalize();
    let d_reflected = Vec3::new(-d.x, d.y, d.z);
    let p = m + d_reflected * (m.y / -d_reflected.y);
    assert!(p.y.abs() < 1e-5 && p.x < 2.0);

    for kr in [1.0, 0.5] {
        let s = mirror_scene(kr, 5);
        // The floor point seen directly, along the same direction.
        let (direct, _) = pixel(&s, p - d_reflected, p);
        assert!(
            direct.min_element() > 0.01,
            "the floor point is lit: {direct:?}"
        );
        assert_close(
            "direct",
            direct,
            lambert(&s.lights[0], s.materials[0].albedo, p),
            1e-4,
        );
        let (through, counts) = pixel(&s, eye, m);
        assert_close(&format!("kr = {kr}"), through, direct * kr, 1e-4);
        // One reflection ray; no shadow ray for the mirror (it has no direct term).
        assert_eq!(
            counts,
            RayCounts {
                camera: 1,
                shadow: 1,
                reflection: 1,
                shading_points: 2,
                ..Default::default()
            }
        );
    }
}

#[test]
fn max_depth_limits_the_mirror_bounces() {
    let eye = Vec3::new(-1.0, 2.0, 0.5);
    let m = Vec3::new(2.0, 1.5, 0.2);
    // Depth 1: primary rays only; the mirror shows black.
    let (l, counts) = pixel(&mirror_scene(1.0, 1), eye, m);
    assert_eq!(l, Vec3::ZERO);
    assert_eq!(counts.reflection, 0);
    let (l, _) = pixel(&mirror_scene(1.0, 2), eye, m);
    assert!(l.min_element() > 0.01);

    // Two facing mirrors: each extra level adds one more reflection ray.
    let mut s = mirror_scene(0.5, 1);
    let back = Arc::new(quad(
        Vec3::new(-2.0, 0.5, -3.0),
        Vec3::new(-2.0, 4.0, -3.0),
        Vec3::new(-2.0, 4.0, 3.0),
        Vec3::new(-2.0, 0.5, 3.0),
    ));
    s.objects
        .push(mesh_object("back mirror", &back, 1, Affine3A::IDENTITY));
    s.objects.remove(0); // no floor: the mirrors see only each other
    let eye = Vec3::new(0.0, 2.0, 0.0);
    for depth in 1..=6 {
        s.max_depth = depth;
        let (l, counts) = pixel(&s, eye, Vec3::new(2.0, 2.0, 0.0));
        assert_eq!(counts.reflection, depth as u64 - 1, "depth {depth}");
        assert_eq!(counts.shading_points, depth as u64, "depth {depth}");
        assert_eq!(l, Vec3::ZERO);
    }
}

#[test]
fn an_occluder_between_light_and_plane_casts_a_black_shadow() {
    let lamp = light(Vec3::new(0.0, 4.0, 0.0), 10.0);
    let base = plane_scene(diffuse(Vec3::ONE), vec![lamp.clone()]);
    let mut with_sphere = base.clone();
    with_sphere.objects.push(sphere_object(
        "ball",
        Vec3::new(0.0, 2.0, 0.0),
        0.5,
        0,
        Affine3A::IDENTITY,
    ));
    let mut with_quad = base.clone();
    let blocker = Arc::new(floor(0.3, 2.0));
    with_quad
        .objects
        .push(mesh_object("blocker", &blocker, 0, Affine3A::IDENTITY));
    for (what, s) in [("sphere", &with_sphere), ("quad", &with_quad)] {
        let below = Vec3::new(0.1, 0.0, -0.05);
        let eye = below + Vec3::new(1.0, 1.0, 0.0);
        assert!(pixel(&base, eye, below).0.min_element() > 0.1);
        assert_eq!(pixel(s, eye, below).0, Vec3::ZERO, "{what}: shadow");
        // Outside the shadow the point keeps its full value.
        let lit = Vec3::new(3.0, 0.0, 0.0);
        let (l, _) = pixel(s, lit + Vec3::new(0.5, 1.0, 0.0), lit);
        assert_close(what, l, lambert(&lamp, Vec3::ONE, lit), 1e-4);
    }
}

#[test]
fn lights_behind_a_surface_contribute_nothing() {
    let above = light(Vec3::new(0.0, 2.0, 0.0), 10.0);
    let below = light(Vec3::new(0.5, -2.0, 0.0), 50.0);
    let p = Vec3::ZERO;
    let eye = Vec3::new(0.0, 1.0, 0.5);
    let only_below = plane_scene(diffuse(Vec3::ONE), vec![below.clone()]);
    assert_eq!(pixel(&only_below, eye, p).0, Vec3::ZERO);
    let both = plane_scene(diffuse(Vec3::ONE), vec![above.clone(), below]);
    assert_close(
        "above only",
        pixel(&both, eye, p).0,
        lambert(&above, Vec3::ONE, p),
        1e-4,
    );

    // Shading normals tilted towards a light that lies behind the geometric
    // plane do not let it in: the surface itself hides it.
    let mut plane = floor(20.0, 0.0);
    plane.normals = Some(vec![Vec3::new(1.0, 0.2, 0.0).normalize(); 4]);
    let plane = Arc::new(plane);
    let side = light(Vec3::new(5.0, -0.5, 0.0), 50.0);
    let s = scene(
        vec![mesh_object("bent", &plane, 0, Affine3A::IDENTITY)],
        vec![diffuse(Vec3::ONE)],
        vec![side],
    );
    assert_eq!(pixel(&s, eye, p).0, Vec3::ZERO);
    // ... while the same light above the plane is shaded with the bent normal.
    let mut s2 = s.clone();
    s2.lights[0].position = Vec3::new(5.0, 0.5, 0.0);
    let w = (s2.lights[0].position - p).normalize();
    let n = Vec3::new(1.0, 0.2, 0.0).normalize();
    let want = 50.0 * n.dot(w) / (PI * s2.lights[0].position.length_squared());
    assert_close("bent normal", pixel(&s2, eye, p).0, Vec3::splat(want), 1e-4);
}

#[test]
fn surfaces_are_two_sided() {
    // The underside of a plane, seen and lit from below.
    let lamp = light(Vec3::new(0.0, -2.0, 0.0), 10.0);
    let s = plane_scene(diffuse(Vec3::new(0.5, 1.0, 0.25)), vec![lamp]);
    let (l, _) = pixel(&s, Vec3::new(0.0, -1.0, 0.3), Vec3::ZERO);
    assert_close(
        "underside",
        l,
        Vec3::new(0.5, 1.0, 0.25) * (10.0 / (4.0 * PI)),
        1e-4,
    );
    // The inside of a sphere, lit from its centre: d = R, cos = 1.
    let r = 3.0;
    let s = scene(
        vec![sphere_object("shell", Vec3::ZERO, r, 0, Affine3A::IDENTITY)],
        vec![diffuse(Vec3::splat(0.6))],
        vec![light(Vec3::ZERO, 10.0)],
    );
    let (l, _) = pixel(&s, Vec3::new(0.2, -0.1, 0.3), Vec3::new(1.0, 2.0, 0.5));
    assert_close("inside", l, Vec3::splat(0.6 * 10.0 / (PI * r * r)), 1e-4);
}

#[test]
fn the_background_is_seen_but_lights_nothing() {
    let sky = Vec3::new(0.2, 0.3, 0.4);
    let mut s = plane_scene(diffuse(Vec3::ONE), vec![]);
    s.background = sky;
    // Misses return the background exactly.
    assert_eq!(
        pixel(&s, Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 5.0, 1.0)).0,
        sky
    );
    // A plane without lights is black, not lit by the background.
    assert_eq!(
        pixel(&s, Vec3::new(0.0, 1.0, 0.0), Vec3::ZERO).0,
        Vec3::ZERO
    );
    // With a light, the plane has exactly the light's contribution.
    let lamp = light(Vec3::new(0.0, 2.0, 0.0), 10.0);
    s.lights.push(lamp.clone());
    let p = Vec3::new(1.0, 0.0, 1.0);
    assert_close(
        "lit",
        pixel(&s, p + Vec3::Y, p).0,
        lambert(&lamp, Vec3::ONE, p),
        1e-4,
    );
    // A mirror that looks at the sky shows kr times the background.
    let mut m = mirror_scene(0.5, 5);
    m.background = sky;
    let (l, _) = pixel(&m, Vec3::new(-1.0, 1.0, 0.0), Vec3::new(2.0, 3.0, 0.0));
    assert_close("sky in the mirror", l, sky * 0.5, 1e-6);
}
