//! Degenerate but legal geometry (zero-area triangles, coincident vertices,
//! zero or cancelling vertex normals, lights on surfaces) passes
//! `Scene::validate` and renders without NaN.

use crate::common;

use std::sync::Arc;

use common::*;
use lightmesh_core::prelude::*;

fn render_scene(scene: &Scene) -> (Film, RayCounts) {
    scene.validate().expect("degenerate geometry is legal");
    let accel = SceneAccel::build(scene);
    accel.validate().unwrap();
    let out = render(scene, &accel, &RenderSettings::default()).unwrap();
    (out.film, out.rays)
}

fn assert_sound(what: &str, film: &Film) {
    for (k, p) in film.pixels.iter().enumerate() {
        assert!(
            p.is_finite() && p.min_element() >= 0.0,
            "{what}: pixel {k} is {p:?}"
        );
    }
}

fn shiny() -> Material {
    Material {
        albedo_texture: None,
        name: "shiny".into(),
        albedo: Vec3::new(0.6, 0.5, 0.4),
        ks: 0.5,
        n: 30.0,
        kr: 0.3,
    }
}

fn camera_at_the_origin() -> Camera {
    Camera {
        position: Vec3::new(0.0, 0.5, 6.0),
        look_at: Vec3::new(0.0, 0.5, 0.0),
        up: Vec3::Y,
        hfov_deg: 50.0,
        width: 41,
        height: 31,
    }
}

#[test]
fn zero_area_triangles_and_coincident_vertices_render_without_nan() {
    let mut rng = Rng::new(100);
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    for k in 0..3000u32 {
        let a = rng.vec_range(-2.0, 2.0) + Vec3::Y;
        let b = a + rng.unit_vector() * 0.5;
        let tri = match k % 5 {
            0 => [a, b, a + (b - a) * 3.0],                      // collinear
            1 => [a, a, b],                                      // two coincide
            2 => [a, a, a],                                      // a point
            3 => [a, a + Vec3::X * 0.5, a + Vec3::X * 2.0],      // along an axis
            _ => [a, b, a + (b - a) * 0.5 + Vec3::splat(1e-20)], // a sliver
        };
        positions.extend(tri);
        indices.push([3 * k, 3 * k + 1, 3 * k + 2]);
    }
    // Index-level degeneracy and a normal triangle that shares their vertices.
    indices.extend((0..200).map(|k| [k, k, k + 1]));
    indices.push([0, 5, 10]);
    let junk = Arc::new(TriangleMesh::new(positions, indices));
    let floor_mesh = Arc::new(floor(10.0, 0.0));
    let mut s = scene(
        vec![
            mesh_object("floor", &floor_mesh, 0, Affine3A::IDENTITY),
            mesh_object("junk", &junk, 1, Affine3A::IDENTITY),
            mesh_object(
                "junk, placed",
                &junk,
                1,
                Affine3A::from_scale_rotation_translation(
                    Vec3::new(0.5, 2.0, 1.0),
                    rng.rotation(),
                    Vec3::new(1.0, 0.5, -1.0),
                ),
            ),
        ],
        vec![Material::diffuse("floor", Vec3::splat(0.8)), shiny()],
        vec![
            light(Vec3::new(2.0, 5.0, 3.0), 50.0),
            // On the floor itself, and at a vertex of the junk.
            light(Vec3::new(1.0, 0.0, 1.0), 20.0),
            light(junk.positions[7], 5.0),
        ],
    );
    s.camera = camera_at_the_origin();
    let (film, counts) = render_scene(&s);
    assert_sound("zero-area", &film);
    assert!(counts.shading_points > 0);
    assert!(film.pixels.iter().any(|p| p.max_element() > 0.01));
}

