//! RRTA: Whitted's backward recursive ray tracer with point lights and sharp
//! shadows, formula (1) of the paper, with the exact shading model of
//! `shared/scenes/README.md`.

use std::f32::consts::PI;
use std::sync::atomic::{AtomicUsize, Ordering};

use glam::Vec3;
use rayon::prelude::*;

use crate::accel::{Accelerator, Hit, surface_at};
use crate::film::Film;
use crate::geometry::{Ray, spawn_ray, spawn_segment};
use crate::scene::{Material, PointLight, Scene, ValidationError, validate_resolution};

/// Settings of one render; they travel as a value, never as globals.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    /// Samples per pixel: a perfect square `n * n` (stratified `n x n` grid of
    /// sub-pixel positions); 1 = the pixel centre.
    pub spp: u32,
}

impl RenderSettings {
    /// The scene camera's resolution, one sample per pixel.
    pub fn for_scene(scene: &Scene) -> Self {
        Self {
            width: scene.camera.width,
            height: scene.camera.height,
            spp: 1,
        }
    }

    /// Side `n` of the `n x n` sample grid.
    pub fn spp_side(&self) -> Result<u32, ValidationError> {
        let n = (self.spp as f64).sqrt().round() as u32;
        if self.spp == 0 || n > 64 || n * n != self.spp {
            return Err(ValidationError {
                path: "spp".into(),
                message: format!(
                    "{} is not a square number of samples in 1..=4096 (1, 4, 9, 16, ...)",
                    self.spp
                ),
            });
        }
        Ok(n)
    }

    pub fn validate(&self) -> Result<(), ValidationError> {
        validate_resolution(self.width, self.height)?;
        self.spp_side().map(|_| ())
    }
}

/// Ray counts of a render, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounts {
    pub camera: u64,
    pub shadow: u64,
    pub reflection: u64,
    /// Surface points shaded (camera and reflection rays that hit something).
    pub shading_points: u64,
}

impl RayCounts {
    pub fn total(&self) -> u64 {
        self.camera + self.shadow + self.reflection
    }
}

impl std::ops::Add for RayCounts {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            camera: self.camera + o.camera,
            shadow: self.shadow + o.shadow,
            reflection: self.reflection + o.reflection,
            shading_points: self.shading_points + o.shading_points,
        }
    }
}

/// Radiance `Li = I c / (pi d^2)` that point light `light` sends to a point at
/// squared distance `d2`.
#[inline]
pub fn light_radiance(light: &PointLight, d2: f32) -> Vec3 {
    // Capped at f32::MAX: an overflow to infinity would meet a zero channel of
    // the colour or reflectance and give NaN; the cap gives a bright pixel.
    light.color * (light.intensity / (PI * d2)).min(f32::MAX)
}

/// `Q(i, P)` of the paper without `Li`: the Lambert and unnormalised Phong terms,
/// `albedo max(0, N.w) + ks max(0, w.Rv)^n`.
#[inline]
pub fn reflectance(m: &Material, n: Vec3, w: Vec3, rv: Vec3) -> Vec3 {
    let mut f = m.albedo * n.dot(w).max(0.0);
    if m.ks > 0.0 {
        let c = w.dot(rv);
        if c > 0.0 {
            f += Vec3::splat(m.ks * c.powf(m.n));
        }
    }
    f
}

/// A shading point: where a ray hit, with normals facing the ray.
#[derive(Clone, Copy, Debug)]
pub struct ShadingPoint {
    pub p: Vec3,
    /// Geometric normal, flipped to face the incoming ray (two-sided surfaces).
    pub n_geom: Vec3,
    /// Shading normal, on the same side as `n_geom`.
    pub n: Vec3,
    /// Mirror direction of the view vector, `Rv = 2 (N.V) N - V`.
    pub rv: Vec3,
    pub material: u32,
    /// See [`crate::accel::Surface::offset_scale`].
    pub offset_scale: f32,
}

impl ShadingPoint {
    /// A ray leaving this point towards `dir` (the one offset policy of
    /// [`crate::geometry::offset_ray_origin`]).
    pub fn spawn_ray(&self, dir: Vec3) -> Ray {
        spawn_ray(self.p, self.n_geom, dir, self.offset_scale)
    }

    /// A shadow segment from this point to `target`, and its `t_max`.
    pub fn spawn_segment(&self, target: Vec3) -> (Ray, f32) {
        spawn_segment(self.p, self.n_geom, target, self.offset_scale)
    }
}

