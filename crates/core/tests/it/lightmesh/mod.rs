//! The light mesh method (LMM, `docs/PAPER.md` steps 1-6, formula 2)
//! and its preview LMM1, tested against RRTA (formula 1) and against analytic
//! shadow edges:
//!
//! - away from shadow boundaries formula (2) is formula (1), bit for bit;
//! - the penumbra is about `2r` wide and straddles the sharp edge;
//! - step 3 stops light leaking through a thin wall (LMM1 leaks);
//! - masks are computed lazily, once each, for exactly the light points some
//!   shading point used, and the image does not depend on the thread count;
//! - step 6's fallback, region overrides, parameter validation (without
//!   allocating the lattice), masks of several words and mirror reflections.

use crate::common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::collections::HashSet;
use std::sync::Arc;
use std::sync::atomic::AtomicUsize;

use common::*;
use lightmesh_core::accel::Hit;
use lightmesh_core::integrator::{ShadingPoint, Whitted, Worker, light_term};
use lightmesh_core::lightmesh::{LevelParams, MAX_K};
use lightmesh_core::prelude::*;
use lightmesh_core::scene::ValidationError;

mod mirrors;
mod settings;
mod words;

// ---------------------------------------------------------------------------
// A per-thread allocation counter: "no allocation" is checked by bytes, not by
// timing (STYLE.md: never timing assertions in tests). Each test runs on its
// own thread, so the counter sees only the code under test.

struct Counting;

thread_local! {
    static ALLOCATED: Cell<usize> = const { Cell::new(0) };
}

fn count(bytes: usize) {
    let _ = ALLOCATED.try_with(|a| a.set(a.get().saturating_add(bytes)));
}

// SAFETY: every call forwards to `System` with the caller's arguments; the
// counter is a const-initialised thread local that never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count(layout.size());
        // SAFETY: forwarded as given.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count(layout.size());
        // SAFETY: forwarded as given.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count(new_size);
        // SAFETY: forwarded as given.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded as given.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// `f()` and the bytes it allocated on this thread.
fn allocated_by<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let before = ALLOCATED.with(Cell::get);
    let out = f();
    (out, ALLOCATED.with(Cell::get) - before)
}

// ---------------------------------------------------------------------------
// The sphere over a plane.

/// Height of the light straight above the sphere's centre.
const LIGHT_Y: f32 = 8.0;
const BALL_Y: f32 = 4.0;
const BALL_R: f32 = 1.0;
const PLANE: u32 = 0;

/// Radius of the sharp shadow of the sphere on `y = 0` for the light at
/// `(0, LIGHT_Y, 0)`: `LIGHT_Y tan(asin(R / d))`, `d = LIGHT_Y - BALL_Y`
/// (2.065591 here).
fn sharp_shadow_radius() -> f32 {
    let s = (BALL_R / (LIGHT_Y - BALL_Y)) as f64;
    (LIGHT_Y as f64 * s / (1.0 - s * s).sqrt()) as f32
}

/// A white plane `y = 0` (12 m square), a sphere of radius 1 at height 4,
/// `lights`, and a camera straight above looking down.
fn ball_scene(lights: Vec<Light>, side: u32, view_half_width: f32) -> Scene {
    let plane = Arc::new(floor(6.0, 0.0));
    let mut s = scene(
        vec![
            mesh_object("plane", &plane, 0, Affine3A::IDENTITY),
            sphere_object(
                "ball",
                Vec3::new(0.0, BALL_Y, 0.0),
                BALL_R,
                0,
                Affine3A::IDENTITY,
            ),
        ],
        vec![Material::diffuse("white", Vec3::splat(0.8))],
        lights,
    );
    let height = 14.0;
    s.camera = Camera {
        position: Vec3::new(0.0, height, 0.0),
        look_at: Vec3::ZERO,
        up: Vec3::Z,
        hfov_deg: 2.0 * (view_half_width / height).atan().to_degrees(),
        width: side,
        height: side,
    };
    s.validate().expect("test scenes are valid");
    s
}

fn one_light() -> Vec<Light> {
    vec![light(Vec3::new(0.0, LIGHT_Y, 0.0), 50.0)]
}

