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

use crate::common;

use std::collections::HashMap;
use std::sync::Arc;

use common::*;
use lightmesh_core::glam::{DVec3, Quat};
use lightmesh_core::lightmesh::{FrameChange, FrameReuse, RETRACE_MAX_SHARE, SWEPT_MARGIN};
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
    meets_grown(b, 0.0, o, d, t_end)
}

/// [`meets`] against `b` grown by `g` on every side (in `f64`).
fn meets_grown(b: Aabb, g: f64, o: Vec3, d: Vec3, t_end: f64) -> bool {
    let (o, d) = (o.as_dvec3(), d.as_dvec3());
    let (lo, hi): (DVec3, DVec3) = (b.min.as_dvec3() - g, b.max.as_dvec3() + g);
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

/// The bits of `swept_bits`, by (level, cell).
fn swept_of(mesh: &LightMesh, change: &FrameChange) -> HashMap<(usize, [u32; 3]), Vec<u64>> {
    mesh.swept_bits(change)
        .unwrap()
        .into_iter()
        .map(|p| ((p.level, p.cell), p.bits))
        .collect()
}

/// Test 1 at `offset`: fill, move the mover and a light, carry the mesh
/// over, and check every previously computed point by brute force. With
/// `big`, the light stays and a second swept box covers part of the floor
/// (a box may be larger than what moved), so that some points have every
/// segment crossed and are dropped.
fn carried_masks_are_exact(offset: Vec3, big: bool) {
    let scene_a = stage(offset);
    let mut accel = SceneAccel::build(&scene_a);
    let mesh = mesh_for(&scene_a, offset);
    let dl = if big {
        Vec3::ZERO
    } else {
        Vec3::new(0.7, 0.0, 0.3)
    };
    let (scene_b, swept) = moved(&scene_a, offset, 0.5, dl);
    let filled = fill(&mesh, &accel, grown(swept, 1.5), 3000, 5);
    let before = masks_of(&mesh);
    assert_eq!(before.len(), filled);
    let mut boxes = vec![swept];
    if big {
        boxes.push(Aabb::new(
            offset + Vec3::new(-6.0, -0.5, 2.0),
            offset + Vec3::new(6.0, 0.3, 6.0),
        ));
    }
    let change = FrameChange {
        lights: &scene_b.lights,
        swept: &boxes,
    };
    let swept_bits = swept_of(&mesh, &change);
    assert_eq!(swept_bits.len(), before.len());

    // The next frame's geometry through the two-level path: a new transform
    // and a rebuilt top level, nothing else.
    accel.set_transforms(&[(MOVER, scene_b.objects[MOVER].world_from_object)]);
    let (next, reuse) = mesh.next_frame(&change, &accel).unwrap();
    let counters = next.counters();
    let after = masks_of(&next);
    let level = mesh.outer_level().unwrap();
    let moved_bit = if big { 0 } else { 1u64 << MOVING_LIGHT };
    let limit = (RETRACE_MAX_SHARE * scene_b.lights.len() as f32) as u32;

    let (mut changed_by_object, mut changed_by_light, mut retraced_changes) = (0, 0, 0);
    let (mut bits, mut with_bits, mut object_changes_retraced) = (0u64, 0u64, 0u64);
    // The points filled at random over the scene, away from the mover, and
    // how many of them were kept without a bit retraced for it.
    let (mut far, mut far_untouched) = (0u32, 0u32);
    let mut retraced_far = Vec::new();
    for (&(l, c), old) in &before {
        assert_eq!(
            l,
            mesh.levels().len() - 1,
            "only the outer level was filled"
        );
        let x = level.point(c);
        let fresh = next.evaluate(x, &accel);
        let diff = old[0] ^ fresh[0];
        let crossed = swept_bits[&(l, c)][0];
        assert_eq!(
            crossed & moved_bit,
            0,
            "a moved light's bit among the swept"
        );
        // Conservative: every bit the object changed is among those tested
        // as crossing.
        assert_eq!(
            diff & !moved_bit & !crossed,
            0,
            "point {c:?} at {x}: bits {:b} changed by the object, not found by the swept test ({crossed:b})",
            diff & !moved_bit
        );
        changed_by_object += (diff & !moved_bit != 0) as u32;
        changed_by_light += (diff & moved_bit != 0) as u32;
        let is_far = !grown(swept, 1.5).contains(x);
        far += is_far as u32;
        far_untouched += (is_far && crossed == 0) as u32;
        // Crossed only where a segment to a still light comes within the
        // margin of a swept box ("and nothing else").
        for i in 0..scene_b.lights.len() {
            if crossed & (1 << i) != 0 {
                let lights = &scene_b.lights[i..=i];
                let margin = 2.0 * SWEPT_MARGIN * (1.0 + offset.abs().max_element() + 10.0);
                if !boxes
                    .iter()
                    .any(|&b| some_segment_meets(grown(b, margin), x, lights, None))
                {
                    retraced_far.push((c, x, i));
                }
            }
        }
        match after.get(&(l, c)) {
            Some(kept) => {
                assert_eq!(
                    kept, &fresh,
                    "kept point {c:?} at {x} has mask {kept:?}, traced afresh {fresh:?} (was {old:?})"
                );
                assert!(crossed.count_ones() <= limit, "point {c:?} kept");
                retraced_changes += (diff & moved_bit != 0) as u32;
                bits += crossed.count_ones() as u64;
                with_bits += (crossed != 0) as u64;
                object_changes_retraced += (diff & !moved_bit != 0) as u64;
            }
            None => {
                assert!(
                    crossed.count_ones() > limit,
                    "point {c:?} at {x} dropped with {} crossed bits",
                    crossed.count_ones()
                );
            }
        }
    }
    for k in after.keys() {
        assert!(before.contains_key(k), "{k:?} is new in the carried mesh");
    }
    let n = before.len() as u64;
    let summary = format!(
        "offset {offset}, big box {big}: {n} points, kept {} ({} with {} bits retraced for the \
         object), dropped {}, segments for the light {}; masks changed by the object \
         {changed_by_object} ({object_changes_retraced} retraced on kept points), by the light \
         {changed_by_light} ({retraced_changes} retraced on kept points); of the {far} points \
         away from the mover, {far_untouched} untouched ({:.1} %)",
        reuse.kept,
        reuse.masks_retraced,
        reuse.bits_retraced,
        reuse.invalidated,
        reuse.segments,
        100.0 * far_untouched as f64 / far as f64,
    );
    println!("{summary}");
    assert!(
        retraced_far.is_empty(),
        "{summary}: bits retraced with no segment near a swept box: {retraced_far:?}"
    );
    assert_eq!(reuse.kept + reuse.invalidated, n, "{summary}");
    assert_eq!(after.len() as u64, reuse.kept, "{summary}");
    assert_eq!(reuse.lights_moved, !big as u32, "{summary}");
    assert_eq!(reuse.segments, reuse.kept * !big as u64, "{summary}");
    assert_eq!(
        (reuse.bits_retraced, reuse.masks_retraced),
        (bits, with_bits),
        "{summary}"
    );
    assert_eq!(
        counters.computed, reuse.kept,
        "{summary}: N_LM of the carried mesh"
    );
    assert_eq!(
        counters.segments,
        reuse.segments + reuse.bits_retraced,
        "{summary}"
    );
    // The test is not vacuous: the object and the light both changed masks,
    // and the retraces corrected some kept ones.
    assert!(changed_by_object > 0, "{summary}");
    assert!(object_changes_retraced > 0, "{summary}");
    assert!(big || retraced_changes > 0, "{summary}");
    assert!(reuse.bits_retraced > 0, "{summary}");
    // Retracing the crossed bits costs far fewer segments than tracing the
    // masks they sit in: fewer than half their bits, on average.
    assert!(
        2 * reuse.bits_retraced < reuse.masks_retraced * scene_b.lights.len() as u64,
        "{summary}"
    );
    // A small mover leaves nearly all of the mesh elsewhere untouched.
    assert!(
        far > 1000 && far_untouched as f64 > 0.95 * far as f64,
        "{summary}"
    );
    if !big {
        // Three still lights, at most three bits of four crossed: none
        // dropped.
        assert_eq!(reuse.invalidated, 0, "{summary}");
        return;
    }
    assert!(reuse.invalidated > 0, "{summary}");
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
    carried_masks_are_exact(Vec3::ZERO, false);
    carried_masks_are_exact(Vec3::ZERO, true);
}

#[test]
fn carried_masks_equal_fresh_ones_far_from_the_origin() {
    carried_masks_are_exact(Vec3::new(3000.0, 40.0, -2000.0), false);
    carried_masks_are_exact(Vec3::new(3000.0, 40.0, -2000.0), true);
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
            ..Default::default()
        }
    );
    assert_eq!(masks_of(&next), masks_of(&mesh));
    let c = next.counters();
    assert_eq!((c.computed, c.segments), (filled as u64, 0));
    assert_eq!(c.stored_masks, mesh.counters().stored_masks);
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
            lights_moved: 1,
            segments: filled,
            ..Default::default()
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
    let settings_lmm = RenderSettings::new(Method::Lmm, 1);
    let bounds = settings(offset).bounds.unwrap();
    let mut accel = SceneAccel::build(&scene_a);
    let mesh_a = mesh_for(&scene_a, offset);
    render_with(
        &scene_a,
        &accel,
        &settings_lmm,
        RenderOptions::with_mesh(Some(&mesh_a)),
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
    let RenderOutput {
        film, lmm: stats, ..
    } = render_with(
        &scene_b,
        &accel,
        &settings_lmm,
        RenderOptions::with_mesh(Some(&carried)),
    )
    .unwrap();
    let fresh = LightMesh::new(&settings(offset), bounds, &scene_b.lights).unwrap();
    let RenderOutput {
        film: want,
        lmm: fresh_stats,
        ..
    } = render_with(
        &scene_b,
        &accel,
        &settings_lmm,
        RenderOptions::with_mesh(Some(&fresh)),
    )
    .unwrap();
    let summary = format!(
        "frame A filled {filled} points; carried: kept {} ({} with {} bits retraced), dropped {}, \
         segments for the light {}; frame B traced {} new masks with the carried mesh, {} with \
         a fresh one",
        reuse.kept,
        reuse.masks_retraced,
        reuse.bits_retraced,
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
    assert!(reuse.kept > 0 && reuse.bits_retraced > 0, "{summary}");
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

/// An accelerator with nothing in it: masks filled without geometry.
struct Nothing;

impl Accelerator for Nothing {
    fn intersect(&self, _: &Ray, _: f32) -> Option<Hit> {
        None
    }
    fn occluded(&self, _: &Ray, _: f32) -> bool {
        false
    }
    fn placement(&self, _: u32) -> lightmesh_core::accel::Placement {
        unreachable!("no objects")
    }
}

/// Test 6: the swept test against brute force. Over random meshes (near the
/// origin and up to tens of kilometres from it, steps from 1/30 to 1/120 of
/// their size), lights (point lights inside the mesh and far outside it, one
/// on a light point, one that is not finite, directional lights along an
/// axis and not, one that moved) and boxes (small, flat, thin, huge, far
/// away, and boxes with a corner or a face on a segment), every bit whose
/// segment meets a box (a plain `f64` slab test, no margin) is among
/// `swept_bits`, and every bit there has its segment within the margin of
/// a box (within 1.5 times [`SWEPT_MARGIN`] of the magnitude).
#[test]
fn the_swept_test_finds_every_crossing_segment() {
    let mut rng = Rng::new(77);
    let (mut crossing, mut reported, mut touching) = (0u64, 0u64, 0u64);
    let mut points_total = 0;
    for case in 0..16 {
        let offset = match case % 4 {
            0 => Vec3::ZERO,
            1 => Vec3::new(3000.0, 40.0, -2000.0),
            2 => rng.vec_range(-3.0e4, 3.0e4),
            _ => rng.vec_range(-100.0, 100.0),
        };
        let size = rng.range(5.0, 40.0);
        let bounds = Aabb::new(
            offset - Vec3::splat(size / 2.0),
            offset + Vec3::splat(size / 2.0),
        );
        let step = size / rng.range(30.0, 120.0);
        let settings = LightMeshSettings {
            step: Some(step),
            k: Some(2.0),
            bounds: Some(bounds),
            ..Default::default()
        };
        let directional = |d: Vec3| Light {
            kind: LightKind::Directional {
                direction: d.normalize(),
            },
            ..light(Vec3::ZERO, 1.0)
        };
        let mut lights: Vec<Light> = (0..8).map(|_| light(rng.in_box(bounds), 1.0)).collect();
        lights.push(light(offset + rng.unit_vector() * size * 20.0, 1.0));
        lights.push(light(offset + rng.unit_vector() * size * 3.0, 1.0));
        lights.push(directional(-Vec3::Y));
        lights.push(directional(Vec3::new(0.0, -1.0, 0.5)));
        lights.push(directional(rng.unit_vector()));
        let mesh0 = LightMesh::new(&settings, bounds, &lights).unwrap();
        let level = mesh0.outer_level().unwrap();
        let origin = level.point([0, 0, 0]);
        let dims = level.dims();
        let cell_at = |p: Vec3| {
            let u = ((p - origin) / step).round();
            [0, 1, 2].map(|a| (u[a].max(0.0) as u32).min(dims[a] - 1))
        };
        // A light on a light point (its segment there has length zero), and
        // in some cases a light that is not finite.
        let on_point = cell_at(rng.in_box(bounds));
        lights.push(light(level.point(on_point), 1.0));
        if case % 3 == 0 {
            lights.push(light(Vec3::new(f32::INFINITY, 0.0, 0.0), 1.0));
        }
        let mesh = LightMesh::new(&settings, bounds, &lights).unwrap();
        let level = mesh.outer_level().unwrap();

        // Boxes: small ones, flat ones, a thin rod, a huge one, one far away.
        let mut boxes = Vec::new();
        for k in 0..6 {
            let c = rng.in_box(bounds);
            let mut e = Vec3::new(rng.f32(), rng.f32(), rng.f32()) * size * 0.08;
            if k % 3 == 1 {
                e[k % 3] = 0.0;
            }
            boxes.push(Aabb::new(c - e, c + e));
        }
        let c = rng.in_box(bounds);
        boxes.push(Aabb::new(
            c - Vec3::new(size, 0.01, 0.01),
            c + Vec3::new(size, 0.01, 0.01),
        ));
        if case % 2 == 0 {
            let c = rng.in_box(bounds);
            boxes.push(Aabb::new(
                c - Vec3::splat(size * 0.3),
                c + Vec3::splat(size * 0.3),
            ));
        }
        boxes.push(Aabb::new(
            offset + Vec3::splat(size * 50.0),
            offset + Vec3::splat(size * 51.0),
        ));

        // Light points: everywhere, and clustered around the boxes.
        let mut cells = vec![on_point];
        for _ in 0..1500 {
            cells.push(cell_at(rng.in_box(bounds)));
        }
        for b in &boxes[..6] {
            for _ in 0..250 {
                cells.push(cell_at(rng.in_box(grown(*b, size * 0.1))));
            }
        }
        for &c in &cells {
            mesh.mask_id(level, c, &Nothing);
        }
        // Boxes touching segments: a corner, or a face, on a point of a
        // segment from a light point to a light.
        for k in 0..6 {
            let x = level.point(cells[rng.below(cells.len())]);
            let l = &lights[rng.below(8)];
            let y = x + (l.position - x) * rng.range(0.1, 0.9);
            let e = Vec3::splat(size * 0.02);
            boxes.push(if k % 2 == 0 {
                Aabb::new(y, y + e)
            } else {
                Aabb::new(Vec3::new(y.x, y.y - e.y, y.z - e.z), y + e)
            });
        }

        // Light 0 moved: its bit is retraced anyway, never reported.
        let mut next_lights = lights.clone();
        next_lights[0].position += Vec3::splat(step);
        let change = FrameChange {
            lights: &next_lights,
            swept: &boxes,
        };
        let bits = mesh.swept_bits(&change).unwrap();
        assert_eq!(bits.len() as u64, mesh.counters().computed);
        points_total += bits.len();
        for p in &bits {
            let (x, got) = (level.point(p.cell), &p.bits);
            for (i, l) in next_lights.iter().enumerate() {
                let set = got[i / 64] & (1 << (i % 64)) != 0;
                reported += set as u64;
                if i == 0 {
                    assert!(!set, "the moved light's bit is reported at {x}");
                    continue;
                }
                if !l.position.is_finite() {
                    assert!(set, "a light that is not finite is not reported at {x}");
                    continue;
                }
                let (d, t_end, lm) = match l.kind {
                    LightKind::Directional { direction } => (-direction, f64::INFINITY, 0.0),
                    _ => (l.position - x, 1.0, l.position.abs().max_element()),
                };
                let zero = matches!(l.kind, LightKind::Point) && (l.position - x).length() == 0.0;
                let touched: Vec<bool> = boxes
                    .iter()
                    .map(|&b| !zero && meets(b, x, d, t_end))
                    .collect();
                let hits = touched.iter().filter(|&&t| t).count() as u64;
                crossing += hits.min(1);
                touching += touched[boxes.len() - 6..].iter().any(|&t| t) as u64;
                if hits > 0 {
                    assert!(
                        set,
                        "case {case}: the segment from {x} to light {i} ({:?} at {}) meets a \
                         swept box, but its bit is not reported",
                        l.kind, l.position
                    );
                }
                if set {
                    let near = boxes.iter().any(|&b| {
                        let m = b
                            .min
                            .abs()
                            .max(b.max.abs())
                            .max_element()
                            .max(x.abs().max_element())
                            .max(lm);
                        let g = 1.5 * SWEPT_MARGIN as f64 * (1.0 + m as f64);
                        meets_grown(b, g, x, d, t_end)
                    });
                    assert!(
                        near,
                        "case {case}: the bit of light {i} at {x} is reported, but its segment \
                         comes near no box"
                    );
                }
            }
        }
    }
    println!(
        "{points_total} light points: {crossing} segments meet a box ({touching} of them a box \
         placed on a segment), {reported} bits reported"
    );
    assert!(points_total > 20_000, "{points_total}");
    assert!(crossing > 5_000 && touching > 50, "{crossing} {touching}");
}
