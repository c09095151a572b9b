//! GPU masks against the CPU's (`LightMesh::evaluate`, shadow rays) on the
//! reference scenes. The GPU fills whole bricks, so it computes more light
//! points than the CPU's LMM1 looks up (those under the ground or inside
//! objects too, which no shading point uses): on the points the CPU computed
//! for the same image the masks agree at least 99% of the time (98% on `many`
//! at 1024-texel faces); over every
//! filled point the agreement is reported; and everywhere, every bit that
//! differs is one a depth map cannot resolve: the scene's depth, traced from
//! the light through the texel the GPU read and its eight neighbours,
//! straddles the point's distance within the bias.

use crate::common;

use common::*;
use lightmesh_core::accel::{Accelerator, surface_at};
use lightmesh_core::prelude::*;
use lightmesh_gpu::GpuSettings;
use lightmesh_gpu::mirror::{cube_texel, cube_texel_size, depth_bias, texel_direction};

/// The depth (plus the bias the GPU adds) that the map of the light at `l`
/// holds through the centre of texel `(x, y)` of face `f`, and the bare
/// depth; infinite where the ray leaves the scene.
fn traced<A: Accelerator>(scene: &Scene, accel: &A, l: Vec3, dir: Vec3, res: u32) -> (f32, f32) {
    let ray = Ray::new(l, dir);
    match accel.intersect(&ray, f32::INFINITY) {
        Some(hit) => {
            let s = surface_at(scene, &accel.placement(hit.instance), &hit, &ray);
            let bias = depth_bias(cube_texel_size(hit.t, res), s.n_geom.dot(dir));
            (hit.t, hit.t + bias)
        }
        None => (f32::INFINITY, f32::INFINITY),
    }
}

/// Whether a disagreement about light point `x` and the point light at `l`
/// is within a texel of a surface: over the texel `x` falls in and its
/// neighbours on the same face (and the exact direction), some ray meets the
/// scene before `x` and some (with the bias) does not.
fn within_a_texel<A: Accelerator>(scene: &Scene, accel: &A, l: Vec3, x: Vec3, res: u32) -> bool {
    let d = (x - l).length();
    let (tx, ty, f) = cube_texel(x - l, res);
    let mut dirs = vec![(x - l) / d];
    for dy in -1i32..=1 {
        for dx in -1i32..=1 {
            let (u, v) = (tx as i32 + dx, ty as i32 + dy);
            if (0..res as i32).contains(&u) && (0..res as i32).contains(&v) {
                dirs.push(texel_direction(u as u32, v as u32, f, res));
            }
        }
    }
    let slack = d * 1e-5;
    let (mut nearer, mut farther) = (false, false);
    for dir in dirs {
        let (t, biased) = traced(scene, accel, l, dir, res);
        nearer |= t <= d + slack;
        farther |= biased >= d - slack;
    }
    nearer && farther
}

/// What [`compare`] measured over the light points the CPU computed.
struct Agreement {
    points: usize,
    agree: usize,
    bits: usize,
    bits_agree: usize,
}

