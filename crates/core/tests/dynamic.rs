//! A light mesh carried across animation frames (`LightMesh::next_frame`, the
//! paper's "Dynamic scenes"), checked against masks traced afresh:
//!
//! - every kept mask is, bit for bit, what `evaluate` gives against the next
//!   frame's geometry, and every point whose mask a moving object changed was
//!   dropped (brute force over thousands of light points, near the origin and
//!   far from it);
//! - camera, material and light colour changes keep everything and trace
//!   nothing; a moving light retraces one segment per kept point;
//! - a frame rendered with a carried mesh is the frame rendered with a fresh
//!   one, pixel for pixel;
//! - a light count other than the mesh's is an error;
//! - the margin of the swept-box test covers where the accelerator's hits on
//!   a transformed object can fall, for ill-conditioned transforms far from
//!   the origin.

mod common;

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::AtomicUsize;

use common::*;
use lightmesh_core::glam::{DVec3, Quat};
use lightmesh_core::lightmesh::{FrameChange, FrameReuse, SWEPT_MARGIN};
use lightmesh_core::prelude::*;

/// Index of the object that moves in these tests: a rotated, stretched
/// icosphere (its world box is looser than the mesh, and rays reach it
/// through a transform).
const MOVER: usize = 4;
/// Index of the point light that moves.
const MOVING_LIGHT: usize = 0;
/// Index of the directional light.
const SUN: usize = 3;

fn white() -> Vec<Material> {
    vec![
        Material::diffuse("white", Vec3::ONE),
        Material::diffuse("grey", Vec3::splat(0.5)),
    ]
}

/// A floor, two boxes, an analytic sphere and a mesh sphere, lit by two point
/// lights, a spot and a directional light, all shifted by `offset`.
fn stage(offset: Vec3) -> Scene {
    let at = |p: Vec3| Affine3A::from_translation(p + offset);
    let cube = Arc::new(subdivided_cube(2));
    let ico = Arc::new(icosphere(2));
    let objects = vec![
        mesh_object("floor", &Arc::new(floor(6.0, 0.0)), 0, at(Vec3::ZERO)),
        mesh_object(
            "box a",
            &cube,
            1,
            at(Vec3::new(-2.0, 0.6, -1.0)) * Affine3A::from_scale(Vec3::splat(0.6)),
        ),
        mesh_object(
            "box b",
            &cube,
            0,
            at(Vec3::new(1.5, 0.8, 1.5))
                * Affine3A::from_rotation_y(0.6)
                * Affine3A::from_scale(Vec3::new(0.4, 0.8, 0.5)),
        ),
        sphere_object("ball", Vec3::ZERO, 0.5, 0, at(Vec3::new(-0.5, 1.2, 1.8))),
        mesh_object("mover", &ico, 1, mover_at(offset, 0.0)),
    ];
    let mut lights = vec![
        light(offset + Vec3::new(2.0, 5.0, 1.0), 40.0),
        light(offset + Vec3::new(-3.0, 4.0, -2.0), 30.0),
        Light {
            kind: LightKind::Spot {
                direction: -Vec3::Y,
                inner_cone: 0.3,
                outer_cone: 0.9,
            },
            ..light(offset + Vec3::new(0.0, 6.0, 3.0), 50.0)
        },
        Light {
            kind: LightKind::Directional {
                direction: Vec3::new(0.3, -1.0, 0.2).normalize(),
            },
            ..light(Vec3::ZERO, 2.0)
        },
    ];
    lights[1].color = Vec3::new(1.0, 0.8, 0.6);
    let mut scene = scene(objects, white(), lights);
    scene.camera = Camera {
        position: offset + Vec3::new(0.0, 4.0, 9.0),
        look_at: offset + Vec3::new(0.0, 0.8, 0.0),
        up: Vec3::Y,
        hfov_deg: 50.0,
        width: 64,
        height: 48,
    };
    scene
}

/// The mover's placement after moving `s` metres along x (and turning).
fn mover_at(offset: Vec3, s: f32) -> Affine3A {
    Affine3A::from_scale_rotation_translation(
        Vec3::new(0.35, 0.25, 0.3),
        Quat::from_rotation_z(0.4 + s) * Quat::from_rotation_y(0.7),
        offset + Vec3::new(0.3 + s, 0.6, -0.4),
    )
}

