//! The adaptive light mesh: penumbrae as wide as sphere lights cast them
//! (sharp at contact, wide under high occluders, on both sides of the sharp
//! edge), radius 0 as RRTA, thread-count independence, laziness, and blocker
//! distances that are those of a fresh trace.

use crate::common;

use std::sync::Arc;

use common::{floor, mesh_object, quad, scene, sphere_object};
use lightmesh_core::glam::{Quat, Vec2};
use lightmesh_core::integrator::{ShadingPoint, Whitted, Worker, light_term};
use lightmesh_core::prelude::*;

/// A shading point on the ground plane `y = 0` at `x` along the x axis, seen
/// from above.
fn ground_point(x: f32, z: f32) -> ShadingPoint {
    ShadingPoint {
        p: Vec3::new(x, 0.0, z),
        n_geom: Vec3::Y,
        n: Vec3::Y,
        rv: Vec3::Y,
        material: 0,
        albedo: Vec3::splat(0.8),
        offset_scale: 1.0,
    }
}

/// The share of the (one) light that ground points `xs` see with `method`,
/// averaged over `seeds` camera samples (the sphere samples of narrow
/// penumbrae and of the reference depend on them).
fn profile(s: &Scene, method: Method, xs: &[f32], seeds: u64) -> Vec<f32> {
    let accel = SceneAccel::build(s);
    let mesh = method.uses_mesh().then(|| LightMesh::for_scene(s).unwrap());
    let tracer = Whitted::with_method(s, &accel, method, mesh.as_ref());
    let mut w = Worker::default();
    xs.iter()
        .map(|&x| {
            let sp = ground_point(x, 0.0);
            let full = light_term(&s.materials[0], &sp, &s.lights[0]).x;
            let mut sum = 0.0;
            for seed in 0..seeds {
                w.seed = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ x.to_bits() as u64;
                sum += tracer.direct_light(&sp, &mut w).x / full;
            }
            sum / seeds as f32
        })
        .collect()
}

/// Where a profile `v` over `xs` (increasing or decreasing across the
/// edge) crosses `level`, linearly interpolated; `None` if it does not.
fn crossing(xs: &[f32], v: &[f32], level: f32) -> Option<f32> {
    (1..xs.len()).find_map(|k| {
        let (a, b) = (v[k - 1] - level, v[k] - level);
        (a * b <= 0.0 && a != b).then(|| xs[k - 1] + (xs[k] - xs[k - 1]) * a / (a - b))
    })
}

/// The 10 % to 90 % span of a sphere light's penumbra over its full width:
/// the share of a unit disk beyond a chord at distance `s` is 0.1 at
/// `s = 0.687`.
const TEN_NINETY: f32 = 0.687;

/// The full width of the penumbra in a profile across it: its 10 %-90 %
/// span over [`TEN_NINETY`].
fn full_width(xs: &[f32], v: &[f32]) -> f32 {
    let lo = crossing(xs, v, 0.1).expect("the profile crosses 10 %");
    let hi = crossing(xs, v, 0.9).expect("the profile crosses 90 %");
    (hi - lo).abs() / TEN_NINETY
}

fn grid(lo: f32, hi: f32, n: usize) -> Vec<f32> {
    (0..n)
        .map(|k| lo + (hi - lo) * k as f32 / (n - 1) as f32)
        .collect()
}

/// A square plate over `[-4, 0] x [-4, 4]` at height `a`, its edge along z
/// at `x = 0`, under a light of radius `radius` at height `h` straight above
/// the edge.
fn plate(a: f32, h: f32, radius: f32) -> Scene {
    let plate = quad(
        Vec3::new(-4.0, a, -4.0),
        Vec3::new(0.0, a, -4.0),
        Vec3::new(0.0, a, 4.0),
        Vec3::new(-4.0, a, 4.0),
    );
    let mut s = scene(
        vec![
            mesh_object("ground", &Arc::new(floor(8.0, 0.0)), 0, Affine3A::IDENTITY),
            mesh_object("plate", &Arc::new(plate), 0, Affine3A::IDENTITY),
        ],
        vec![Material::diffuse("white", Vec3::splat(0.8))],
        vec![common::light(Vec3::new(0.0, h, 0.0), 100.0)],
    );
    s.lights[0].radius = Some(radius);
    s
}

