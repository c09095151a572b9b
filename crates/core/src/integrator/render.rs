//! The render loop: every pixel of an image (or of a region of it), its
//! camera samples in a stratified grid, in bands of tiles over the worker
//! threads; the same pixels for any thread count.

use std::sync::atomic::{AtomicUsize, Ordering};

use glam::Vec3;
use rayon::prelude::*;

use super::{LmmStats, RayCounts, RenderSettings, TILE, Whitted, Worker};
use crate::accel::Accelerator;
use crate::error::ValidationError;
use crate::film::Film;
use crate::lightmesh::LightMesh;
use crate::scene::{Scene, validate_resolution};

/// Seed of camera sample `k` of pixel `(i, j)`: a function of these alone.
fn sample_seed(i: u32, j: u32, k: u32) -> u64 {
    let mut r = crate::rng::SplitMix64::new(((j as u64) << 40) ^ ((i as u64) << 16) ^ k as u64);
    r.next_u64()
}

/// What a render returns: the image and what it cost.
#[derive(Clone, Debug)]
pub struct RenderOutput {
    /// Linear radiance per pixel (W/(sr m²) per RGB channel), with the
    /// share of camera samples that hit geometry in [`Film::alpha`], and
    /// albedo, normal and depth in [`Film::aovs`] when
    /// [`RenderOptions::aovs`] asked for them. Of the size of the region
    /// rendered (the whole image unless [`RenderOptions::region`]).
    pub film: Film,
    /// Rays traced, by kind, summed over all pixels; [`RayCounts::mask`] is
    /// the segments the light mesh traced to fill masks during this render.
    pub rays: RayCounts,
    /// The light mesh's work during this render (all zero for RRTA): light
    /// points by how they were shaded, CPU time per LMM step, and
    /// [`LmmStats::mesh`], the mesh's counters after it.
    pub lmm: LmmStats,
}

/// What a render may do beyond its [`RenderSettings`]; every field is
/// optional and [`Default`] asks for nothing, so
/// `RenderOptions { mesh: Some(&mesh), ..Default::default() }` names only
/// what it changes. None of them changes a pixel's value.
#[derive(Clone, Copy, Default)]
pub struct RenderOptions<'a> {
    /// The light mesh LMM and LMM1 read and fill lazily (required for them,
    /// and over the scene's lights; ignored by RRTA). A mesh can be reused
    /// by later renders while geometry and lights stay put, so that masks
    /// already traced are not traced again.
    pub mesh: Option<&'a LightMesh>,
    /// Bumped by the number of rows finished, once per band of rows, for a
    /// progress bar polled from another thread; it ends at the region's
    /// height. `None` costs nothing.
    pub progress: Option<&'a AtomicUsize>,
    /// The pixels to render, into a film of the region's size; `None` is the
    /// whole image. Each pixel is the same as in the whole image (its camera
    /// rays, samples and seeds are those of its place in the whole image).
    pub region: Option<Region>,
    /// Also fill the film's [`Aovs`](crate::film::Aovs): the first hit's
    /// albedo and normal averaged over the pixel's samples, and the nearest
    /// depth.
    pub aovs: bool,
}

impl<'a> RenderOptions<'a> {
    /// The defaults with `mesh`: what most LMM and LMM1 renders pass.
    pub fn with_mesh(mesh: Option<&'a LightMesh>) -> Self {
        Self {
            mesh,
            ..Default::default()
        }
    }
}

/// Renders `scene` with `settings.method`, building a fresh light mesh
/// ([`LightMesh::for_scene`]) for LMM and LMM1: the simplest entry point.
/// [`render_with`] reuses a mesh, reports progress or renders a region.
pub fn render<A: Accelerator>(
    scene: &Scene,
    accel: &A,
    settings: &RenderSettings,
) -> Result<RenderOutput, ValidationError> {
    let mesh = if settings.method.uses_mesh() {
        Some(LightMesh::for_scene(scene)?)
    } else {
        None
    };
    let options = RenderOptions::with_mesh(mesh.as_ref());
    render_with(scene, accel, settings, options)
}

/// A rectangle of an image's pixels: columns `x0..x1`, rows `y0..y1`, in
/// pixels from the top left corner of the whole image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Region {
    /// The first column (inclusive).
    pub x0: u32,
    /// The first row (inclusive).
    pub y0: u32,
    /// The column after the last (exclusive).
    pub x1: u32,
    /// The row after the last (exclusive).
    pub y1: u32,
}