/// The paper's mesh (these tests check its statistics and formula (2); the
/// adaptive mesh's are in `adaptive.rs`).
fn mesh_settings(step: f32, k: f32) -> LightMeshSettings {
    LightMeshSettings {
        step: Some(step),
        k: Some(k),
        adaptive: Some(false),
        ..Default::default()
    }
}

fn mesh_for(scene: &Scene, settings: &LightMeshSettings) -> LightMesh {
    LightMesh::new(settings, scene.bounds(), &scene.lights).expect("valid mesh settings")
}

fn render_method(
    scene: &Scene,
    accel: &SceneAccel,
    method: Method,
    mesh: Option<&LightMesh>,
) -> (Film, RayCounts, LmmStats) {
    let options = RenderOptions::with_mesh(mesh);
    let out = render_with(scene, accel, &RenderSettings::new(method, 1), options)
        .expect("the render runs");
    (out.film, out.rays, out.lmm)
}

/// For every pixel of a 1-sample render (row-major), the primary hit and its
/// shading point.
fn primary_hits(scene: &Scene, accel: &SceneAccel) -> Vec<Option<(Hit, ShadingPoint)>> {
    let frame = scene.camera.frame();
    let tracer = Whitted::new(scene, accel);
    let mut out = Vec::new();
    for j in 0..scene.camera.height {
        for i in 0..scene.camera.width {
            let ray = frame.ray(i, j, 0.5, 0.5);
            out.push(
                accel
                    .intersect(&ray, f32::INFINITY)
                    .map(|hit| (hit, tracer.shading_point(&ray, &hit))),
            );
        }
    }
    out
}

/// The shading point of the plane (object 0) at `target`, seen from straight
/// above.
fn plane_point(tracer: &Whitted<'_, SceneAccel>, target: Vec3) -> ShadingPoint {
    let ray = Ray::new(target + Vec3::Y * 0.5, -Vec3::Y);
    let hit = tracer
        .accel
        .intersect(&ray, f32::INFINITY)
        .expect("the plane is below");
    assert_eq!(hit.instance, PLANE, "the ray at {target} hits the plane");
    tracer.shading_point(&ray, &hit)
}

fn bits(v: Vec3) -> [u32; 3] {
    v.to_array().map(f32::to_bits)
}

// ---------------------------------------------------------------------------
// 1. Away from shadow boundaries (2) equals (1).

#[test]
fn far_from_shadow_edges_lmm_equals_rrta_bit_for_bit() {
    let scene = ball_scene(one_light(), 32, 3.5);
    let accel = SceneAccel::build(&scene);
    let (h, k) = (0.05, 4.0);
    let mesh = mesh_for(&scene, &mesh_settings(h, k));
    let mesh1 = mesh_for(&scene, &mesh_settings(h, k));
    let r = mesh.outer().unwrap().radius;
    assert!((r - 0.2).abs() < 1e-6, "r = h kI = {r}");
    let s0 = sharp_shadow_radius();
    assert!((s0 - 2.065_591).abs() < 1e-5, "{s0}");

    let (rrta, _, _) = render_method(&scene, &accel, Method::Rrta, None);
    let (lmm, _, stats) = render_method(&scene, &accel, Method::Lmm, Some(&mesh));
    let (lmm1, _, _) = render_method(&scene, &accel, Method::Lmm1, Some(&mesh1));
    assert_eq!(stats.fallback, 0, "{stats:?}");

    // A light point within r of P (and above the plane) sees the light iff it
    // lies outside the shadow cone, whose radius at height y is
    // s0 - y tan(alpha); so every candidate agrees with P once P is more than
    // r / cos(alpha) = 1.033 r from the sharp edge. r + h + 2 cm is a margin.
    let far = r + h + 0.02;
    let (mut far_lit, mut far_dark, mut near, mut near_differ) = (0, 0, 0, 0);
    for (px, hit) in primary_hits(&scene, &accel).iter().enumerate() {
        let Some((hit, sp)) = hit else { continue };
        if hit.instance != PLANE {
            continue;
        }
        let edge = Vec3::new(sp.p.x, 0.0, sp.p.z).length() - s0;
        let (a, b, c) = (rrta.pixels[px], lmm.pixels[px], lmm1.pixels[px]);
        if edge.abs() > far {
            assert_eq!(
                bits(a),
                bits(b),
                "pixel {px} at {} ({edge:+.3} m from the edge): RRTA {a} vs LMM {b}",
                sp.p
            );
            assert_eq!(bits(a), bits(c), "pixel {px}: RRTA {a} vs LMM1 {c}");
            if a == Vec3::ZERO {
                far_dark += 1;
            } else {
                far_lit += 1;
            }
        } else if edge.abs() < 0.5 * r {
            near += 1;
            if bits(a) != bits(b) {
                near_differ += 1;
            }
        }
    }
    assert!(
        far_lit > 300 && far_dark > 50,
        "{far_lit} lit and {far_dark} dark pixels compared"
    );
    // Not vacuous: near the edge the two methods do differ.
    assert!(
        near > 10 && near_differ * 2 > near,
        "{near_differ} of {near} pixels near the edge differ"
    );
}