#[test]
fn penumbra_under_an_edge_grows_with_its_height_as_a_sphere_lights() {
    let (h, radius) = (6.0, 0.5);
    let mut widths = Vec::new();
    for a in [0.75f32, 1.5, 2.5] {
        let s = plate(a, h, radius);
        // Across the light, the penumbra of a blocker `a` under a light `h`
        // up is `2 R a / (h - a)` wide.
        let want = 2.0 * radius * a / (h - a);
        let xs = grid(-0.9 * want, 0.9 * want, 61);
        for method in [Method::Reference { samples: 16 }, Method::Lmm, Method::Lmm1] {
            let v = profile(&s, method, &xs, 16);
            let got = full_width(&xs, &v);
            assert!(
                (got / want - 1.0).abs() < 0.25,
                "{method} at a = {a}: penumbra {got:.3} wide, a sphere light's {want:.3}"
            );
            // On both sides of the sharp edge (x = 0): light inside the
            // sharp shadow, shadow outside it, half at the edge.
            let at = |x: f32| {
                let k = xs.iter().position(|&y| y >= x).unwrap();
                v[k]
            };
            assert!(
                at(-0.2 * want) > 0.05 && at(0.2 * want) < 0.95,
                "{method} at a = {a}: {v:?}"
            );
            assert!((at(0.0) - 0.5).abs() < 0.2, "{method} at a = {a}: {v:?}");
            if method == Method::Lmm {
                widths.push(got);
            }
        }
    }
    // Wider with the height, as a / (h - a): 0.143, 0.333, 0.714.
    assert!(widths[0] < widths[1] && widths[1] < widths[2], "{widths:?}");
}

/// A strip much narrower than the mesh's step, just above the ground: the
/// light points around a ground point under it mostly see the light past
/// the strip, so their agreement would light a point the strip hides. LMM's
/// step 3 finds the candidates above the strip hidden from the point and
/// traces the light there instead; LMM1 (no step 3) may leak.
#[test]
fn a_thin_ledge_does_not_leak_light_with_lmm() {
    let strip = quad(
        Vec3::new(-0.05, 0.1, -4.0),
        Vec3::new(0.05, 0.1, -4.0),
        Vec3::new(0.05, 0.1, 4.0),
        Vec3::new(-0.05, 0.1, 4.0),
    );
    let mut s = scene(
        vec![
            mesh_object("ground", &Arc::new(floor(8.0, 0.0)), 0, Affine3A::IDENTITY),
            mesh_object("strip", &Arc::new(strip), 0, Affine3A::IDENTITY),
        ],
        vec![Material::diffuse("white", Vec3::splat(0.8))],
        vec![common::light(Vec3::new(0.0, 6.0, 0.0), 100.0)],
    );
    s.lights[0].radius = Some(0.1);
    let step = LightMesh::for_scene(&s).unwrap().levels()[0].params.step;
    assert!(
        step > 0.1 * 4.0,
        "the strip must be narrower than the step ({step})"
    );
    // The strip's umbra on the ground is 0.1 - 2 R a / (h - a) = 0.097 wide.
    let xs = [-0.03f32, -0.01, 0.0, 0.02, 0.04];
    let truth = profile(&s, Method::Reference { samples: 64 }, &xs, 4);
    let lmm = profile(&s, Method::Lmm, &xs, 4);
    for ((x, t), v) in xs.iter().zip(&truth).zip(&lmm) {
        assert!(*t < 0.05, "the reference sees {t} at x = {x}");
        assert!(
            *v < 0.05,
            "LMM sees {v} of the light under the strip at x = {x}"
        );
    }
    // And beside the strip the ground is lit.
    let beside = profile(&s, Method::Lmm, &[0.5, -0.6], 4);
    assert!(beside.iter().all(|&v| v > 0.95), "{beside:?}");
}