/// A smooth sphere-like mesh with the given per-vertex normals.
fn ball_with_normals(normals: Option<Vec<Vec3>>) -> Scene {
    let mut mesh = icosphere(2);
    mesh.normals = normals.map(|n| n.into_iter().take(mesh.positions.len()).collect());
    let mesh = Arc::new(mesh);
    let floor_mesh = Arc::new(floor(10.0, -1.0));
    let mut s = scene(
        vec![
            mesh_object("floor", &floor_mesh, 0, Affine3A::IDENTITY),
            mesh_object(
                "ball",
                &mesh,
                1,
                Affine3A::from_translation(Vec3::new(-0.8, 0.5, 0.0)),
            ),
            mesh_object(
                "squashed ball",
                &mesh,
                1,
                Affine3A::from_scale_rotation_translation(
                    Vec3::new(0.7, 0.3, 1.2),
                    lightmesh_core::glam::Quat::from_rotation_z(0.4),
                    Vec3::new(1.2, 0.3, 0.5),
                ),
            ),
        ],
        vec![Material::diffuse("floor", Vec3::splat(0.8)), shiny()],
        vec![
            light(Vec3::new(2.0, 5.0, 3.0), 50.0),
            light(Vec3::new(-3.0, 2.0, 2.0), 20.0),
        ],
    );
    s.camera = camera_at_the_origin();
    s
}

#[test]
fn zero_vertex_normals_fall_back_to_the_face_normal() {
    let n = icosphere(2).positions.len();
    let (flat, _) = render_scene(&ball_with_normals(None));
    let (zero, _) = render_scene(&ball_with_normals(Some(vec![Vec3::ZERO; n])));
    assert_sound("flat", &flat);
    assert_sound("zero normals", &zero);
    // Zero normals carry no information: the image is the flat-shaded one.
    assert_eq!(flat.pixels, zero.pixels);
    // Meaningful: real smooth normals do change the image.
    let smooth: Vec<Vec3> = icosphere(2).positions;
    let (smooth, _) = render_scene(&ball_with_normals(Some(smooth)));
    assert_ne!(flat.pixels, smooth.pixels);
}

#[test]
fn cancelling_and_inward_vertex_normals_render_without_nan() {
    let positions = icosphere(2).positions;
    // Neighbouring vertices get opposite normals, so interpolation passes
    // through zero inside triangles; some point inwards.
    let normals: Vec<Vec3> = positions
        .iter()
        .enumerate()
        .map(|(k, p)| match k % 3 {
            0 => *p,
            1 => -*p,
            _ => Vec3::new(1e-30, 0.0, 0.0),
        })
        .collect();
    let (film, _) = render_scene(&ball_with_normals(Some(normals)));
    assert_sound("cancelling normals", &film);
}

#[test]
fn an_absurdly_bright_light_gives_bright_pixels_not_nan() {
    // Li overflows f32 this close to a 3e38 W/sr light; a zero channel of the
    // albedo must stay zero instead of becoming 0 * inf = NaN.
    let floor_mesh = Arc::new(floor(5.0, 0.0));
    let mut s = scene(
        vec![mesh_object("floor", &floor_mesh, 0, Affine3A::IDENTITY)],
        vec![Material::diffuse("magenta", Vec3::new(1.0, 0.0, 1.0))],
        vec![light(Vec3::new(0.0, 0.1, 0.0), 3e38)],
    );
    s.camera = Camera {
        position: Vec3::new(0.0, 0.05, 0.0),
        look_at: Vec3::ZERO,
        up: Vec3::Z,
        hfov_deg: 20.0,
        width: 4,
        height: 4,
    };
    // Scene files are refused such a light (MAX_RADIANT_INTENSITY); the
    // shading itself must still not make NaN of an overflow (a light this
    // close to a surface overflows from a valid intensity too).
    assert!(s.validate().is_err());
    let accel = SceneAccel::build(&s);
    let film = render(&s, &accel, &RenderSettings::default()).unwrap().film;
    for p in &film.pixels {
        assert!(!p.is_nan(), "{p}");
        assert_eq!(p.y, 0.0);
        assert!(p.x > 1.0 && p.z > 1.0, "{p}");
    }
}
