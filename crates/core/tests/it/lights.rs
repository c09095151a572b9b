//! Spot and directional lights, the range window, and albedo textures: closed
//! forms on a plane, shadows, and the light mesh's masks for lights without
//! a position.

use crate::common;

use std::f32::consts::PI;
use std::sync::Arc;

use common::*;
use lightmesh_core::integrator::{ShadingPoint, Whitted, Worker};
use lightmesh_core::prelude::*;
use lightmesh_core::scene::{Filter, Wrap};

fn close(what: &str, got: f32, want: f32, tol: f32) {
    assert!(
        (got - want).abs() <= tol * want.abs().max(1e-3),
        "{what}: got {got}, want {want}"
    );
}

/// A white (albedo 0.5) plane `y = 0` and a ball of radius 1 at height 4.
fn plane_and_ball(lights: Vec<Light>) -> Scene {
    let plane = Arc::new(floor(30.0, 0.0));
    let mut s = scene(
        vec![
            mesh_object("plane", &plane, 0, Affine3A::IDENTITY),
            sphere_object("ball", Vec3::new(0.0, 4.0, 0.0), 1.0, 0, Affine3A::IDENTITY),
        ],
        vec![Material::diffuse("white", Vec3::splat(0.5))],
        lights,
    );
    s.camera = Camera {
        position: Vec3::new(0.0, 20.0, 0.0),
        look_at: Vec3::ZERO,
        up: Vec3::Z,
        hfov_deg: 40.0,
        width: 48,
        height: 48,
    };
    s.validate().expect("test scenes are valid");
    s
}

/// Direct light at the plane point `p`, through formula (1).
fn direct_at(scene: &Scene, p: Vec3) -> Vec3 {
    let accel = SceneAccel::build(scene);
    let tracer = Whitted::new(scene, &accel);
    let ray = Ray::new(p + Vec3::new(0.0, 0.01, 0.0), -Vec3::Y);
    let hit = accel
        .intersect(&ray, f32::INFINITY)
        .expect("the plane is there");
    let sp: ShadingPoint = tracer.shading_point(&ray, &hit);
    tracer.direct(&sp, &mut RayCounts::default())
}

fn directional(direction: Vec3, irradiance: f32) -> Light {
    Light {
        kind: LightKind::Directional {
            direction: direction.normalize(),
        },
        ..Light::point(Vec3::ZERO, Vec3::ONE, irradiance)
    }
}

fn spot(position: Vec3, direction: Vec3, inner: f32, outer: f32, intensity: f32) -> Light {
    Light {
        kind: LightKind::Spot {
            direction: direction.normalize(),
            inner_cone: inner,
            outer_cone: outer,
        },
        ..Light::point(position, Vec3::ONE, intensity)
    }
}

#[test]
fn a_directional_light_gives_albedo_e_cos_over_pi_and_a_shadow_along_its_direction() {
    // 30 degrees from the vertical, in the x-y plane.
    let (c, s) = (30f32.to_radians().cos(), 30f32.to_radians().sin());
    let dir = Vec3::new(s, -c, 0.0);
    let scene = plane_and_ball(vec![directional(dir, 3.0)]);
    // Far from the ball: 0.5 * 3 * cos(30) / pi.
    let lit = direct_at(&scene, Vec3::new(-10.0, 0.0, 5.0));
    close("lit", lit.x, 0.5 * 3.0 * c / PI, 1e-5);
    // The ball's shadow lies where the ray from its centre along `dir`
    // meets the plane: 4 tan(30) to +x.
    let shadow = Vec3::new(4.0 * s / c, 0.0, 0.0);
    assert_eq!(direct_at(&scene, shadow), Vec3::ZERO);
    // Straight below the ball is lit: the shadow moved.
    close(
        "below",
        direct_at(&scene, Vec3::ZERO).x,
        0.5 * 3.0 * c / PI,
        1e-5,
    );
    // The light has no end: an occluder 1000 m up the ray still shadows.
    let mut far = scene.clone();
    far.objects[1] = sphere_object("far ball", -dir * 1000.0, 5.0, 0, Affine3A::IDENTITY);
    assert_eq!(direct_at(&far, Vec3::ZERO), Vec3::ZERO);
}

#[test]
fn a_spot_light_is_full_inside_the_inner_cone_zero_outside_and_smooth_between() {
    let (inner, outer) = (20f32.to_radians(), 40f32.to_radians());
    let h = 5.0;
    let mut scene = plane_and_ball(vec![spot(
        Vec3::new(0.0, h, 10.0),
        -Vec3::Y,
        inner,
        outer,
        80.0,
    )]);
    scene.objects.truncate(1);
    let at_angle = |deg: f32| {
        let a = deg.to_radians();
        let p = Vec3::new(h * a.tan(), 0.0, 10.0);
        let d2 = h * h / a.cos().powi(2);
        (direct_at(&scene, p).x, 0.5 * 80.0 * a.cos() / (PI * d2))
    };
    for deg in [0.0, 10.0, 19.0] {
        let (got, point) = at_angle(deg);
        close(&format!("{deg} deg"), got, point, 1e-5);
    }
    for deg in [41.0, 60.0] {
        assert_eq!(at_angle(deg).0, 0.0, "{deg} deg");
    }
    // Between: ((cos a - cos outer) / (cos inner - cos outer))^2.
    let deg: f32 = 30.0;
    let (got, point) = at_angle(deg);
    let t = (deg.to_radians().cos() - outer.cos()) / (inner.cos() - outer.cos());
    close("30 deg", got, point * t * t, 1e-4);
}