#[test]
fn a_sphere_on_the_ground_casts_a_sharp_near_edge_and_a_soft_far_edge() {
    // A sphere of radius 1 resting on the ground at the origin, a light of
    // radius 0.5 up and to the left (in the plane z = 0).
    let (a, radius) = (1.0f32, 0.5f32);
    let light = Vec3::new(-5.0, 7.0, 0.0);
    let mut s = scene(
        vec![
            mesh_object("ground", &Arc::new(floor(12.0, 0.0)), 0, Affine3A::IDENTITY),
            sphere_object("ball", Vec3::new(0.0, a, 0.0), a, 0, Affine3A::IDENTITY),
        ],
        vec![Material::diffuse("white", Vec3::splat(0.8))],
        vec![common::light(light, 200.0)],
    );
    s.lights[0].radius = Some(radius);
    // The two lines from the light tangent to the sphere in the plane z = 0
    // meet the ground at the shadow's near edge (a hair on the light's side
    // of the contact point) and its far edge.
    let c = Vec2::new(0.0, a);
    let l = Vec2::new(light.x, light.y);
    let d = (c - l).length();
    let base = (c - l).normalize();
    let half = (a / d).asin();
    let edges: Vec<(f32, f32)> = [-half, half]
        .into_iter()
        .map(|t| {
            let dir = Vec2::from_angle(t).rotate(base);
            let tangent = l + dir * (d * d - a * a).sqrt();
            let ground = l + dir * (-l.y / dir.y);
            let d_b = (tangent - ground).length();
            let d_l = (l - ground).length();
            // The width across the light over the ground's slant to it.
            let width = 2.0 * radius * d_b / (d_l - d_b) / (-dir.y);
            (ground.x, width)
        })
        .collect();
    let (near, far) = if edges[0].0 < edges[1].0 {
        (edges[0], edges[1])
    } else {
        (edges[1], edges[0])
    };
    // The near edge lies just past the sphere's foot (the sphere overhangs
    // it), its blocker the sphere's lowest part: a narrow penumbra; the far
    // edge's blocker is the sphere's top: six times wider.
    assert!(
        near.0 > -0.6 && near.0 < 0.0 && near.1 < 0.1,
        "{near:?} {far:?}"
    );
    assert!(far.1 > 5.0 * near.1, "{near:?} {far:?}");
    for method in [Method::Reference { samples: 16 }, Method::Lmm, Method::Lmm1] {
        let mut got = Vec::new();
        for (x, want) in [near, far] {
            let xs = grid(x - 0.9 * want, x + 0.9 * want, 61);
            let v = profile(&s, method, &xs, 16);
            let width = full_width(&xs, &v);
            assert!(
                (width / want - 1.0).abs() < 0.25,
                "{method}: the penumbra at x = {x:.3} is {width:.3} wide, a sphere light's {want:.3}"
            );
            got.push(width);
        }
        assert!(got[1] > 4.0 * got[0], "{method}: {got:?}");
    }
}

/// `base`-like: a sphere and a box on a ground, three lights.
fn small_scene(radius: Option<f32>) -> Scene {
    let mut s = scene(
        vec![
            mesh_object("ground", &Arc::new(floor(6.0, 0.0)), 0, Affine3A::IDENTITY),
            sphere_object(
                "ball",
                Vec3::new(-0.8, 0.6, 0.2),
                0.6,
                0,
                Affine3A::IDENTITY,
            ),
            mesh_object(
                "box",
                &Arc::new(common::subdivided_cube(1)),
                1,
                Affine3A::from_scale_rotation_translation(
                    Vec3::splat(0.5),
                    Quat::from_rotation_y(0.4),
                    Vec3::new(1.0, 0.5, -0.5),
                ),
            ),
        ],
        vec![
            Material::diffuse("white", Vec3::splat(0.8)),
            Material {
                ks: 0.4,
                n: 30.0,
                ..Material::diffuse("red", Vec3::new(0.8, 0.1, 0.1))
            },
        ],
        vec![
            common::light(Vec3::new(3.0, 6.0, 2.0), 80.0),
            common::light(Vec3::new(-4.0, 5.0, 1.0), 40.0),
            common::light(Vec3::new(0.5, 5.0, -4.0), 40.0),
        ],
    );
    s.camera = Camera {
        position: Vec3::new(0.5, 3.5, 5.0),
        look_at: Vec3::new(0.0, 0.3, 0.0),
        up: Vec3::Y,
        hfov_deg: 60.0,
        width: 48,
        height: 36,
    };
    s.soft_light_radius = radius;
    s
}