// ---------------------------------------------------------------------------
// 2. The penumbra: about 2r wide, inside and outside the sharp edge.

#[test]
fn the_penumbra_is_about_2r_wide_and_straddles_the_sharp_edge() {
    let scene = ball_scene(one_light(), 4, 3.5);
    let accel = SceneAccel::build(&scene);
    let rrta = Whitted::new(&scene, &accel);
    let s0 = sharp_shadow_radius();
    let white = &scene.materials[0];
    for (h, k) in [(0.05, 4.0), (0.1, 3.0)] {
        let mesh = mesh_for(&scene, &mesh_settings(h, k));
        let r = mesh.outer().unwrap().radius;
        assert_eq!(r, h * k);
        let lmm = Whitted::with_method(&scene, &accel, Method::Lmm, Some(&mesh));
        // Along a ray from the centre of the shadow, slightly off the lattice's
        // symmetry planes: the fraction of the unshadowed light, U_LM / Q.
        let dir = Vec3::new(1.0, 0.0, 0.37).normalize();
        let level = mesh.level_at(Vec3::ZERO).unwrap();
        let ball = Vec3::new(0.0, BALL_Y, 0.0);
        let lamp = scene.lights[0].position;
        let sample = |t: f32| -> (f32, f32) {
            let sp = plane_point(&rrta, dir * (s0 + t * r));
            let q = light_term(white, &sp, &scene.lights[0]).x;
            assert!(q > 0.0);
            let mut w = Worker::default();
            let u = lmm.direct_lmm(&mesh, &sp, &mut w).x;
            assert_eq!(w.lmm.fallback, 0, "{:?}", w.lmm);
            let sharp = rrta.direct(&sp, &mut RayCounts::default()).x;
            // Formula (2) against an analytic oracle: the share of the m
            // candidates (nothing hides them from P: step 3 keeps all) whose
            // segment to the light misses the sphere. A candidate within
            // rounding of the cone may go either way.
            let mut cands = Vec::new();
            mesh.gather(level, sp.p, sp.n_geom, &mut cands);
            let m = cands.len();
            assert_eq!(w.lmm.used, m as u64);
            let clearance = |x: Vec3| segment_distance(ball, x, lamp) - BALL_R;
            let lit = cands.iter().filter(|c| clearance(c.x) > 1e-4).count();
            let unsure = cands
                .iter()
                .filter(|c| clearance(c.x).abs() <= 1e-4)
                .count();
            let f = u / q;
            let (lo, hi) = (lit as f32 / m as f32, (lit + unsure) as f32 / m as f32);
            assert!(
                f >= lo - 1e-6 && f <= hi + 1e-6,
                "h = {h}, {t} r: formula (2) gives {f}, the oracle {lit} (+{unsure}) of {m} = {lo}"
            );
            (u / q, sharp / q)
        };
        let what = format!("h = {h}, kI = {k}");
        // Fully dark beyond about r inside, fully lit beyond about r outside.
        for t in [-1.5, -1.25, -1.1] {
            let (f, sharp) = sample(t);
            assert_eq!((f, sharp), (0.0, 0.0), "{what}: {t} r inside");
        }
        for t in [1.05, 1.25, 1.5] {
            let (f, sharp) = sample(t);
            assert!(
                (f - 1.0).abs() < 1e-6 && (sharp - 1.0).abs() < 1e-6,
                "{what}: {t} r outside: {f} (sharp {sharp})"
            );
        }
        // Strictly between just inside the sharp shadow (where RRTA is dark)
        // and just outside it (where RRTA is fully lit).
        // (Light points above the plane see a shadow cone narrower by
        // y tan(alpha), which moves the half-lit point ~0.1 r inside.)
        for t in [-0.6, -0.3, -0.1] {
            let (f, sharp) = sample(t);
            assert_eq!(sharp, 0.0, "{what}: {t} r is inside the sharp shadow");
            let most = if t <= -0.3 { 0.5 } else { 1.0 };
            assert!(f > 0.0 && f < most, "{what}: {t} r inside: fraction {f}");
        }
        for t in [0.1, 0.3, 0.6] {
            let (f, sharp) = sample(t);
            assert!((sharp - 1.0).abs() < 1e-6, "{what}: {t} r outside");
            assert!(f > 0.5 && f < 1.0, "{what}: {t} r outside: fraction {f}");
        }
        // About half at the edge.
        let (f, _) = sample(0.0);
        // About half at the edge (a little more: the half-lit point lies
        // ~0.1 r inside, see above, and the shadow's outline is convex).
        assert!((f - 0.5).abs() < 0.15, "{what}: fraction {f} at the edge");
        // The measured width: from the last fully dark sample to the first
        // fully lit one, in steps of r / 40.
        let ts: Vec<f32> = (-80..=80).map(|i| i as f32 / 40.0).collect();
        let fs: Vec<f32> = ts.iter().map(|&t| sample(t).0).collect();
        let first_lit = ts[fs.iter().position(|&f| f > 0.0).unwrap()];
        let last_dark = ts[fs.iter().rposition(|&f| f < 1.0 - 1e-6).unwrap()];
        let width = last_dark - first_lit;
        // The lattice is discrete: the candidates reach up to r from P less
        // up to about a step, so the width is 2r less at most ~1.5 h.
        let narrowest = 2.0 - 1.5 * h / r;
        assert!(
            width >= narrowest && width <= 2.1,
            "{what}: penumbra {width} r wide (from {first_lit} r to {last_dark} r), not in {narrowest} r ..= 2.1 r"
        );
        // Smooth: no step larger than a few candidates' share.
        for (i, pair) in fs.windows(2).enumerate() {
            assert!(
                pair[1] >= pair[0] - 0.05,
                "{what}: fraction falls from {} to {} at {} r",
                pair[0],
                pair[1],
                ts[i + 1]
            );
        }
    }
}