/// `o`'s world bounds: its shape's box through its placement.
fn world_bounds(o: &Object) -> Aabb {
    let local = match &o.shape {
        Shape::Mesh(m) => m.bounds(),
        Shape::Sphere(s) => s.bounds(),
    };
    local.transformed(&o.world_from_object)
}

/// The next frame of `scene`: object `MOVER` moved `s` metres (and turned), light
/// `MOVING_LIGHT` moved by `dl`. Returns the scene and the mover's swept box.
fn moved(scene: &Scene, offset: Vec3, s: f32, dl: Vec3) -> (Scene, Aabb) {
    let mut next = scene.clone();
    next.objects[MOVER].world_from_object = mover_at(offset, s);
    next.lights[MOVING_LIGHT].position += dl;
    let swept = world_bounds(&scene.objects[MOVER]).union(world_bounds(&next.objects[MOVER]));
    (next, swept)
}

/// Mesh settings that do not depend on the frame: a fixed step and box.
fn settings(offset: Vec3) -> LightMeshSettings {
    LightMeshSettings {
        step: Some(0.2),
        k: Some(2.0),
        bounds: Some(Aabb::new(
            offset + Vec3::new(-7.0, -1.0, -7.0),
            offset + Vec3::new(7.0, 7.0, 7.0),
        )),
        ..Default::default()
    }
}

fn mesh_for(scene: &Scene, offset: Vec3) -> LightMesh {
    LightMesh::new(&settings(offset), scene.bounds(), &scene.lights).unwrap()
}

/// Fills `mesh` over every lattice point of the outer level inside `near`
/// and `extra` more chosen at random above the floor; returns how many.
fn fill(mesh: &LightMesh, accel: &SceneAccel, near: Aabb, extra: usize, seed: u64) -> usize {
    let level = mesh.outer_level().unwrap();
    let dims = level.dims();
    let mut cells = Vec::new();
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                if near.contains(level.point([x, y, z])) {
                    cells.push([x, y, z]);
                }
            }
        }
    }
    let mut rng = Rng::new(seed);
    let floor_y = level.bounds.min.y + 1.0;
    let mut added = 0;
    for _ in 0..extra * 20 {
        if added == extra {
            break;
        }
        let c = [
            rng.below(dims[0] as usize) as u32,
            rng.below(dims[1] as usize) as u32,
            rng.below(dims[2] as usize) as u32,
        ];
        let x = level.point(c);
        if x.y > floor_y && !near.contains(x) {
            cells.push(c);
            added += 1;
        }
    }
    for &c in &cells {
        mesh.mask_id(level, c, accel);
    }
    mesh.counters().computed as usize
}

fn grown(b: Aabb, d: f32) -> Aabb {
    Aabb::new(b.min - Vec3::splat(d), b.max + Vec3::splat(d))
}

/// Test-side oracle: whether `o + t d`, `0 <= t <= t_end`, meets `b` (in
/// `f64`, a plain slab test).
fn meets(b: Aabb, o: Vec3, d: Vec3, t_end: f64) -> bool {
    let (o, d) = (o.as_dvec3(), d.as_dvec3());
    let (lo, hi): (DVec3, DVec3) = (b.min.as_dvec3(), b.max.as_dvec3());
    let (mut t0, mut t1) = (0.0f64, t_end);
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < lo[a] || o[a] > hi[a] {
                return false;
            }
        } else {
            let (n, f) = ((lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]);
            t0 = t0.max(n.min(f));
            t1 = t1.min(n.max(f));
        }
    }
    t0 <= t1
}

/// Whether a segment from `x` to some light of `lights` other than `skip`
/// meets `b`.
fn some_segment_meets(b: Aabb, x: Vec3, lights: &[Light], skip: Option<usize>) -> bool {
    lights.iter().enumerate().any(|(i, l)| {
        Some(i) != skip
            && match l.kind {
                LightKind::Directional { direction } => meets(b, x, -direction, f64::INFINITY),
                _ => meets(b, x, l.position - x, 1.0),
            }
    })
}

