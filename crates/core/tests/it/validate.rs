//! `Scene::validate` and `RenderSettings::validate` refuse what cannot be
//! rendered, with a path that names the offending field.

use crate::common;

use std::sync::Arc;

use common::*;
use lightmesh_core::prelude::*;
use lightmesh_core::scene::ValidationError;

/// A small valid scene: a mesh, a sphere, a light.
fn good() -> Scene {
    let mesh = Arc::new(floor(5.0, 0.0));
    scene(
        vec![
            mesh_object("ground", &mesh, 0, Affine3A::IDENTITY),
            sphere_object("ball", Vec3::Y, 0.5, 1, Affine3A::IDENTITY),
        ],
        vec![
            Material::diffuse("white", Vec3::ONE),
            Material::diffuse("grey", Vec3::splat(0.5)),
        ],
        vec![light(Vec3::new(0.0, 3.0, 0.0), 10.0)],
    )
}

fn mesh_of(s: &mut Scene) -> &mut TriangleMesh {
    match &mut s.objects[0].shape {
        Shape::Mesh(m) => Arc::make_mut(m),
        Shape::Sphere(_) => unreachable!(),
    }
}

fn sphere_of(s: &mut Scene) -> &mut Sphere {
    match &mut s.objects[1].shape {
        Shape::Sphere(b) => b,
        Shape::Mesh(_) => unreachable!(),
    }
}

/// Applies `edit` to a good scene and expects an error whose path is `path`.
fn rejects(path: &str, edit: impl FnOnce(&mut Scene)) -> ValidationError {
    let mut s = good();
    edit(&mut s);
    let e = s
        .validate()
        .expect_err(&format!("a scene with a bad {path} passed"));
    assert_eq!(e.path, path, "error: {e}");
    assert!(e.to_string().starts_with(path), "{e}");
    e
}

#[test]
fn a_good_scene_passes() {
    good().validate().unwrap();
    // Degenerate but legal: zero-area triangles and coincident vertices.
    let mut s = good();
    let m = mesh_of(&mut s);
    m.positions.push(Vec3::ZERO);
    m.indices.push([0, 0, 0]);
    m.indices.push([0, 4, 4]);
    s.validate().unwrap();
}

#[test]
fn non_finite_numbers_are_refused_with_their_field() {
    let e = rejects("objects[0] (ground).vertices[2]", |s| {
        mesh_of(s).positions[2].y = f32::NAN;
    });
    assert!(e.message.contains("NaN"), "{e}");
    rejects("objects[0] (ground).vertices[3]", |s| {
        mesh_of(s).positions[3].z = f32::INFINITY;
    });
    rejects("objects[0] (ground).normals[1]", |s| {
        let m = mesh_of(s);
        m.normals = Some(vec![Vec3::Y; 4]);
        m.normals.as_mut().unwrap()[1] = Vec3::new(0.0, f32::NEG_INFINITY, 0.0);
    });
    rejects("objects[1] (ball).center", |s| {
        sphere_of(s).center.x = f32::NAN
    });
    rejects("objects[1] (ball).radius", |s| {
        sphere_of(s).radius = f32::INFINITY
    });
    rejects("objects[1] (ball).radius", |s| {
        sphere_of(s).radius = f32::NAN
    });
    rejects("objects[1] (ball).transform", |s| {
        s.objects[1].world_from_object.translation.y = f32::NAN;
    });
    rejects("objects[0] (ground).transform", |s| {
        s.objects[0].world_from_object.matrix3.x_axis.x = f32::INFINITY;
    });
    rejects("camera.position", |s| s.camera.position.x = f32::NAN);
    rejects("camera.look_at", |s| s.camera.look_at.z = f32::INFINITY);
    rejects("camera.hfov", |s| s.camera.hfov_deg = f32::NAN);
    rejects("background", |s| s.background.y = f32::NAN);
    rejects("lights[0].position", |s| {
        s.lights[0].position.y = f32::INFINITY
    });
    rejects("lights[0].intensity", |s| s.lights[0].intensity = f32::NAN);
    rejects("lights[0].color", |s| s.lights[0].color.x = f32::NAN);
    rejects("materials[1] (grey).albedo", |s| {
        s.materials[1].albedo.z = f32::NAN
    });
    rejects("materials[0] (white).ks", |s| {
        s.materials[0].ks = f32::INFINITY
    });
    rejects("soft_light_radius", |s| {
        s.soft_light_radius = Some(f32::NAN)
    });
}