fn render_in(s: &Scene, method: Method, mesh: Option<&LightMesh>, threads: usize) -> Film {
    let accel = SceneAccel::build(s);
    let settings = RenderSettings::new(method, 4);
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| {
            let options = RenderOptions::with_mesh(mesh);
            render_with(s, &accel, &settings, options)
        })
        .unwrap()
        .film
}

fn bits(f: &Film) -> Vec<[u32; 3]> {
    f.pixels
        .iter()
        .map(|p| p.to_array().map(f32::to_bits))
        .collect()
}

#[test]
fn lights_of_radius_zero_give_rrtas_image() {
    let mut s = small_scene(Some(0.0));
    let rrta = bits(&render_in(&s, Method::Rrta, None, 2));
    for method in [Method::Lmm, Method::Lmm1] {
        let mesh = LightMesh::for_scene(&s).unwrap();
        assert!(mesh.is_adaptive());
        assert!(
            bits(&render_in(&s, method, Some(&mesh), 2)) == rrta,
            "{method}"
        );
    }
    // Some lights of radius 0 among soft ones: those are sharp, the others
    // soft (the image is neither RRTA's nor all soft).
    s.soft_light_radius = Some(0.4);
    s.lights[0].radius = Some(0.0);
    let mesh = LightMesh::for_scene(&s).unwrap();
    let mixed = bits(&render_in(&s, Method::Lmm, Some(&mesh), 2));
    assert!(mixed != rrta);
}

#[test]
fn the_image_is_the_same_for_any_thread_count_and_masks_are_traced_once() {
    let s = small_scene(Some(0.4));
    for method in [Method::Lmm, Method::Lmm1] {
        let one = LightMesh::for_scene(&s).unwrap();
        let three = LightMesh::for_scene(&s).unwrap();
        let a = bits(&render_in(&s, method, Some(&one), 1));
        let b = bits(&render_in(&s, method, Some(&three), 3));
        assert!(a == b, "{method}: images differ between 1 and 3 threads");
        // Lazily, each mask (and its distances) once: the counters are the
        // stored points', and a second render over the filled mesh traces
        // nothing more and gives the same image.
        let c = three.counters();
        let points = three.computed_points();
        assert_eq!(c.computed, points.len() as u64, "{method}");
        assert_eq!(c.segments, c.computed * s.lights.len() as u64, "{method}");
        let blocked: u64 = points
            .iter()
            .map(|&(_, _, id)| {
                three.mask(id).map(|w| w.count_zeros() as u64).sum::<u64>()
                    - (64 - s.lights.len() as u64)
            })
            .sum();
        assert_eq!(
            c.distances, blocked,
            "{method}: one distance per blocked bit"
        );
        let again = bits(&render_in(&s, method, Some(&three), 2));
        assert!(again == b, "{method}: a filled mesh gives another image");
        assert_eq!(three.counters().computed, c.computed, "{method}");
        // Every stored distance is a fresh trace's.
        let accel = SceneAccel::build(&s);
        for &(li, cell, id) in points.iter().step_by(7) {
            let x = three.lattices()[li].point(cell);
            assert_eq!(
                three.blockers(id),
                three.evaluate_blockers(x, &accel),
                "{method}"
            );
        }
    }
}

#[test]
fn bad_radii_are_refused() {
    for r in [-0.5, f32::NAN, f32::INFINITY] {
        let mut s = small_scene(None);
        s.lights[1].radius = Some(r);
        let e = s.validate().unwrap_err();
        assert_eq!(e.path, "lights[1].radius", "{r}");
        let mut s = small_scene(Some(r));
        s.lights[1].radius = None;
        assert_eq!(s.validate().unwrap_err().path, "soft_light_radius", "{r}");
    }
}