/// Mask words of each computed point of `mesh`, by (level, cell).
fn masks_of(mesh: &LightMesh) -> HashMap<(usize, [u32; 3]), Vec<u64>> {
    mesh.computed_points()
        .into_iter()
        .map(|(l, c, id)| ((l, c), mesh.mask(id).collect()))
        .collect()
}

/// Test 1 at `offset`: fill, move the mover and a light, carry the mesh
/// over, and check every previously computed point by brute force.
fn carried_masks_are_exact(offset: Vec3) {
    let scene_a = stage(offset);
    let mut accel = SceneAccel::build(&scene_a);
    let mesh = mesh_for(&scene_a, offset);
    let (scene_b, swept) = moved(&scene_a, offset, 0.5, Vec3::new(0.7, 0.0, 0.3));
    let filled = fill(&mesh, &accel, grown(swept, 1.5), 3000, 5);
    let before = masks_of(&mesh);
    assert_eq!(before.len(), filled);

    // The next frame's geometry through the two-level path: a new transform
    // and a rebuilt top level, nothing else.
    accel.set_transforms(&[(MOVER, scene_b.objects[MOVER].world_from_object)]);
    let (next, reuse) = mesh
        .next_frame(
            &FrameChange {
                lights: &scene_b.lights,
                swept: &[swept],
            },
            &accel,
        )
        .unwrap();
    let counters = next.counters();
    let after = masks_of(&next);
    let level = mesh.outer_level().unwrap();
    let moved_bit = 1u64 << MOVING_LIGHT;

    let (mut changed_by_object, mut changed_by_light, mut retraced_changes) = (0, 0, 0);
    let mut changed_by_object_dropped = 0;
    // The points filled at random over the scene, away from the mover, and
    // how many of them were kept.
    let (mut far, mut far_kept) = (0u32, 0u32);
    let mut dropped_far = Vec::new();
    for (&(l, c), old) in &before {
        assert_eq!(
            l,
            mesh.levels().len() - 1,
            "only the outer level was filled"
        );
        let x = level.point(c);
        let fresh = next.evaluate(x, &accel);
        let diff = old[0] ^ fresh[0];
        changed_by_object += (diff & !moved_bit != 0) as u32;
        changed_by_light += (diff & moved_bit != 0) as u32;
        let is_far = !grown(swept, 1.5).contains(x);
        far += is_far as u32;
        far_kept += (is_far && after.contains_key(&(l, c))) as u32;
        match after.get(&(l, c)) {
            Some(kept) => {
                assert_eq!(
                    kept, &fresh,
                    "kept point {c:?} at {x} has mask {kept:?}, traced afresh {fresh:?} (was {old:?})"
                );
                assert!(
                    !some_segment_meets(swept, x, &scene_b.lights, Some(MOVING_LIGHT)),
                    "point {c:?} at {x} kept, but a segment to a still light meets the swept box"
                );
                retraced_changes += (diff & moved_bit != 0) as u32;
            }
            None => {
                changed_by_object_dropped += (diff & !moved_bit != 0) as u32;
                // Dropped only where a segment to a still light comes within
                // the margin of the swept box ("and nothing else").
                let near = grown(
                    swept,
                    2.0 * SWEPT_MARGIN * (1.0 + offset.abs().max_element() + 10.0),
                );
                if !some_segment_meets(near, x, &scene_b.lights, Some(MOVING_LIGHT)) {
                    dropped_far.push((c, x));
                }
            }
        }
    }
    for k in after.keys() {
        assert!(before.contains_key(k), "{k:?} is new in the carried mesh");
    }
    let n = before.len() as u64;
    let kept_share = reuse.kept as f64 / n as f64;
    let summary = format!(
        "offset {offset}: {n} points, kept {} ({:.1} %), invalidated {}, segments {}; \
         masks changed by the object {changed_by_object}, by the light {changed_by_light} \
         ({retraced_changes} of them retraced on kept points); of the {far} points away from \
         the mover, {far_kept} kept ({:.1} %)",
        reuse.kept,
        100.0 * kept_share,
        reuse.invalidated,
        reuse.segments,
        100.0 * far_kept as f64 / far as f64,
    );
    println!("{summary}");
    assert!(
        dropped_far.is_empty(),
        "{summary}: dropped with no segment near the swept box: {dropped_far:?}"
    );
    assert_eq!(reuse.kept + reuse.invalidated, n, "{summary}");
    assert_eq!(after.len() as u64, reuse.kept, "{summary}");
    assert_eq!(reuse.lights_moved, 1, "{summary}");
    assert_eq!(reuse.segments, reuse.kept, "{summary}");
    assert_eq!(
        counters.computed, reuse.kept,
        "{summary}: N_LM of the carried mesh"
    );
    assert_eq!(counters.segments, reuse.segments, "{summary}");
    // The test is not vacuous: the object and the light both changed masks,
    // and the retrace corrected some kept ones.
    assert!(changed_by_object > 0, "{summary}");
    assert_eq!(changed_by_object_dropped, changed_by_object, "{summary}");
    assert!(retraced_changes > 0, "{summary}");
    assert!(reuse.invalidated > 0, "{summary}");
    // A small mover leaves most of the mesh standing, even with most of the
    // points filled right around it, and nearly all of it elsewhere.
    assert!(kept_share > 0.6, "{summary}");
    assert!(
        far > 1000 && far_kept as f64 > 0.95 * far as f64,
        "{summary}"
    );

    // A later lookup fills a dropped point lazily, with the fresh mask.
    let dropped = before.keys().find(|k| !after.contains_key(k)).unwrap();
    let next_level = next.outer_level().unwrap();
    let id = next.mask_id(next_level, dropped.1, &accel);
    let want = next.evaluate(next_level.point(dropped.1), &accel);
    assert_eq!(next.mask(id).collect::<Vec<_>>(), want);
    assert_eq!(next.counters().computed, reuse.kept + 1);
}