// ---------------------------------------------------------------------------
// 3. Step 3 stops leaks through thin walls.

#[test]
fn step_3_stops_light_leaking_through_a_thin_wall_and_lmm1_leaks() {
    // A floor, a two-sided quad wall in the plane x = 0 (reaching below the
    // floor, so nothing passes under it) and a light on the wall's -x side.
    let floor_mesh = Arc::new(floor(5.0, 0.0));
    let wall = Arc::new(quad(
        Vec3::new(0.0, -0.5, -3.0),
        Vec3::new(0.0, 2.0, -3.0),
        Vec3::new(0.0, 2.0, 3.0),
        Vec3::new(0.0, -0.5, 3.0),
    ));
    let scene = scene(
        vec![
            mesh_object("floor", &floor_mesh, 0, Affine3A::IDENTITY),
            mesh_object("wall", &wall, 0, Affine3A::IDENTITY),
        ],
        vec![Material::diffuse("white", Vec3::ONE)],
        vec![light(Vec3::new(-2.0, 3.0, 0.0), 20.0)],
    );
    scene.validate().unwrap();
    let accel = SceneAccel::build(&scene);
    let (h, k) = (0.05, 2.0);
    let mesh = mesh_for(&scene, &mesh_settings(h, k));
    let r = mesh.outer().unwrap().radius;
    let rrta = Whitted::new(&scene, &accel);
    let lmm = Whitted::with_method(&scene, &accel, Method::Lmm, Some(&mesh));
    let lmm1 = Whitted::with_method(&scene, &accel, Method::Lmm1, Some(&mesh));

    // 4 cm behind the wall (closer than r = 10 cm): in the wall's shadow.
    let sp = plane_point(&rrta, Vec3::new(0.04, 0.0, 0.3));
    let q = light_term(&scene.materials[0], &sp, &scene.lights[0]);
    assert!(q.x > 0.0, "the light is above the floor");
    let sharp = rrta.direct(&sp, &mut RayCounts::default());
    assert_eq!(sharp, Vec3::ZERO, "RRTA: the wall hides the light");

    let mut w1 = Worker::default();
    let leak = lmm1.direct_lmm(&mesh, &sp, &mut w1);
    assert_eq!(w1.lmm.step3_tests, 0);
    assert!(
        leak.x > 0.05 * q.x,
        "LMM1 leaks: light points behind the wall see the light ({leak} of {q})"
    );

    let mut w = Worker::default();
    let u = lmm.direct_lmm(&mesh, &sp, &mut w);
    assert_eq!(
        u,
        Vec3::ZERO,
        "LMM: step 3 drops the light points behind the wall"
    );
    assert!(w.lmm.step3_tests > 0 && w.lmm.used > 0, "{:?}", w.lmm);
    assert!(w.lmm.used < w.lmm.step2, "{:?}", w.lmm);
    assert_eq!(w.lmm.fallback, 0, "formula (2), not the fallback, gave 0");

    // Farther than r from the wall the sphere holds no point behind it: LMM1
    // is dark there too, and on the lit side all three agree.
    let behind = plane_point(&rrta, Vec3::new(r + 2.0 * h, 0.0, 0.3));
    assert_eq!(
        lmm1.direct_lmm(&mesh, &behind, &mut Worker::default()),
        Vec3::ZERO
    );
    let lit = plane_point(&rrta, Vec3::new(-1.0, 0.0, 0.3));
    let want = rrta.direct(&lit, &mut RayCounts::default());
    assert!(want.x > 0.0);
    assert_eq!(lmm.direct_lmm(&mesh, &lit, &mut Worker::default()), want);
    assert_eq!(lmm1.direct_lmm(&mesh, &lit, &mut Worker::default()), want);
}