/// The Whitted tracer over any accelerator.
pub struct Whitted<'a, A: Accelerator> {
    pub scene: &'a Scene,
    pub accel: &'a A,
}

impl<'a, A: Accelerator> Whitted<'a, A> {
    pub fn new(scene: &'a Scene, accel: &'a A) -> Self {
        Self { scene, accel }
    }

    /// The shading point of `hit` for `ray`.
    pub fn shading_point(&self, ray: &Ray, hit: &Hit) -> ShadingPoint {
        let s = surface_at(self.scene, &self.accel.placement(hit.instance), hit, ray);
        let v = -ray.d;
        let (n_geom, n) = if s.n_geom.dot(v) < 0.0 {
            (-s.n_geom, -s.n_shading)
        } else {
            (s.n_geom, s.n_shading)
        };
        ShadingPoint {
            p: s.p,
            n_geom,
            n,
            rv: n * (2.0 * n.dot(v)) - v,
            material: self.scene.objects[hit.instance as usize].material,
            offset_scale: s.offset_scale,
        }
    }

    /// Formula (1) of the paper: `U_RT(P) = sum_i V(i, P) Q(i, P)`, one shadow
    /// segment per light whose `Q` is not zero. A light behind the surface's
    /// geometric plane is hidden by the surface itself.
    pub fn direct(&self, sp: &ShadingPoint, counts: &mut RayCounts) -> Vec3 {
        let m = &self.scene.materials[sp.material as usize];
        let mut sum = Vec3::ZERO;
        for light in &self.scene.lights {
            let to_light = light.position - sp.p;
            let d2 = to_light.length_squared();
            if d2 == 0.0 {
                continue;
            }
            let w = to_light / d2.sqrt();
            if sp.n_geom.dot(w) <= 0.0 {
                continue;
            }
            let q = reflectance(m, sp.n, w, sp.rv) * light_radiance(light, d2);
            if q == Vec3::ZERO {
                continue;
            }
            counts.shadow += 1;
            let (seg, t_max) = sp.spawn_segment(light.position);
            if !self.accel.occluded(&seg, t_max) {
                sum += q;
            }
        }
        sum
    }

    /// Radiance along `ray` at recursion level `depth` (0 = camera ray).
    pub fn radiance(&self, ray: &Ray, depth: u32, counts: &mut RayCounts) -> Vec3 {
        let Some(hit) = self.accel.intersect(ray, f32::INFINITY) else {
            return self.scene.background;
        };
        counts.shading_points += 1;
        let sp = self.shading_point(ray, &hit);
        let mut l = self.direct(&sp, counts);
        let kr = self.scene.materials[sp.material as usize].kr;
        if kr > 0.0 && depth + 1 < self.scene.max_depth {
            counts.reflection += 1;
            let reflected = sp.spawn_ray(sp.rv);
            l += self.radiance(&reflected, depth + 1, counts) * kr;
        }
        l
    }
}

/// Renders `scene` with RRTA. Rows are shaded in parallel on the current rayon
/// pool; every pixel depends only on its own rays, so the image is the same for
/// any thread count. `rows_done` is bumped once per finished row (for progress).
pub fn render<A: Accelerator>(
    scene: &Scene,
    accel: &A,
    settings: &RenderSettings,
    rows_done: &AtomicUsize,
) -> Result<(Film, RayCounts), ValidationError> {
    settings.validate()?;
    let n = settings.spp_side()?;
    let mut camera = scene.camera.clone();
    camera.width = settings.width;
    camera.height = settings.height;
    let frame = camera.frame();
    let tracer = Whitted::new(scene, accel);
    let mut film = Film::new(settings.width, settings.height);
    let inv_n = 1.0 / n as f32;
    let weight = 1.0 / (n * n) as f32;
    let counts = film
        .pixels
        .par_chunks_mut(settings.width as usize)
        .enumerate()
        .map(|(j, row)| {
            let mut counts = RayCounts::default();
            for (i, px) in row.iter_mut().enumerate() {
                let mut sum = Vec3::ZERO;
                for sy in 0..n {
                    for sx in 0..n {
                        let a = (sx as f32 + 0.5) * inv_n;
                        let b = (sy as f32 + 0.5) * inv_n;
                        let ray = frame.ray(i as u32, j as u32, a, b);
                        counts.camera += 1;
                        sum += tracer.radiance(&ray, 0, &mut counts);
                    }
                }
                *px = sum * weight;
            }
            rows_done.fetch_add(1, Ordering::Relaxed);
            counts
        })
        .reduce(RayCounts::default, |a, b| a + b);
    Ok((film, counts))
}