#[test]
fn carried_masks_equal_fresh_ones_near_the_origin() {
    carried_masks_are_exact(Vec3::ZERO);
}

#[test]
fn carried_masks_equal_fresh_ones_far_from_the_origin() {
    carried_masks_are_exact(Vec3::new(3000.0, 40.0, -2000.0));
}

/// Test 2: lights that keep their places (new colours and intensities; the
/// camera and materials are no part of a mask) and nothing moved: every mask
/// kept as it was, nothing traced.
#[test]
fn camera_and_colour_changes_keep_every_mask() {
    let scene = stage(Vec3::ZERO);
    let accel = SceneAccel::build(&scene);
    let mesh = mesh_for(&scene, Vec3::ZERO);
    let filled = fill(
        &mesh,
        &accel,
        Aabb::new(Vec3::splat(-1.5), Vec3::splat(1.5)),
        2000,
        9,
    );
    let mut lights = scene.lights.clone();
    for (i, l) in lights.iter_mut().enumerate() {
        l.color = Vec3::new(0.2, 0.9, 0.4 + i as f32 * 0.1);
        l.intensity *= 3.0;
    }
    let (next, reuse) = mesh
        .next_frame(
            &FrameChange {
                lights: &lights,
                swept: &[],
            },
            &accel,
        )
        .unwrap();
    assert_eq!(
        reuse,
        FrameReuse {
            kept: filled as u64,
            invalidated: 0,
            lights_moved: 0,
            segments: 0,
        }
    );
    assert_eq!(masks_of(&next), masks_of(&mesh));
    let c = next.counters();
    assert_eq!((c.computed, c.segments), (filled as u64, 0));
    assert_eq!(c.distinct_masks, mesh.counters().distinct_masks);
}