// ---------------------------------------------------------------------------
// 4. Laziness, each mask once, and thread-count independence.

fn two_lights() -> Vec<Light> {
    vec![
        light(Vec3::new(0.0, LIGHT_Y, 0.0), 50.0),
        light(Vec3::new(3.0, 7.0, -2.0), 30.0),
    ]
}

fn render_in_pool(
    scene: &Scene,
    accel: &SceneAccel,
    mesh: &LightMesh,
    threads: usize,
) -> (Film, RayCounts, LmmStats) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| render_method(scene, accel, Method::Lmm, Some(mesh)))
}

/// The stats that must not depend on scheduling (not the timings).
fn counted(s: &LmmStats) -> [u64; 9] {
    [
        s.shading_points,
        s.outside,
        s.fallback,
        s.step1,
        s.step2,
        s.used,
        s.step3_tests,
        s.mesh.computed,
        s.mesh.segments,
    ]
}

#[test]
fn masks_are_computed_lazily_once_each_and_the_image_ignores_thread_count() {
    // The sphere over the plane, and a thin wall standing on the plane, so
    // that step 3 drops light points (behind the wall) that step 2 kept.
    let mut scene = ball_scene(two_lights(), 20, 3.5);
    let wall = Arc::new(quad(
        Vec3::new(-2.0, -0.5, -2.0),
        Vec3::new(-2.0, 1.5, -2.0),
        Vec3::new(-2.0, 1.5, 2.0),
        Vec3::new(-2.0, -0.5, 2.0),
    ));
    scene
        .objects
        .push(mesh_object("wall", &wall, 0, Affine3A::IDENTITY));
    scene.validate().unwrap();
    let accel = SceneAccel::build(&scene);
    let ms = mesh_settings(0.1, 2.0);
    let nl = scene.lights.len() as u64;

    // The independent oracle: for every pixel's primary shading point (no
    // mirrors in this scene), the light points that survive steps 1-3, from a
    // separate mesh whose masks are never asked for.
    let oracle = mesh_for(&scene, &ms);
    let mut used: HashSet<(String, [u32; 3])> = HashSet::new();
    let mut gathered: HashSet<(String, [u32; 3])> = HashSet::new();
    let (mut fallback, mut step1, mut step2, mut step4) = (0, 0, 0, 0);
    let mut cands = Vec::new();
    let hits = primary_hits(&scene, &accel);
    for (_, sp) in hits.iter().flatten() {
        let level = oracle.level_at(sp.p).expect("inside the outer level");
        cands.clear();
        step1 += oracle.gather(level, sp.p, sp.n_geom, &mut cands) as u64;
        step2 += cands.len() as u64;
        let before = used.len();
        let mut m = 0;
        for c in &cands {
            gathered.insert((level.name.clone(), c.cell));
            let (seg, t_max) = sp.spawn_segment(c.x);
            if !accel.occluded(&seg, t_max) {
                m += 1;
                used.insert((level.name.clone(), c.cell));
            }
        }
        step4 += m;
        if m == 0 {
            fallback += 1;
            assert_eq!(used.len(), before);
        }
    }
    assert_eq!(oracle.counters().computed, 0, "gather computes no mask");
    assert_eq!(oracle.counters().segments, 0);
    assert!(
        used.len() > 1000 && used.len() < gathered.len(),
        "{} light points used of {} gathered",
        used.len(),
        gathered.len()
    );

    let mesh = mesh_for(&scene, &ms);
    assert_eq!(mesh.counters().computed, 0, "nothing before the render");
    let (film1, counts1, stats1) = render_in_pool(&scene, &accel, &mesh, 1);
    let c = mesh.counters();
    assert_eq!(
        c.computed,
        used.len() as u64,
        "N_LM: masks computed vs light points used"
    );
    assert_eq!(
        c.segments,
        c.computed * nl,
        "one segment per light per mask"
    );
    assert_eq!(counts1.mask, c.segments);
    assert_eq!(stats1.mesh, c);
    assert_eq!(
        [stats1.step1, stats1.step2, stats1.used, stats1.fallback],
        [step1, step2, step4, fallback]
    );
    assert_eq!(stats1.step3_tests, step2);
    assert_eq!(
        stats1.shading_points,
        hits.iter().flatten().count() as u64,
        "one shading point per primary hit"
    );
    // Two lights: at most 4 distinct masks. One thread stores each distinct
    // mask of a brick once (more threads may store a duplicate).
    let points = mesh.computed_points();
    let masks: HashSet<Vec<u64>> = points.iter().map(|p| mesh.mask(p.2).collect()).collect();
    assert!(masks.len() >= 3 && masks.len() <= 4, "{masks:?}");
    let per_brick: HashSet<(usize, [u32; 3], Vec<u64>)> = points
        .iter()
        .map(|&(l, c, id)| (l, c.map(|x| x >> 2), mesh.mask(id).collect()))
        .collect();
    assert_eq!(c.stored_masks, per_brick.len() as u64, "{c:?}");

    // Rendering again over the same mesh traces no mask: each was computed once.
    let (again, counts_again, _) = render_in_pool(&scene, &accel, &mesh, 4);
    assert_eq!(mesh.counters().computed, c.computed);
    assert_eq!(mesh.counters().segments, c.segments);
    assert_eq!(counts_again.mask, 0);
    assert!(again.pixels == film1.pixels);

    // A fresh mesh on 4 threads: the same image, N_LM and counts.
    let fresh = mesh_for(&scene, &ms);
    let (film4, counts4, stats4) = render_in_pool(&scene, &accel, &fresh, 4);
    assert_eq!(counts4, counts1);
    assert_eq!(counted(&stats4), counted(&stats1));
    assert_eq!(fresh.counters().computed, used.len() as u64);
    for (px, (a, b)) in film1.pixels.iter().zip(&film4.pixels).enumerate() {
        assert_eq!(
            bits(*a),
            bits(*b),
            "pixel {px}: 1 thread {a}, 4 threads {b}"
        );
    }
}

