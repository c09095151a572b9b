//! The procedural `street` scene: size, instancing, determinism, and lamps
//! whose lights sit just below their heads, outside all geometry.

use std::collections::HashSet;
use std::sync::Arc;

use lightmesh_core::accel::{Accelerator, SceneAccel};
use lightmesh_core::geometry::Ray;
use lightmesh_core::glam::Vec3;
use lightmesh_core::scene::{Scene, Shape};
use lightmesh_scene::{builtin, street};

fn unique_triangles(s: &Scene) -> (usize, usize) {
    let mut seen = HashSet::new();
    let mut tris = 0;
    for o in &s.objects {
        if let Shape::Mesh(m) = &o.shape {
            if seen.insert(Arc::as_ptr(m)) {
                tris += m.indices.len();
            }
        }
    }
    (seen.len(), tris)
}

#[test]
fn street_has_about_a_million_triangles_mostly_instanced() {
    let t = std::time::Instant::now();
    let s = builtin("street").unwrap();
    let took = t.elapsed();
    s.validate().unwrap();
    let n = s.triangle_count();
    let (meshes, unique) = unique_triangles(&s);
    println!(
        "street: {n} triangles ({unique} unique in {meshes} meshes), {} objects, {} lights, built in {took:?}",
        s.objects.len(),
        s.lights.len()
    );
    assert!((900_000..=1_300_000).contains(&n), "{n} triangles");
    assert!(
        n > 5 * unique,
        "{n} triangles but {unique} unique: instancing is not used"
    );
    assert!(meshes < s.objects.len() / 2);
    assert_eq!(s.lights.len(), 64);
    assert_eq!(s, street(lightmesh_scene::street::DEFAULT_LAMPS));
    // Every material is used, and each object names one.
    let used: HashSet<u32> = s.objects.iter().map(|o| o.material).collect();
    assert_eq!(used.len(), s.materials.len());
}

#[test]
fn street_is_deterministic_and_lamps_change_only_lamps() {
    let a = street(64);
    let b = street(64);
    assert_eq!(a, b);
    let c = street(8);
    let not_lamp = |s: &Scene| {
        s.objects
            .iter()
            .filter(|o| !o.name.starts_with("lamp_"))
            .cloned()
            .collect::<Vec<_>>()
    };
    assert_eq!(not_lamp(&a), not_lamp(&c));
    assert_eq!(c.lights.len(), 8);
    assert_eq!(c.objects.len(), a.objects.len() - 2 * (64 - 8));
    for n in [0, 1, 7] {
        let s = street(n);
        s.validate().unwrap();
        assert_eq!(s.lights.len(), n);
    }
}

#[test]
fn lamps_line_both_sides_with_pleasant_warm_lights() {
    let s = street(64);
    let right = s.lights.iter().filter(|l| l.position.x > 0.0).count();
    assert_eq!(right, 32);
    for l in &s.lights {
        assert!((5.0..=6.0).contains(&l.position.y), "{}", l.position);
        assert!((30.0..=80.0).contains(&l.intensity));
        assert!(
            l.color.x >= l.color.y && l.color.y >= l.color.z,
            "warm: {}",
            l.color
        );
        // Over the parking lane, between the road's centre and the curb.
        assert!((3.0..6.0).contains(&l.position.x.abs()), "{}", l.position);
    }
    let c = &s.camera;
    assert!((1.5..=1.9).contains(&c.position.y), "eye height");
    assert!(
        c.look_at.z < c.position.z - 10.0,
        "looks down the street (-Z)"
    );
}

#[test]
fn lights_sit_below_their_lamp_heads_outside_all_geometry() {
    let s = street(64);
    let accel = SceneAccel::build(&s);
    // 200 directions spread over the sphere (a Fibonacci lattice).
    let dirs: Vec<Vec3> = (0..200)
        .map(|k| {
            let y = 1.0 - (k as f32 + 0.5) / 100.0;
            let r = (1.0 - y * y).max(0.0).sqrt();
            let phi = k as f32 * 2.399_963;
            Vec3::new(r * phi.cos(), y, r * phi.sin())
        })
        .collect();
    for (i, l) in s.lights.iter().enumerate() {
        let up = accel
            .intersect(&Ray::new(l.position, Vec3::Y), 1.0)
            .unwrap_or_else(|| panic!("light {i}: nothing above"));
        let head = &s.objects[up.instance as usize];
        assert!(
            head.name.ends_with(".head"),
            "light {i}: {} above it",
            head.name
        );
        assert!(up.t < 0.2, "light {i}: head {} m above", up.t);
        // A light enclosed by a closed mesh would hit it in every direction;
        // in the street's canyon, the sky shows in some.
        let escapes = dirs
            .iter()
            .filter(|d| accel.intersect(&Ray::new(l.position, **d), 1e5).is_none())
            .count();
        assert!(
            escapes >= 1,
            "light {i} at {} escapes in only {escapes} directions",
            l.position
        );
        // Nothing but the head within 0.05 m.
        for d in &dirs {
            if let Some(h) = accel.intersect(&Ray::new(l.position, *d), 0.05) {
                panic!(
                    "light {i}: {} is {} m away",
                    s.objects[h.instance as usize].name, h.t
                );
            }
        }
    }
}

#[test]
fn the_camera_sees_the_street() {
    let s = street(64);
    let accel = SceneAccel::build(&s);
    let frame = s.camera.frame();
    let (w, h) = (s.camera.width, s.camera.height);
    let mut hits = 0;
    let mut total = 0;
    for j in (0..h).step_by(24) {
        for i in (0..w).step_by(32) {
            total += 1;
            if accel
                .intersect(&frame.ray(i, j, 0.5, 0.5), f32::INFINITY)
                .is_some()
            {
                hits += 1;
            }
        }
    }
    // Mostly buildings and street, some night sky at the top.
    assert!(
        hits * 10 > total * 6 && hits < total,
        "{hits} of {total} camera rays hit"
    );
    // The centre ray runs down the street to the far end.
    let centre = accel
        .intersect(&frame.ray(w / 2, h / 2, 0.5, 0.5), f32::INFINITY)
        .unwrap();
    assert!(
        centre.t > 40.0,
        "the view down the street is blocked at {} m by {}",
        centre.t,
        s.objects[centre.instance as usize].name
    );
}