/// Renders `scene` with `settings.method` and `options` (see
/// [`RenderOptions`]; LMM and LMM1 need its `mesh`, or it is an error).
/// Rows are shaded in parallel on the current rayon pool; every pixel
/// depends only on its own rays and on masks that are a function of their
/// light point alone, so the image is the same for any thread count and
/// with or without a reused mesh.
pub fn render_with<A: Accelerator>(
    scene: &Scene,
    accel: &A,
    settings: &RenderSettings,
    options: RenderOptions<'_>,
) -> Result<RenderOutput, ValidationError> {
    let RenderOptions {
        mesh,
        progress,
        region,
        aovs,
    } = options;
    let (width, height) = (scene.camera.width, scene.camera.height);
    validate_resolution(width, height)?;
    let region = region.unwrap_or(Region {
        x0: 0,
        y0: 0,
        x1: width,
        y1: height,
    });
    settings.validate()?;
    let Region {
        x0: rx,
        y0: ry,
        x1,
        y1,
    } = region;
    if !(rx < x1 && ry < y1 && x1 <= width && y1 <= height) {
        return Err(ValidationError {
            path: "crop".into(),
            message: format!(
                "{rx},{ry},{x1},{y1} is not a non-empty region of the {}x{} image",
                width, height
            ),
        });
    }
    if settings.method.uses_mesh() && mesh.is_none_or(|m| m.lights() != scene.lights.len()) {
        return Err(ValidationError {
            path: "light_mesh".into(),
            message: format!(
                "{} needs a light mesh over the scene's {} lights",
                settings.method,
                scene.lights.len()
            ),
        });
    }
    let before = mesh.map(|m| m.counters()).unwrap_or_default();
    let n = settings.spp_side()?;
    let camera = &scene.camera;
    let frame = camera.frame();
    let mut tracer = Whitted::with_method(scene, accel, settings.method, mesh);
    // The spacing of camera samples at unit distance, for the adaptive
    // mesh's choice of lattice by footprint.
    tracer.sample_angle = 2.0 * (camera.hfov_deg.to_radians() * 0.5).tan() / (width * n) as f32;
    let mut film = Film::new(x1 - rx, y1 - ry);
    let inv_n = 1.0 / n as f32;
    let weight = 1.0 / (n * n) as f32;
    let width = (x1 - rx) as usize;
    let mut alpha = vec![0.0f32; film.pixels.len()];
    // Albedo, normal, depth per pixel (empty unless asked for).
    let aov_len = if aovs { film.pixels.len() } else { 0 };
    let mut aov = vec![(Vec3::ZERO, Vec3::ZERO, f32::INFINITY); aov_len];
    let aov_chunk = if aovs { width * TILE } else { 1 };
    let mut aov_bands: Vec<&mut [(Vec3, Vec3, f32)]> = if aovs {
        aov.chunks_mut(aov_chunk).collect()
    } else {
        Vec::new()
    };
    aov_bands.resize_with(film.pixels.len().div_ceil(width * TILE), Default::default);
    let total = film
        .pixels
        .par_chunks_mut(width * TILE)
        .zip(alpha.par_chunks_mut(width * TILE))
        .zip(aov_bands.into_par_iter())
        .enumerate()
        .map(|(band, ((rows, alpha_rows), aov_rows))| {
            // A band of TILE rows, in tiles of TILE x TILE pixels, each row
            // by row: neighbouring pixels, and the row above, are still in
            // the worker's neighbourhoods and shadow hints.
            let mut w = Worker::default();
            let height = rows.len() / width;
            for x0 in (0..width).step_by(TILE) {
                for y in 0..height {
                    let j = ry + (band * TILE + y) as u32;
                    for k in x0..(x0 + TILE).min(width) {
                        let i = rx as usize + k;
                        let mut sum = Vec3::ZERO;
                        let mut hits = 0u32;
                        let mut first = (Vec3::ZERO, Vec3::ZERO, f32::INFINITY);
                        for sy in 0..n {
                            for sx in 0..n {
                                let a = (sx as f32 + 0.5) * inv_n;
                                let b = (sy as f32 + 0.5) * inv_n;
                                let ray = frame.ray(i as u32, j, a, b);
                                w.seed = sample_seed(i as u32, j, sy * n + sx);
                                w.stratum = [sx, sy, n];
                                w.counts.camera += 1;
                                sum += tracer.radiance_in(&ray, 0, &mut w);
                                hits += w.primary_hit as u32;
                                if aovs {
                                    first.0 += w.primary.0;
                                    first.1 += w.primary.1;
                                    first.2 = first.2.min(w.primary.2);
                                }
                            }
                        }
                        rows[y * width + k] = sum * weight;
                        alpha_rows[y * width + k] = hits as f32 * weight;
                        if let Some(a) = aov_rows.get_mut(y * width + k) {
                            *a = (first.0 * weight, first.1 * weight, first.2);
                        }
                    }
                }
            }
            if let Some(rows_done) = progress {
                rows_done.fetch_add(height, Ordering::Relaxed);
            }
            w
        })
        .reduce(Worker::default, |mut a, b| {
            a.absorb(&b);
            a
        });
    film.alpha = Some(alpha);
    if aovs {
        film.aovs = Some(crate::film::Aovs {
            albedo: aov.iter().map(|a| a.0).collect(),
            normal: aov.iter().map(|a| a.1).collect(),
            depth: aov.iter().map(|a| a.2).collect(),
        });
    }
    let mut counts = total.counts;
    let mut lmm = total.lmm;
    lmm.time = total.times();
    if let Some(mesh) = mesh {
        let after = mesh.counters();
        counts.mask = after.segments - before.segments;
        lmm.mesh = after;
    }
    Ok(RenderOutput {
        film,
        rays: counts,
        lmm,
    })
}