#[test]
fn the_range_window_fades_a_light_to_zero_at_its_range() {
    let mut l = Light::point(Vec3::new(0.0, 2.0, 0.0), Vec3::ONE, 10.0);
    l.range = Some(4.0);
    let mut scene = plane_and_ball(vec![l]);
    scene.objects.truncate(1);
    for x in [0.0f32, 1.5, 3.0] {
        let p = Vec3::new(x, 0.0, 0.0);
        let d2 = 4.0 + x * x;
        let window = (1.0 - (d2 / 16.0).powi(2)).clamp(0.0, 1.0);
        let cos = 2.0 / d2.sqrt();
        close(
            &format!("x = {x}"),
            direct_at(&scene, p).x,
            0.5 * 10.0 * cos / (PI * d2) * window,
            1e-4,
        );
    }
    assert_eq!(direct_at(&scene, Vec3::new(3.5, 0.0, 0.0)).x, 0.0);
}

#[test]
fn light_mesh_masks_see_directional_and_spot_lights_like_formula_1() {
    let dir = Vec3::new(0.3, -1.0, 0.2).normalize();
    let scene = plane_and_ball(vec![
        directional(dir, 2.0),
        spot(Vec3::new(2.0, 8.0, 1.0), -Vec3::Y, 0.3, 0.6, 60.0),
    ]);
    let accel = SceneAccel::build(&scene);
    let settings = LightMeshSettings {
        step: Some(0.1),
        k: Some(1.5),
        ..Default::default()
    };
    let mesh = LightMesh::new(&settings, scene.bounds(), &scene.lights).unwrap();
    // A point in the ball's directional shadow, and one in the open.
    let shadowed = Vec3::new(0.0, 4.0, 0.0) + dir * (4.0 / dir.y.abs()) * 0.9;
    let open = Vec3::new(-8.0, 0.5, -8.0);
    assert_eq!(mesh.evaluate(shadowed, &accel)[0] & 1, 0);
    assert_eq!(mesh.evaluate(open, &accel)[0] & 3, 3);
    // Rendered with LMM, the image equals RRTA's away from shadow edges and
    // is not black: both lights reach the plane through the masks.
    let run = |method, mesh: Option<&LightMesh>| {
        let s = RenderSettings::new(method, 1);
        let options = RenderOptions::with_mesh(mesh);
        render_with(&scene, &accel, &s, options).unwrap().film
    };
    let rrta = run(Method::Rrta, None);
    let lmm = run(Method::Lmm, Some(&mesh));
    let same = rrta
        .pixels
        .iter()
        .zip(&lmm.pixels)
        .filter(|(a, b)| a == b)
        .count();
    assert!(
        same * 10 > rrta.pixels.len() * 8,
        "{same} of {} pixels equal",
        rrta.pixels.len()
    );
    assert!(lmm.pixels.iter().any(|p| p.x > 0.0));
    // And LMM reproduces the directional shadow's darkness inside it.
    let mut w = Worker::default();
    let tracer = Whitted::with_method(&scene, &accel, Method::Lmm, Some(&mesh));
    let p = Vec3::new(0.0, 4.0, 0.0) + dir * (4.0 / dir.y.abs());
    let ray = Ray::new(p + Vec3::Y * 0.01, -Vec3::Y);
    let hit = accel.intersect(&ray, f32::INFINITY).unwrap();
    let sp = tracer.shading_point(&ray, &hit);
    let lit_by_sun = tracer.direct_lmm(&mesh, &sp, &mut w);
    let rrta_here = direct_at(&scene, p);
    assert_eq!(lit_by_sun, rrta_here);
}

#[test]
fn albedo_textures_are_sampled_at_the_mesh_uvs() {
    // A 2x1 texture, red then blue, nearest filtering, over the quad
    // x in [-1, 1] (u 0..1).
    let texture = Texture {
        name: "rb".into(),
        width: 2,
        height: 1,
        texels: vec![Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 1.0)].into(),
        wrap_u: Wrap::ClampToEdge,
        wrap_v: Wrap::ClampToEdge,
        filter: Filter::Nearest,
    };
    let mut quad = floor(1.0, 0.0);
    quad.uvs = Some(
        quad.positions
            .iter()
            .map(|p| lightmesh_core::glam::Vec2::new((p.x + 1.0) * 0.5, (p.z + 1.0) * 0.5))
            .collect(),
    );
    let mut material = Material::diffuse("tex", Vec3::ONE);
    material.albedo_texture = Some(Arc::new(texture));
    let mut scene = plane_and_ball(vec![Light::point(
        Vec3::new(0.0, 3.0, 0.0),
        Vec3::ONE,
        10.0,
    )]);
    scene.objects = vec![mesh_object("quad", &Arc::new(quad), 0, Affine3A::IDENTITY)];
    scene.materials = vec![material];
    scene.validate().unwrap();
    let left = direct_at(&scene, Vec3::new(-0.5, 0.0, 0.0));
    let right = direct_at(&scene, Vec3::new(0.5, 0.0, 0.0));
    assert!(left.x > 0.0 && left.z == 0.0, "{left}");
    assert!(right.z > 0.0 && right.x == 0.0, "{right}");
    close("same light", left.x, right.z, 1e-6);
    // A texture of the wrong size is refused by validation.
    let mut bad = scene.clone();
    let mut t = (**bad.materials[0].albedo_texture.as_ref().unwrap()).clone();
    t.texels = t.texels[..1].into();
    bad.materials[0].albedo_texture = Some(Arc::new(t));
    let e = bad.validate().unwrap_err();
    assert!(e.to_string().contains("has 1 texels for 2x1"), "{e}");
}