#[test]
fn the_papers_method_stays_available() {
    // `adaptive = false`: one lattice per level, no distances, and the
    // paper's statistics (every step-2 candidate tested by LMM's step 3).
    let mut s = small_scene(Some(0.4));
    s.light_mesh.adaptive = Some(false);
    let mesh = LightMesh::for_scene(&s).unwrap();
    assert!(!mesh.is_adaptive());
    assert_eq!(mesh.lattices().len(), mesh.levels().len());
    s.camera.width = 48;
    s.camera.height = 36;
    let accel = SceneAccel::build(&s);
    let settings = RenderSettings::new(Method::Lmm, 1);
    let options = RenderOptions::with_mesh(Some(&mesh));
    let stats = render_with(&s, &accel, &settings, options).unwrap().lmm;
    assert_eq!(stats.step3_tests, stats.step2);
    assert_eq!(stats.adaptive, Default::default());
    assert_eq!(mesh.counters().distance_bytes, 0);
    assert!(mesh.blocker(mesh.computed_points()[0].2, 0).is_none());
}

#[test]
fn carried_blocker_distances_are_those_of_a_fresh_trace() {
    use lightmesh_core::lightmesh::FrameChange;
    let s = small_scene(Some(0.4));
    let mesh = LightMesh::for_scene(&s).unwrap();
    render_in(&s, Method::Lmm1, Some(&mesh), 2);
    // The next frame: the ball rolls, a light moves.
    let mut next = s.clone();
    let ball = 1;
    next.objects[ball].world_from_object =
        Affine3A::from_translation(Vec3::new(0.5, 0.0, 0.3)) * s.objects[ball].world_from_object;
    next.lights[2].position += Vec3::new(0.7, 0.0, 0.2);
    let bounds = |s: &Scene| {
        let Shape::Sphere(b) = &s.objects[ball].shape else {
            unreachable!()
        };
        b.bounds().transformed(&s.objects[ball].world_from_object)
    };
    let swept = [bounds(&s).union(bounds(&next))];
    let accel = SceneAccel::build(&next);
    let (carried, reuse) = mesh
        .next_frame(
            &FrameChange {
                lights: &next.lights,
                swept: &swept,
            },
            &accel,
        )
        .unwrap();
    assert!(reuse.kept > 0 && reuse.bits_retraced > 0, "{reuse:?}");
    let mut blocked = 0;
    for (li, cell, id) in carried.computed_points() {
        let x = carried.lattices()[li].point(cell);
        let fresh = carried.evaluate_blockers(x, &accel);
        assert_eq!(carried.blockers(id), fresh, "{li} {cell:?}");
        assert_eq!(
            carried.mask(id).collect::<Vec<_>>(),
            carried.evaluate(x, &accel)
        );
        blocked += fresh.iter().filter(|d| d.is_some()).count();
    }
    assert!(blocked > 0);
}

/// Point by point, the mesh's penumbra follows the sphere light's, on the
/// shadow's side and on the lit side alike (a kernel on the coarse lattice
/// for a = 2.5, sphere samples for the narrow a = 0.75).
#[test]
fn penumbra_profiles_follow_the_sphere_lights() {
    for (a, tolerance) in [(0.75f32, 0.15), (2.5, 0.08)] {
        let s = plate(a, 6.0, 0.5);
        let want = 2.0 * 0.5 * a / (6.0 - a);
        let xs = grid(-0.8 * want, 0.8 * want, 17);
        let truth = profile(&s, Method::Reference { samples: 64 }, &xs, 16);
        for method in [Method::Lmm, Method::Lmm1] {
            let got = profile(&s, method, &xs, 16);
            for k in 0..xs.len() {
                assert!(
                    (got[k] - truth[k]).abs() < tolerance,
                    "{method}, a = {a}, x = {:.3}: {:.3} against the sphere light's {:.3}",
                    xs[k],
                    got[k],
                    truth[k]
                );
            }
        }
    }
}