#[test]
fn bad_indices_are_refused_with_their_field() {
    let e = rejects("objects[0] (ground).triangles[1]", |s| {
        mesh_of(s).indices[1] = [0, 2, 4];
    });
    assert!(e.message.contains("out of range"), "{e}");
    rejects("objects[0] (ground).triangles[2]", |s| {
        mesh_of(s).indices.push([u32::MAX, 0, 1]);
    });
    rejects("objects[1] (ball).material", |s| s.objects[1].material = 2);
    rejects("objects[0] (ground).normals", |s| {
        mesh_of(s).normals = Some(vec![Vec3::Y; 3]);
    });
}

#[test]
fn other_nonsense_is_refused() {
    rejects("objects[1] (ball).radius", |s| sphere_of(s).radius = 0.0);
    rejects("objects[1] (ball).radius", |s| sphere_of(s).radius = -1.0);
    rejects("objects[1] (ball).transform", |s| {
        s.objects[1].world_from_object = Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0));
    });
    rejects("camera.hfov", |s| s.camera.hfov_deg = 180.0);
    rejects("camera.look_at", |s| s.camera.look_at = s.camera.position);
    rejects("camera.up", |s| {
        s.camera.up = s.camera.look_at - s.camera.position
    });
    rejects("max_depth", |s| s.max_depth = 0);
    rejects("max_depth", |s| s.max_depth = 1000);
    rejects("materials[1] (grey).albedo", |s| {
        s.materials[1].albedo.x = -0.1
    });
    rejects("lights[0].intensity", |s| s.lights[0].intensity = -1.0);
}

#[test]
fn absurd_resolutions_are_refused_before_allocating() {
    for (w, h) in [
        (100_000, 100_000),
        (0, 10),
        (10, 0),
        (40_000, 1),
        (20_000, 20_000),
    ] {
        let mut s = good();
        s.camera.width = w;
        s.camera.height = h;
        let e = s.validate().expect_err("absurd resolution passed");
        assert!(e.path.starts_with("camera"), "{e}");
        assert!(e.message.contains(&format!("{w}x{h}")), "{e}");
        // `render` refuses too, instead of allocating a 10^10-pixel film:
        // the size is the camera's, its one place.
        let accel = SceneAccel::build(&good());
        let e2 = render(&s, &accel, &RenderSettings::default()).unwrap_err();
        assert_eq!(e2, e);
    }
    let mut s = good();
    s.camera.width = 4096;
    s.camera.height = 4096;
    s.validate().unwrap();
}

#[test]
fn sample_counts_must_be_square() {
    let s = common::sized(good(), 4, 4);
    let accel = SceneAccel::build(&s);
    for spp in [0, 2, 3, 5, 8, 15, 17, 4097, 65_536, u32::MAX - 1, u32::MAX] {
        let settings = RenderSettings::new(Method::Rrta, spp);
        let e = settings.validate().unwrap_err();
        assert_eq!(e.path, "spp", "spp = {spp}: {e}");
        assert_eq!(render(&s, &accel, &settings).unwrap_err().path, "spp");
    }
    for (spp, side) in [(1, 1), (4, 2), (9, 3), (16, 4), (4096, 64)] {
        let settings = RenderSettings::new(Method::Rrta, spp);
        assert_eq!(settings.spp_side().unwrap(), side);
        let out = render(&s, &accel, &settings).unwrap();
        assert_eq!(out.film.pixels.len(), 16);
        assert_eq!(out.rays.camera, 16 * spp as u64);
    }
}

#[test]
fn tiny_scales_pass_and_singular_transforms_do_not() {
    let mesh = Arc::new(floor(1.0, 0.0));
    let ok = [
        Affine3A::from_scale(Vec3::splat(1e-5)),
        Affine3A::from_scale(Vec3::splat(1e4)),
        // Very thin along one axis, but invertible.
        Affine3A::from_scale(Vec3::new(1.0, 1e-9, 1.0)),
    ];
    for m in ok {
        let s = geometry_scene(vec![mesh_object("m", &mesh, 0, m)]);
        assert!(s.validate().is_ok(), "{m:?} was refused");
    }
    let singular = [
        Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0)),
        // Two axes almost parallel: the determinant is tiny against the axis lengths.
        Affine3A::from_mat3(glam::Mat3::from_cols(
            Vec3::X,
            Vec3::new(1.0, 1e-9, 0.0),
            Vec3::Z,
        )),
    ];
    for m in singular {
        let s = geometry_scene(vec![mesh_object("m", &mesh, 0, m)]);
        let e = s.validate().unwrap_err();
        assert!(e.path.contains("transform"), "{e}");
    }
}