/// Renders `scene` at 96x72, compares every filled light point's mask with
/// the CPU's (no bit may differ away from a surface), and returns the
/// agreement over the points the CPU's LMM1 computed.
fn compare(name: &str, scene: &Scene, res: u32) -> Option<Agreement> {
    let scene = sized(scene, 96, 72);
    let settings = GpuSettings {
        cube_resolution: res,
        ..small()
    };
    let mut gpu = renderer(&scene, settings)?;
    let (_, timings) = gpu.render(&scene).unwrap();
    let points = gpu.mesh_masks().unwrap();
    assert!(points.len() as u64 <= timings.stats.light_points);
    assert_eq!(timings.stats.overflow, 0);
    let accel = SceneAccel::build(&scene);
    let mesh = LightMesh::paper_for_scene(&scene).unwrap();
    let levels = mesh.levels();

    // Every light point the CPU's LMM1 looks up at this resolution lies in
    // a brick the GPU filled.
    let settings = RenderSettings::new(Method::Lmm1, 1);
    let options = RenderOptions::with_mesh(Some(&mesh));
    render_with(&scene, &accel, &settings, options).unwrap();
    let filled: std::collections::HashSet<(usize, [u32; 3])> =
        points.iter().map(|p| (p.level, p.cell)).collect();
    let used = mesh.computed_points();
    let missing = used
        .iter()
        .filter(|(l, c, _)| !filled.contains(&(*l, *c)))
        .count();
    assert!(
        missing * 1000 <= used.len(),
        "{name}: {missing} of the {} light points the CPU used were not filled",
        used.len()
    );

    let used: std::collections::HashSet<(usize, [u32; 3])> =
        used.iter().map(|(l, c, _)| (*l, *c)).collect();
    let (mut agree, mut unexplained) = (0, Vec::new());
    let (mut used_points, mut used_agree) = (0, 0);
    let (mut differing_bits, mut used_differing_bits) = (0, 0);
    for p in &points {
        let x = levels[p.level].point(p.cell);
        let want = mesh.evaluate(x, &accel);
        let mut same = true;
        for (i, light) in scene.lights.iter().enumerate() {
            let cpu = want[i / 64] >> (i % 64) & 1 == 1;
            let gpu_bit = p.mask[i / 32] >> (i % 32) & 1 == 1;
            if cpu != gpu_bit {
                same = false;
                differing_bits += 1;
                used_differing_bits += used.contains(&(p.level, p.cell)) as usize;
                if !within_a_texel(&scene, &accel, light.position, x, res) {
                    unexplained.push((p.cell, i, cpu, gpu_bit));
                }
            }
        }
        agree += same as usize;
        if used.contains(&(p.level, p.cell)) {
            used_points += 1;
            used_agree += same as usize;
        }
    }
    eprintln!(
        "{name} at {res}: {} light points filled, {agree} agree ({:.3}%), {differing_bits} bits \
         differ, {} not within a texel; of the {} the CPU computed, {missing} not filled, \
         {used_agree} of {used_points} agree ({:.3}%), {used_differing_bits} of their bits differ",
        points.len(),
        100.0 * agree as f64 / points.len() as f64,
        unexplained.len(),
        used.len(),
        100.0 * used_agree as f64 / used_points as f64,
    );
    assert!(
        unexplained.is_empty(),
        "{name}: bits that differ away from every surface (cell, light, cpu, gpu): {:?}",
        &unexplained[..unexplained.len().min(20)]
    );
    let bits = used_points * scene.lights.len();
    Some(Agreement {
        points: used_points,
        agree: used_agree,
        bits,
        bits_agree: bits - used_differing_bits,
    })
}

/// At least `share` of the masks of the points the CPU computed agree.
fn assert_agree(name: &str, res: u32, share: f64) {
    if let Some(a) = compare(name, &without_mirrors(name), res) {
        assert!(
            a.points > 1000,
            "{name}: only {} light points compared",
            a.points
        );
        assert!(
            a.agree as f64 >= share * a.points as f64,
            "{name}: {} of {} masks agree",
            a.agree,
            a.points
        );
    }
}

/// More than 32 lights (three mask words): every bit agrees but within a
/// texel of a surface, and 99.9% of the bits agree with 512-texel faces
/// (whole masks of 70 bits agree on 94.6% of the points there).
#[test]
fn seventy_light_masks_agree_with_the_cpu_bit_by_bit() {
    let mut scene = without_mirrors("many");
    scene.lights = (0..70)
        .map(|k| {
            let a = std::f32::consts::TAU * k as f32 / 70.0;
            let (r, y) = if k % 2 == 0 { (6.0, 5.0) } else { (4.0, 6.5) };
            Light::point(Vec3::new(r * a.cos(), y, r * a.sin()), Vec3::ONE, 3.0)
        })
        .collect();
    if let Some(a) = compare("70 lights", &scene, 512) {
        assert!(
            a.bits_agree as f64 >= 0.999 * a.bits as f64,
            "{} of {} bits agree",
            a.bits_agree,
            a.bits
        );
    }
}

#[test]
fn base_masks_agree_with_the_cpu() {
    assert_agree("base", 512, 0.99);
}

/// `many`'s masks agree on 98.4 % of the points at 1024-texel faces and on
/// 99.3 % at 2048 (every differing bit within a texel at both); 2048 took
/// 107 s of CI on lavapipe, 1024 takes 27.
#[test]
fn many_masks_agree_with_the_cpu() {
    assert_agree("many", 1024, 0.98);
}

#[test]
fn leaves_masks_agree_with_the_cpu() {
    assert_agree("leaves", 1024, 0.99);
}