/// Test 3: only a light moves. Nothing is dropped; each kept point traces one
/// segment, and the bit is right everywhere. Then the sun turns, on the
/// carried mesh.
#[test]
fn a_moving_light_retraces_only_its_own_bit() {
    let scene = stage(Vec3::ZERO);
    let accel = SceneAccel::build(&scene);
    let mesh = mesh_for(&scene, Vec3::ZERO);
    let filled = fill(
        &mesh,
        &accel,
        Aabb::new(Vec3::splat(-2.0), Vec3::splat(2.0)),
        2000,
        13,
    ) as u64;
    let before = masks_of(&mesh);
    let level = mesh.outer_level().unwrap();

    let mut lights = scene.lights.clone();
    lights[MOVING_LIGHT].position += Vec3::new(-1.5, 0.5, 0.8);
    let (next, reuse) = mesh
        .next_frame(
            &FrameChange {
                lights: &lights,
                swept: &[],
            },
            &accel,
        )
        .unwrap();
    assert_eq!(
        reuse,
        FrameReuse {
            kept: filled,
            invalidated: 0,
            lights_moved: 1,
            segments: filled,
        }
    );
    let after = masks_of(&next);
    let mut flipped = 0;
    for (k, old) in &before {
        let fresh = next.evaluate(level.point(k.1), &accel);
        assert_eq!(after[k], fresh, "point {:?}", k.1);
        assert_eq!(
            old[0] & !(1 << MOVING_LIGHT),
            fresh[0] & !(1 << MOVING_LIGHT),
            "only the moved light's bit may change"
        );
        flipped += (old != &fresh) as u32;
    }
    assert!(flipped > 0, "the light's move changed no mask of {filled}");

    // The sun turns: its rays without end are retraced on the carried mesh.
    let mut turned = lights.clone();
    turned[SUN].kind = LightKind::Directional {
        direction: Vec3::new(-0.5, -1.0, 0.1).normalize(),
    };
    let (third, reuse) = next
        .next_frame(
            &FrameChange {
                lights: &turned,
                swept: &[],
            },
            &accel,
        )
        .unwrap();
    assert_eq!((reuse.kept, reuse.invalidated), (filled, 0));
    assert_eq!((reuse.lights_moved, reuse.segments), (1, filled));
    let mut flipped = 0;
    for (k, m) in masks_of(&third) {
        let fresh = third.evaluate(level.point(k.1), &accel);
        assert_eq!(m, fresh, "point {:?}", k.1);
        flipped += (after[&k] != fresh) as u32;
    }
    assert!(flipped > 0, "the sun's turn changed no mask of {filled}");
}

/// Test 4: frame B rendered with the mesh carried from frame A is frame B
/// rendered with a fresh mesh, pixel for pixel.
#[test]
fn a_carried_mesh_renders_the_frame_a_fresh_one_renders() {
    let offset = Vec3::ZERO;
    let scene_a = stage(offset);
    let settings_lmm = RenderSettings {
        width: scene_a.camera.width,
        height: scene_a.camera.height,
        spp: 1,
        method: Method::Lmm,
    };
    let bounds = settings(offset).bounds.unwrap();
    let mut accel = SceneAccel::build(&scene_a);
    let mesh_a = mesh_for(&scene_a, offset);
    render_with(
        &scene_a,
        &accel,
        &settings_lmm,
        Some(&mesh_a),
        &AtomicUsize::new(0),
    )
    .unwrap();
    let filled = mesh_a.counters().computed;

    let (mut scene_b, swept) = moved(&scene_a, offset, 0.5, Vec3::new(0.7, 0.0, 0.3));
    // The camera and a colour change too; they must not matter.
    scene_b.camera.position += Vec3::new(0.5, 0.2, 0.0);
    scene_b.lights[1].color = Vec3::new(0.4, 0.6, 1.0);
    accel.set_transforms(&[(MOVER, scene_b.objects[MOVER].world_from_object)]);
    let (carried, reuse) = mesh_a
        .next_frame(
            &FrameChange {
                lights: &scene_b.lights,
                swept: &[swept],
            },
            &accel,
        )
        .unwrap();
    let (film, _, stats) = render_with(
        &scene_b,
        &accel,
        &settings_lmm,
        Some(&carried),
        &AtomicUsize::new(0),
    )
    .unwrap();
    let fresh = LightMesh::new(&settings(offset), bounds, &scene_b.lights).unwrap();
    let (want, _, fresh_stats) = render_with(
        &scene_b,
        &accel,
        &settings_lmm,
        Some(&fresh),
        &AtomicUsize::new(0),
    )
    .unwrap();
    let summary = format!(
        "frame A filled {filled} points; carried: kept {} invalidated {} segments {}; \
         frame B traced {} new masks with the carried mesh, {} with a fresh one",
        reuse.kept,
        reuse.invalidated,
        reuse.segments,
        stats.mesh.computed - reuse.kept,
        fresh_stats.mesh.computed,
    );
    println!("{summary}");
    let differing: Vec<usize> = (0..film.pixels.len())
        .filter(|&i| {
            film.pixels[i].to_array().map(f32::to_bits)
                != want.pixels[i].to_array().map(f32::to_bits)
        })
        .collect();
    assert!(
        differing.is_empty(),
        "{summary}: {} pixels differ, first {:?}",
        differing.len(),
        &differing[..differing.len().min(10)]
    );
    assert!(reuse.kept > 0 && reuse.invalidated > 0, "{summary}");
    assert!(
        stats.mesh.computed - reuse.kept < fresh_stats.mesh.computed,
        "{summary}: carrying the mesh over saved nothing"
    );
    // Something is lit: the images mean something.
    assert!(want.pixels.iter().any(|p| p.x > 0.05), "{summary}");
}