// ---------------------------------------------------------------------------
// 5. Step 6: no light point left, formula (1).

#[test]
fn points_left_without_light_points_fall_back_to_formula_1() {
    let scene = ball_scene(one_light(), 32, 3.5);
    let accel = SceneAccel::build(&scene);
    // A coarse region over the middle of the plane: h = 1, kI = 0.5, so
    // r = 0.5. Its lattice sits at min + (j + 1/2) h: with min.y = -0.6 the
    // layers are y = -0.1 (below the plane: dropped by step 2) and y = 0.9
    // (farther than r from every plane point). Every plane point in it is
    // left with m = 0.
    let region = MeshRegion {
        name: "coarse".into(),
        bounds: Aabb::new(Vec3::new(-3.0, -0.6, -3.0), Vec3::new(3.0, 1.0, 3.0)),
        step: Some(1.0),
        k: Some(0.5),
        penumbra: None,
    };
    let ms = LightMeshSettings {
        regions: vec![region],
        ..mesh_settings(0.05, 4.0)
    };
    let mesh = mesh_for(&scene, &ms);
    let plain = mesh_for(&scene, &mesh_settings(0.05, 4.0));
    let (rrta, _, _) = render_method(&scene, &accel, Method::Rrta, None);
    let (lmm, _, stats) = render_method(&scene, &accel, Method::Lmm, Some(&mesh));
    let (soft, _, _) = render_method(&scene, &accel, Method::Lmm, Some(&plain));

    let (mut in_region, mut lit, mut dark, mut soft_differs) = (0, 0, 0, 0);
    for (px, hit) in primary_hits(&scene, &accel).iter().enumerate() {
        let Some((hit, sp)) = hit else { continue };
        let level = mesh.level_at(sp.p).unwrap();
        if level.name != "coarse" {
            continue;
        }
        assert_eq!(hit.instance, PLANE, "only plane points lie in the region");
        in_region += 1;
        let (a, b) = (rrta.pixels[px], lmm.pixels[px]);
        assert_eq!(
            bits(a),
            bits(b),
            "pixel {px} at {}: RRTA {a}, LMM {b}",
            sp.p
        );
        if a == Vec3::ZERO {
            dark += 1;
        } else {
            lit += 1;
        }
        if soft.pixels[px] != a {
            soft_differs += 1;
        }
    }
    assert_eq!(stats.fallback, in_region, "{stats:?}");
    assert_eq!(stats.outside, 0);
    // The region holds the sharp shadow edge (the test is not vacuous): the
    // plain mesh softens pixels there that the fallback leaves sharp.
    assert!(
        in_region > 300 && lit > 50 && dark > 50,
        "{in_region} {lit} {dark}"
    );
    assert!(soft_differs > 10, "{soft_differs}");

    // Point by point: a light point lies within r, but below the plane.
    let tracer = Whitted::with_method(&scene, &accel, Method::Lmm, Some(&mesh));
    for target in [Vec3::new(0.5, 0.0, 1.5), Vec3::new(-1.4, 0.0, 0.6)] {
        let sp = plane_point(&tracer, target);
        let mut w = Worker::default();
        let u = tracer.direct_lmm(&mesh, &sp, &mut w);
        assert_eq!(
            (w.lmm.step1, w.lmm.step2, w.lmm.used, w.lmm.fallback),
            (1, 0, 0, 1),
            "{target}: {:?}",
            w.lmm
        );
        assert_eq!(u, tracer.direct(&sp, &mut RayCounts::default()));
        assert_eq!(w.counts.shadow, 1, "formula (1): one shadow segment");
    }
}

/// Distance from `c` to the segment `a b`.
fn segment_distance(c: Vec3, a: Vec3, b: Vec3) -> f32 {
    let ab = b - a;
    let t = ((c - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
    (a + ab * t - c).length()
}
