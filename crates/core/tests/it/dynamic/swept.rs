//! The swept-box test: its margin covers where the accelerator hits placed objects (ill-
//! conditioned transforms far from the origin), and it finds every crossing segment.

use super::*;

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