/// Test 5: a light count other than the mesh's is an error, and so is a
/// swept box with a NaN; an empty box is ignored.
#[test]
fn a_wrong_light_count_is_an_error() {
    let scene = stage(Vec3::ZERO);
    let accel = SceneAccel::build(&scene);
    let mesh = mesh_for(&scene, Vec3::ZERO);
    fill(
        &mesh,
        &accel,
        Aabb::new(Vec3::splat(-0.5), Vec3::splat(0.5)),
        0,
        1,
    );
    for lights in [
        &scene.lights[..3],
        &[scene.lights.clone(), scene.lights.clone()].concat()[..],
    ] {
        let e = mesh
            .next_frame(&FrameChange { lights, swept: &[] }, &accel)
            .err()
            .unwrap_or_else(|| panic!("{} lights accepted by a mesh of 4", lights.len()));
        assert_eq!(e.path, "lights");
        assert!(
            e.message.contains(&lights.len().to_string()),
            "{}",
            e.message
        );
    }
    let nan = Aabb::new(Vec3::new(0.0, f32::NAN, 0.0), Vec3::ONE);
    let e = mesh
        .next_frame(
            &FrameChange {
                lights: &scene.lights,
                swept: &[Aabb::EMPTY, nan],
            },
            &accel,
        )
        .err()
        .expect("a NaN box accepted");
    assert_eq!(e.path, "swept[1]");
    let (_, reuse) = mesh
        .next_frame(
            &FrameChange {
                lights: &scene.lights,
                swept: &[Aabb::EMPTY],
            },
            &accel,
        )
        .unwrap();
    assert_eq!(reuse.invalidated, 0);
    // An infinite box drops every point that has a light left to test.
    let all = Aabb::new(Vec3::splat(f32::NEG_INFINITY), Vec3::splat(f32::INFINITY));
    let (next, reuse) = mesh
        .next_frame(
            &FrameChange {
                lights: &scene.lights,
                swept: &[all],
            },
            &accel,
        )
        .unwrap();
    assert_eq!(reuse.kept, 0);
    assert_eq!(next.counters().computed, 0);
}

/// Condition number of `xf`'s linear part (Frobenius norms: an upper bound
/// of the 2-norm's, within a factor 3).
fn condition(xf: &Affine3A) -> f32 {
    let m = lightmesh_core::glam::Mat3::from(xf.matrix3);
    let frobenius = |m: lightmesh_core::glam::Mat3| {
        (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()).sqrt()
    };
    frobenius(m) * frobenius(m.inverse())
}

