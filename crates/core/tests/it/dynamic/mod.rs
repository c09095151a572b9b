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

mod swept;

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