/// The premise of `SWEPT_MARGIN`: every hit the accelerator finds on a
/// placed object lies within the object's world box grown by the margin of
/// the largest coordinate magnitude involved, for scales from 0.01 to 100 per
/// axis (a cube stretched into a wall, then turned), shears (scaled again
/// after the turn, as a child of a stretched parent in glTF), 3 km from the
/// origin, and rays that graze the object's extreme vertices.
#[test]
fn hits_on_placed_objects_lie_within_the_swept_margin() {
    let mut rng = Rng::new(21);
    let cube = Arc::new(subdivided_cube(1));
    let ico = Arc::new(icosphere(1));
    let (mut worst, mut hits) = (0f64, 0u32);
    let (mut worst_cond, mut max_cond) = (0f32, 0f32);
    for case in 0..240 {
        let offset = match case % 3 {
            0 => Vec3::ZERO,
            1 => Vec3::new(3000.0, 40.0, -2000.0),
            _ => rng.vec_range(-500.0, 500.0),
        };
        let scale = Vec3::new(
            10f32.powf(rng.range(-2.0, 2.0)),
            10f32.powf(rng.range(-2.0, 2.0)),
            10f32.powf(rng.range(-2.0, 2.0)),
        );
        let mut xf = Affine3A::from_scale_rotation_translation(
            scale,
            rng.rotation(),
            offset + rng.vec_range(-5.0, 5.0),
        );
        if case % 5 >= 2 {
            // Sheared: scaled again after the turn.
            let again = Vec3::new(
                10f32.powf(rng.range(-1.0, 1.0)),
                10f32.powf(rng.range(-1.0, 1.0)),
                10f32.powf(rng.range(-1.0, 1.0)),
            );
            let turn = Affine3A::from_quat(rng.rotation());
            xf = Affine3A::from_translation(xf.translation.into())
                * Affine3A::from_scale(again)
                * turn
                * Affine3A::from_scale(scale)
                * Affine3A::from_quat(rng.rotation());
        }
        let (object, vertices): (Object, Vec<Vec3>) = match case % 4 {
            0 => (mesh_object("cube", &cube, 0, xf), cube.positions.clone()),
            1 => (mesh_object("ico", &ico, 0, xf), ico.positions.clone()),
            _ => {
                let s = Sphere {
                    center: Vec3::ZERO,
                    radius: 1.0,
                };
                let poles = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
                (
                    sphere_object("ball", s.center, s.radius, 0, xf),
                    poles.to_vec(),
                )
            }
        };
        let b = world_bounds(&object);
        // A second object far away, so that rays go through the top level
        // as well as straight to the one structure.
        let other = sphere_object(
            "far",
            Vec3::ZERO,
            0.1,
            0,
            Affine3A::from_translation(offset + Vec3::splat(1000.0)),
        );
        let objects = if case % 2 == 0 {
            vec![object]
        } else {
            vec![object, other]
        };
        let accel = SceneAccel::build(&geometry_scene(objects));
        max_cond = max_cond.max(condition(&xf));
        for _ in 0..200 {
            // Aim at an extreme point of the object (a vertex, or a sphere's
            // pole along an axis of its own), jittered by a few ulps.
            let v = xf.transform_point3(vertices[rng.below(vertices.len())]);
            let target =
                v + rng.unit_vector() * (4.0 * f32::EPSILON * (1.0 + v.abs().max_element()));
            let o = target + rng.unit_vector() * rng.range(0.5, 30.0);
            let d = (target - o).normalize();
            let Some(h) = accel.intersect(&Ray::new(o, d), f32::INFINITY) else {
                continue;
            };
            hits += 1;
            let p = o.as_dvec3() + d.as_dvec3() * h.t as f64;
            let (lo, hi) = (b.min.as_dvec3(), b.max.as_dvec3());
            let out = (lo - p).max(p - hi).max(DVec3::ZERO).max_element();
            let magnitude = lo
                .abs()
                .max(hi.abs())
                .max_element()
                .max(o.abs().max_element() as f64);
            let ulps = out / (1.0 + magnitude) / f32::EPSILON as f64;
            if ulps > worst {
                (worst, worst_cond) = (ulps, condition(&xf));
            }
        }
    }
    let allowed = (SWEPT_MARGIN / f32::EPSILON) as f64;
    println!(
        "{hits} hits, transforms' condition numbers up to {max_cond:.0}; the farthest outside \
         its box by {worst:.1} ulps of the magnitude (condition number {worst_cond:.0}; margin {allowed})"
    );
    assert!(hits > 10_000, "{hits} hits");
    assert!(
        worst < allowed,
        "a hit {worst:.1} ulps outside its box, beyond the margin of {allowed}"
    );
}
