//! The integrators: Whitted's backward recursive ray tracer with the exact
//! shading model of `assets/reference/scenes/README.md`, and three ways to get its direct
//! light ([`Method`]): RRTA's sharp shadows (formula 1), and the light mesh
//! method LMM (steps 1-6, formula 2) with its preview variant LMM1 (no step 3).
//! Every shading point, primary or reached by a mirror, uses the chosen method.

use std::f32::consts::PI;
use std::time::Instant;

use glam::Vec3;

use crate::accel::{Accelerator, Hit, ShadowHint, surface_at};
use crate::geometry::{Ray, spawn_ray, spawn_segment};
use crate::lightmesh::{Candidate, Finger, LightMesh, MeshCounters, Neighbourhood};
use crate::scene::{Light, LightKind, Material, Scene, ValidationError, validate_resolution};
use crate::simd::Lanes;

mod adaptive;
mod render;
pub use adaptive::AdaptiveStats;
pub use render::{Region, render, render_region, render_with};

/// How direct light is computed at a shading point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Method {
    /// Formula (1): one shadow segment per light; sharp shadows.
    #[default]
    Rrta,
    /// The light mesh method, steps 1-6 and formula (2): soft shadows.
    Lmm,
    /// LMM without step 3 (no segments from the shading point to light
    /// points): a cheaper preview that can leak light through thin walls.
    Lmm1,
    /// Ground truth for soft shadows: each point light becomes a sphere of
    /// its radius ([`Scene::light_radius`]) and direct light is the integral of
    /// `assets/reference/scenes/README.md` ("Soft-shadow ground truth"), estimated with
    /// `samples` stratified directions per light and shading point.
    Reference { samples: u32 },
}

/// Default samples per light and shading point of [`Method::Reference`].
pub const DEFAULT_LIGHT_SAMPLES: u32 = 64;

impl Method {
    pub const ALL: [Method; 3] = [Method::Rrta, Method::Lmm, Method::Lmm1];

    pub fn name(self) -> &'static str {
        match self {
            Method::Rrta => "rrta",
            Method::Lmm => "lmm",
            Method::Lmm1 => "lmm1",
            Method::Reference { .. } => "reference",
        }
    }

    pub fn uses_mesh(self) -> bool {
        matches!(self, Method::Lmm | Method::Lmm1)
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "reference" {
            return Ok(Method::Reference {
                samples: DEFAULT_LIGHT_SAMPLES,
            });
        }
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("unknown method '{s}' (rrta, lmm, lmm1 or reference)"))
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Settings of one render; they travel as a value, never as globals.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    /// Samples per pixel: a perfect square `n * n` (stratified `n x n` grid of
    /// sub-pixel positions); 1 = the pixel centre.
    pub spp: u32,
    pub method: Method,
}

impl RenderSettings {
    /// The scene camera's resolution, one sample per pixel.
    pub fn for_scene(scene: &Scene) -> Self {
        Self {
            width: scene.camera.width,
            height: scene.camera.height,
            spp: 1,
            method: Method::Rrta,
        }
    }

    /// Side `n` of the `n x n` sample grid.
    pub fn spp_side(&self) -> Result<u32, ValidationError> {
        square_side(self.spp, "spp")
    }

    pub fn validate(&self) -> Result<(), ValidationError> {
        validate_resolution(self.width, self.height)?;
        if let Method::Reference { samples } = self.method {
            if !(1..=MAX_LIGHT_SAMPLES).contains(&samples) {
                return Err(ValidationError {
                    path: "light-samples".into(),
                    message: format!("{samples} samples is not in 1..={MAX_LIGHT_SAMPLES}"),
                });
            }
        }
        self.spp_side().map(|_| ())
    }
}

/// Most samples per light and shading point of [`Method::Reference`].
pub const MAX_LIGHT_SAMPLES: u32 = 4096;

/// The stratified grid `(columns, rows)` of `count` samples: `s x s` for a
/// square `count`, else the divisor pair closest to it (2 = 2 x 1, 8 = 4 x
/// 2, 12 = 4 x 3), the longer side on the cone's radial axis.
pub fn sample_grid(count: u32) -> (u32, u32) {
    let count = count.max(1);
    let rows = (1..=(count as f64).sqrt() as u32)
        .rev()
        .find(|d| count % d == 0)
        .unwrap_or(1);
    (count / rows, rows)
}

/// `n` for a count of `n x n` stratified samples, `n` in 1..=64.
fn square_side(count: u32, path: &str) -> Result<u32, ValidationError> {
    let n = (count as f64).sqrt().round() as u32;
    if count == 0 || n > 64 || n * n != count {
        return Err(ValidationError {
            path: path.into(),
            message: format!(
                "{count} is not a square number of samples in 1..=4096 (1, 4, 9, 16, ...)"
            ),
        });
    }
    Ok(n)
}

/// Ray counts of a render, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounts {
    pub camera: u64,
    /// Shadow segments from shading points to lights (formula 1: every RRTA
    /// point, and LMM's fallback points).
    pub shadow: u64,
    pub reflection: u64,
    /// Surface points shaded (camera and reflection rays that hit something).
    pub shading_points: u64,
    /// Shadow segments from light points to lights (mask evaluation).
    pub mask: u64,
    /// LMM's step-3 segments from shading points to light points.
    pub visibility: u64,
}

impl RayCounts {
    pub fn total(&self) -> u64 {
        self.camera + self.shadow + self.reflection + self.mask + self.visibility
    }

    /// Shadow segments of every kind that end at a light.
    pub fn to_lights(&self) -> u64 {
        self.shadow + self.mask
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
            mask: self.mask + o.mask,
            visibility: self.visibility + o.visibility,
        }
    }
}

/// The vector from `p` towards `light` (not normalised): to the light's
/// position, or against a directional light's direction. Written as
/// `position - p * pw` with `pw` 1 or 0 so that [`light_terms`] computes the
/// same bits without a branch.
#[inline]
fn to_light(light: &Light, p: Vec3) -> Vec3 {
    let (l, pw) = light_origin(light);
    l - p * pw
}

#[inline]
fn light_origin(light: &Light) -> (Vec3, f32) {
    match light.kind {
        LightKind::Directional { direction } => (-direction, 0.0),
        _ => (light.position, 1.0),
    }
}

/// `1 / range^2`, 0 for an unlimited light.
#[inline]
fn inv_range2(light: &Light) -> f32 {
    light.range.map_or(0.0, |r| 1.0 / (r * r))
}

/// Spot cone and range window of `light` for the unit direction `w` towards
/// it at squared distance `d2` (1 for point and directional lights without a
/// range, exactly).
// `max` then `min`, not `clamp`: NaN (a direction of an overflowing
// distance) gives 0 rather than NaN, the same in `light_terms`.
#[allow(clippy::manual_clamp)]
#[inline]
fn falloff(light: &Light, w: Vec3, d2: f32) -> f32 {
    let (scale, offset) = light.cone();
    let sd = light.direction();
    let cd = -(sd.x * w.x + sd.y * w.y + sd.z * w.z);
    let a = (cd * scale + offset).max(0.0).min(1.0);
    let q = d2 * inv_range2(light);
    let window = (1.0 - q * q).max(0.0).min(1.0);
    a * a * window
}

/// Radiance `Li` that `light` sends along the unit direction `-w` (`w`
/// towards the light) to a point at squared distance `d2` (`|w|^2`, about 1,
/// for a directional light): `I c / (pi d^2)` times the spot and range
/// falloff.
#[inline]
pub fn light_radiance(light: &Light, w: Vec3, d2: f32) -> Vec3 {
    // Capped at f32::MAX: an overflow to infinity would meet a zero channel of
    // the colour or reflectance and give NaN; the cap gives a bright pixel.
    light.color * ((light.intensity / (PI * d2)).min(f32::MAX) * falloff(light, w, d2))
}

/// `Q(i, P)` of the paper for `light` at the shading point `sp` with material
/// `m`, zero for a light behind the surface's geometric plane (the surface
/// hides it), and the unit direction to the light. Both formulas use it, so
/// (2) equals (1) bit for bit where all candidates agree.
#[inline]
pub fn light_term(m: &Material, sp: &ShadingPoint, light: &Light) -> Vec3 {
    let to_light = to_light(light, sp.p);
    let d2 = to_light.length_squared();
    if d2 == 0.0 {
        return Vec3::ZERO;
    }
    let w = to_light / d2.sqrt();
    // Written so that NaN (an overflowing distance) also hides the light,
    // as in `light_terms`.
    if sp.n_geom.dot(w) > 0.0 {
        reflectance(m, sp, w) * light_radiance(light, w, d2)
    } else {
        Vec3::ZERO
    }
}

/// The scene's lights as arrays, one per field, for [`light_terms`], each
/// padded with zeros to a whole number of [`LANES`] (the padding's terms are
/// computed, and weighted by 0 in [`weighted_sum`]).
#[derive(Clone, Debug, Default)]
pub struct LightArrays {
    /// [`light_origin`]: position and `pw`.
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    pw: Vec<f32>,
    r: Vec<f32>,
    g: Vec<f32>,
    b: Vec<f32>,
    intensity: Vec<f32>,
    /// Spot direction, cone scale and offset, `1 / range^2`.
    sx: Vec<f32>,
    sy: Vec<f32>,
    sz: Vec<f32>,
    scale: Vec<f32>,
    offset: Vec<f32>,
    ir2: Vec<f32>,
    /// Only point lights without a range: the falloff is 1 and skipped.
    plain: bool,
    /// The number of lights (the arrays are longer).
    n: usize,
}

/// The widest vector [`light_terms`] uses (AVX), to which [`LightArrays`]
/// are padded.
const LANES: usize = 8;

impl LightArrays {
    pub fn new(lights: &[Light]) -> Self {
        let padded = lights.len().div_ceil(LANES) * LANES;
        let f = |g: &dyn Fn(&Light) -> f32| {
            let mut v: Vec<f32> = lights.iter().map(g).collect();
            v.resize(padded, 0.0);
            v
        };
        Self {
            x: f(&|l| light_origin(l).0.x),
            y: f(&|l| light_origin(l).0.y),
            z: f(&|l| light_origin(l).0.z),
            pw: f(&|l| light_origin(l).1),
            r: f(&|l| l.color.x),
            g: f(&|l| l.color.y),
            b: f(&|l| l.color.z),
            intensity: f(&|l| l.intensity),
            sx: f(&|l| l.direction().x),
            sy: f(&|l| l.direction().y),
            sz: f(&|l| l.direction().z),
            scale: f(&|l| l.cone().0),
            offset: f(&|l| l.cone().1),
            ir2: f(&|l| inv_range2(l)),
            plain: lights
                .iter()
                .all(|l| l.kind == LightKind::Point && l.range.is_none()),
            n: lights.len(),
        }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
}

/// `Q(i, P)` of every light, as [`light_terms`] leaves them.
#[derive(Clone, Debug, Default)]
pub struct LightTerms {
    pub r: Vec<f32>,
    pub g: Vec<f32>,
    pub b: Vec<f32>,
}

impl LightTerms {
    #[inline]
    pub fn get(&self, i: usize) -> Vec3 {
        Vec3::new(self.r[i], self.g[i], self.b[i])
    }
}

/// [`light_term`] for every light at once, bit for bit the same values: the
/// same IEEE operations in the same order, [`LANES`] lights at a time with
/// AVX where the CPU has it, else 4 with SSE (or the portable lanes), in one
/// pass (the Phong lobe by squaring every lane for a whole exponent, else
/// `powf` per light).
pub fn light_terms(m: &Material, sp: &ShadingPoint, l: &LightArrays, out: &mut LightTerms) {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::has_avx2() {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { light_terms_avx2(m, sp, l, out) };
    }
    light_terms_portable(m, sp, l, out)
}

/// [`light_terms`] 4 lanes at a time whatever the CPU: the path of CPUs
/// without AVX2. Tests compare the two, which must agree bit for bit.
pub fn light_terms_portable(
    m: &Material,
    sp: &ShadingPoint,
    l: &LightArrays,
    out: &mut LightTerms,
) {
    light_terms_lanes::<crate::simd::F32x4>(m, sp, l, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn light_terms_avx2(m: &Material, sp: &ShadingPoint, l: &LightArrays, out: &mut LightTerms) {
    light_terms_lanes::<crate::simd::F32x8>(m, sp, l, out)
}

#[inline(always)]
fn light_terms_lanes<L: Lanes>(
    m: &Material,
    sp: &ShadingPoint,
    l: &LightArrays,
    out: &mut LightTerms,
) {
    let padded = l.x.len();
    for v in [&mut out.r, &mut out.g, &mut out.b] {
        v.resize(padded, 0.0);
    }
    let terms = Terms::<L>::new(m, sp);
    let mut sink = StoreTerms(out);
    if l.plain {
        terms.each::<false>(l, |_| true, &mut sink)
    } else {
        terms.each::<true>(l, |_| true, &mut sink)
    }
}

/// What [`Terms::each`] does with each block of `Q`: a trait, not a closure,
/// because a closure does not inherit the caller's AVX target feature, and
/// one that LLVM does not inline then runs its lanes through calls.
trait TermSink<L: Lanes> {
    /// `Q` of the lights `j .. j + L::N`.
    fn take(&mut self, j: usize, q: [L; 3]);
}

/// [`light_terms`]'s sink: `Q` stored.
struct StoreTerms<'a>(&'a mut LightTerms);

impl<L: Lanes> TermSink<L> for StoreTerms<'_> {
    #[inline(always)]
    fn take(&mut self, j: usize, q: [L; 3]) {
        q[0].store(&mut self.0.r[j..]);
        q[1].store(&mut self.0.g[j..]);
        q[2].store(&mut self.0.b[j..]);
    }
}

/// [`light_sum`]'s sink: `Q w` added to the partial sums.
struct SumTerms<'a, L: Lanes> {
    acc: PartialSums<L>,
    w: &'a [f32],
}

impl<L: Lanes> TermSink<L> for SumTerms<'_, L> {
    #[inline(always)]
    fn take(&mut self, j: usize, q: [L; 3]) {
        self.acc.add(j, q, L::load(&self.w[j..]));
    }
}

/// `sum_i w_i Q(i, P)`, the sum of formulas (1) and (2) with the weights
/// `w` (1 for a light seen, `c_i / m` for one in the penumbra, 0 else),
/// from the `Q` that [`light_terms`] left in `q`.
///
/// Light `i` goes into partial sum `i % 8`, lights in index order, whatever
/// the lanes; the 8 partial sums are then added in one fixed order
/// ([`add_partial_sums`]). So the dispatched and portable paths, and
/// [`light_sum`] (which computes `Q` on the way), give the same bits for the
/// same weights; a light of weight 0 adds exactly 0 and may be skipped.
pub fn weighted_sum(q: &LightTerms, w: &[f32]) -> Vec3 {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::has_avx2() {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { weighted_sum_avx2(q, w) };
    }
    weighted_sum_lanes::<crate::simd::F32x4>(q, w)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn weighted_sum_avx2(q: &LightTerms, w: &[f32]) -> Vec3 {
    weighted_sum_lanes::<crate::simd::F32x8>(q, w)
}

#[inline(always)]
fn weighted_sum_lanes<L: Lanes>(q: &LightTerms, w: &[f32]) -> Vec3 {
    let mut acc = PartialSums::<L>::new();
    for j in (0..q.r.len().min(w.len())).step_by(L::N) {
        let at = |a: &[f32]| L::load(&a[j..]);
        acc.add(j, [at(&q.r), at(&q.g), at(&q.b)], at(w));
    }
    acc.total()
}

/// [`light_terms`] and [`weighted_sum`] in one pass, skipping the blocks of
/// [`LANES`] lights that `live` rejects (block `b` holds lights `8b ..
/// 8b + 8`; the caller knows their weights are all 0): the bits of
/// `weighted_sum` after `light_terms`.
fn light_sum(
    m: &Material,
    sp: &ShadingPoint,
    l: &LightArrays,
    w: &[f32],
    live: impl Fn(usize) -> bool + Copy,
) -> Vec3 {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::has_avx2() {
        // SAFETY: the CPU supports AVX2, checked just above.
        return unsafe { light_sum_avx2(m, sp, l, w, live) };
    }
    light_sum_lanes::<crate::simd::F32x4>(m, sp, l, w, live)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn light_sum_avx2(
    m: &Material,
    sp: &ShadingPoint,
    l: &LightArrays,
    w: &[f32],
    live: impl Fn(usize) -> bool + Copy,
) -> Vec3 {
    light_sum_lanes::<crate::simd::F32x8>(m, sp, l, w, live)
}

#[inline(always)]
fn light_sum_lanes<L: Lanes>(
    m: &Material,
    sp: &ShadingPoint,
    l: &LightArrays,
    w: &[f32],
    live: impl Fn(usize) -> bool + Copy,
) -> Vec3 {
    let terms = Terms::<L>::new(m, sp);
    let mut sink = SumTerms {
        acc: PartialSums::<L>::new(),
        w,
    };
    if l.plain {
        terms.each::<false>(l, live, &mut sink)
    } else {
        terms.each::<true>(l, live, &mut sink)
    }
    sink.acc.total()
}

/// Formula (1)'s and (2)'s 8 partial sums per channel ([`weighted_sum`]),
/// as `LANES / L::N` vectors.
struct PartialSums<L: Lanes> {
    v: [[L; 2]; 3],
}

impl<L: Lanes> PartialSums<L> {
    #[inline(always)]
    fn new() -> Self {
        Self {
            v: [[L::splat(0.0); 2]; 3],
        }
    }

    /// Adds `q * w` of the lights `j .. j + L::N`; exactly 0 where `w` is 0,
    /// even for a `Q` that overflowed to infinity (a light almost on the
    /// surface), as a light left out adds nothing.
    #[inline(always)]
    fn add(&mut self, j: usize, q: [L; 3], w: L) {
        let half = (j % LANES) / L::N;
        let weighed = w.ne(L::splat(0.0));
        for (v, q) in self.v.iter_mut().zip(q) {
            v[half] = v[half].add(weighed.and(q.mul(w)));
        }
    }

    #[inline(always)]
    fn total(&self) -> Vec3 {
        let channel = |v: &[L; 2]| {
            let mut a = [0.0f32; LANES];
            for (half, x) in v.iter().take(LANES / L::N).enumerate() {
                x.store(&mut a[half * L::N..]);
            }
            add_partial_sums(a)
        };
        Vec3::new(
            channel(&self.v[0]),
            channel(&self.v[1]),
            channel(&self.v[2]),
        )
    }
}

/// The one order in which every path adds the 8 partial sums.
#[inline(always)]
fn add_partial_sums(a: [f32; LANES]) -> f32 {
    ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]))
}

/// [`weighted_sum`] one light at a time, for a few lights: `terms` yields
/// `(i, Q(i, P), w_i)` in increasing `i`, each light added to its partial
/// sum as the lanes add it.
fn weighted_sum_scalar(terms: impl Iterator<Item = (usize, Vec3, f32)>) -> Vec3 {
    let mut acc = [[0.0f32; LANES]; 3];
    for (i, q, w) in terms.filter(|t| t.2 != 0.0) {
        for (a, q) in acc.iter_mut().zip(q.to_array()) {
            a[i % LANES] += q * w;
        }
    }
    Vec3::from_array(acc.map(add_partial_sums))
}

/// What [`light_term`] needs of a material and shading point, splatted
/// into lanes.
struct Terms<L: Lanes> {
    p: [L; 3],
    ng: Vec3,
    nn: Vec3,
    rv: Vec3,
    alb: [L; 3],
    ks: L,
    specular: bool,
    exponent: Option<u32>,
    n: f32,
}

impl<L: Lanes> Terms<L> {
    #[inline(always)]
    fn new(m: &Material, sp: &ShadingPoint) -> Self {
        let v = |x: f32| L::splat(x);
        Self {
            p: [v(sp.p.x), v(sp.p.y), v(sp.p.z)],
            ng: sp.n_geom,
            nn: sp.n,
            rv: sp.rv,
            alb: [v(sp.albedo.x), v(sp.albedo.y), v(sp.albedo.z)],
            ks: v(m.ks),
            specular: m.ks > 0.0,
            exponent: integer_exponent(m.n),
            n: m.n,
        }
    }

    /// Gives `sink` `Q` for each block of `L::N` lights from `j` whose
    /// [`LANES`]-block `live` accepts; `FALLOFF` false skips the spot cone
    /// and range window (all 1 for point lights without a range, so the
    /// bits are the same).
    #[inline(always)]
    fn each<const FALLOFF: bool>(
        &self,
        l: &LightArrays,
        live: impl Fn(usize) -> bool,
        sink: &mut impl TermSink<L>,
    ) {
        let v = |x: f32| L::splat(x);
        let [px, py, pz] = self.p;
        let (zero, one, pi, big) = (v(0.0), v(1.0), v(PI), v(f32::MAX));
        let dot = |a: Vec3, x: L, y: L, z: L| v(a.x).mul(x).add(v(a.y).mul(y)).add(v(a.z).mul(z));
        for j in (0..l.x.len()).step_by(L::N) {
            if !live(j / LANES) {
                continue;
            }
            let at = |a: &[f32]| L::load(&a[j..]);
            let (tx, ty, tz) = if FALLOFF {
                let pw = at(&l.pw);
                (
                    at(&l.x).sub(px.mul(pw)),
                    at(&l.y).sub(py.mul(pw)),
                    at(&l.z).sub(pz.mul(pw)),
                )
            } else {
                (at(&l.x).sub(px), at(&l.y).sub(py), at(&l.z).sub(pz))
            };
            let d2 = tx.mul(tx).add(ty.mul(ty)).add(tz.mul(tz));
            let len = d2.sqrt();
            let (wx, wy, wz) = (tx.div(len), ty.div(len), tz.div(len));
            // NaN (d2 = 0) compares false: hidden, like `light_term`.
            let front = d2.ne(zero).and(dot(self.ng, wx, wy, wz).gt(zero));
            let lam = dot(self.nn, wx, wy, wz).max(zero);
            let mut s = at(&l.intensity).div(pi.mul(d2)).min(big);
            if FALLOFF {
                let sd = (at(&l.sx), at(&l.sy), at(&l.sz));
                let cd =
                    sd.0.mul(wx)
                        .add(sd.1.mul(wy))
                        .add(sd.2.mul(wz))
                        .xor(v(-0.0));
                let a = cd.mul(at(&l.scale)).add(at(&l.offset)).max(zero).min(one);
                let q = d2.mul(at(&l.ir2));
                let window = one.sub(q.mul(q)).max(zero).min(one);
                s = s.mul(a.mul(a).mul(window));
            }
            let [ar, ag, ab] = self.alb.map(|a| a.mul(lam));
            let (er, eg, eb) = (at(&l.r).mul(s), at(&l.g).mul(s), at(&l.b).mul(s));
            let mut q = [ar.mul(er), ag.mul(eg), ab.mul(eb)].map(|x| front.and(x));
            if self.specular {
                let c = front.and(dot(self.rv, wx, wy, wz));
                let lobe = match self.exponent {
                    // `phong_lobe`'s multiplications, lane by lane.
                    Some(e) => power_by_squaring(c, e),
                    None => {
                        let mut lobe = [0.0f32; LANES];
                        c.store(&mut lobe);
                        for x in lobe.iter_mut() {
                            if *x > 0.0 {
                                *x = x.powf(self.n);
                            }
                        }
                        L::load(&lobe)
                    }
                };
                let on = c.gt(zero);
                let spec = self.ks.mul(lobe);
                q = [
                    on.select(ar.add(spec).mul(er), q[0]),
                    on.select(ag.add(spec).mul(eg), q[1]),
                    on.select(ab.add(spec).mul(eb), q[2]),
                ];
            }
            sink.take(j, q);
        }
    }
}

/// Phong exponents up to this are raised by squaring when whole numbers.
const SQUARING_MAX: f32 = 1024.0;

/// `n` as a whole number when [`phong_lobe`] raises to it by squaring.
#[inline(always)]
fn integer_exponent(n: f32) -> Option<u32> {
    ((1.0..=SQUARING_MAX).contains(&n) && n.fract() == 0.0).then_some(n as u32)
}

/// `c^n`, the Phong lobe of [`reflectance`] for `c = w . Rv > 0`. A whole
/// exponent (the usual case: 8, 20, 300) is raised by repeated squaring, a
/// few multiplications instead of `powf` (a relative error below `n` ulps,
/// far under what an image shows); any other through `powf`.
#[inline(always)]
pub fn phong_lobe(c: f32, n: f32) -> f32 {
    match integer_exponent(n) {
        // The lanes' routine on one lane: `light_terms` gets the same bits
        // by construction.
        Some(e) => power_by_squaring(crate::simd::F32x4::splat(c), e).to_array()[0],
        None => c.powf(n),
    }
}

/// `c^e` in every lane, `e >= 1`: the products of `c^(2^k)` for the set
/// bits `k` of `e`, from the lowest.
#[inline(always)]
fn power_by_squaring<L: Lanes>(c: L, mut e: u32) -> L {
    let (mut acc, mut base) = (L::splat(1.0), c);
    loop {
        if e & 1 != 0 {
            acc = acc.mul(base);
        }
        e >>= 1;
        if e == 0 {
            return acc;
        }
        base = base.mul(base);
    }
}

/// `Q(i, P)` of the paper without `Li`: the Lambert and unnormalised Phong
/// terms, `albedo max(0, N.w) + ks max(0, w.Rv)^n`, with the albedo of the
/// shading point (its texture looked up).
#[inline]
pub fn reflectance(m: &Material, sp: &ShadingPoint, w: Vec3) -> Vec3 {
    // Not `max(0.0)`, whose zero's sign Rust leaves open (and debug builds
    // give -0 for -0): SSE's `max(x, 0)`, as `light_terms` computes it.
    let lam = sp.n.dot(w);
    let mut f = sp.albedo * if lam > 0.0 { lam } else { 0.0 };
    if m.ks > 0.0 {
        let c = w.dot(sp.rv);
        if c > 0.0 {
            f += Vec3::splat(m.ks * phong_lobe(c, m.n));
        }
    }
    f
}

/// The shadow segment from `sp` to `light` and its `t_max` (no end for a
/// directional light).
#[inline]
pub fn light_segment(sp: &ShadingPoint, light: &Light) -> (Ray, f32) {
    match light.kind {
        LightKind::Directional { direction } => (sp.spawn_ray(-direction), f32::INFINITY),
        _ => sp.spawn_segment(light.position),
    }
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
    /// The material's albedo here (its texture looked up).
    pub albedo: Vec3,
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

/// Statistics of an LMM or LMM1 render.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LmmStats {
    /// Shading points lit by the method (the paper's Npix), including those
    /// outside every mesh level, which get formula (1). Means below are over
    /// all of them.
    pub shading_points: u64,
    /// Of these, points outside every mesh level (a user-given box).
    pub outside: u64,
    /// Points left with no light point after steps 1-3 (m = 0, step 6): they
    /// got formula (1). Includes `outside`.
    pub fallback: u64,
    /// Sums over shading points of the interpolation set's size after step 1,
    /// after step 2, and at step 4 (m).
    pub step1: u64,
    pub step2: u64,
    pub used: u64,
    /// Step-3 segment tests (zero for LMM1).
    pub step3_tests: u64,
    /// LMM1 points whose candidates were those of the last point lit
    /// through the same neighbourhood: their mask groups were reused.
    pub reused: u64,
    /// LMM1 points whose candidates were at most [`UPDATE_MAX`] apart from
    /// that last point's: its groups were updated (the candidates that left
    /// taken out, those that came added).
    pub updated: u64,
    /// What the adaptive mesh decided, light by light.
    pub adaptive: AdaptiveStats,
    pub time: LmmTimes,
    /// The mesh's counters after the render (N_LM, storage).
    pub mesh: MeshCounters,
}

/// CPU seconds (summed over threads) by phase of LMM. `masks` (tracing light
/// points' shadow segments) is timed exactly; the others are timed on every
/// 16th shading point and scaled.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct LmmTimes {
    /// Steps 1-2: the light points in the sphere on the seen side.
    pub gather: f64,
    /// Step 3: segments from the shading point to light points.
    pub visibility: f64,
    /// Mask evaluation: segments from light points to lights.
    pub masks: f64,
    /// Mask lookups and formula (2) (or the fallback's formula 1).
    pub shading: f64,
}

impl LmmStats {
    fn merge(&mut self, o: &LmmStats) {
        self.shading_points += o.shading_points;
        self.outside += o.outside;
        self.fallback += o.fallback;
        self.step1 += o.step1;
        self.step2 += o.step2;
        self.used += o.used;
        self.step3_tests += o.step3_tests;
        self.reused += o.reused;
        self.updated += o.updated;
        self.adaptive.merge(&o.adaptive);
    }

    fn mean(&self, v: u64) -> f64 {
        v as f64 / (self.shading_points.max(1)) as f64
    }

    /// Mean candidates per shading point after step 1.
    pub fn mean_step1(&self) -> f64 {
        self.mean(self.step1)
    }
    /// Mean candidates per shading point after step 2.
    pub fn mean_step2(&self) -> f64 {
        self.mean(self.step2)
    }
    /// Mean step-3 tests per shading point: the paper's n(kI).
    pub fn mean_step3(&self) -> f64 {
        self.mean(self.step3_tests)
    }
    /// Mean m, the points formula (2) averages.
    pub fn mean_used(&self) -> f64 {
        self.mean(self.used)
    }
    /// Share of shading points that fell back to formula (1).
    pub fn fallback_share(&self) -> f64 {
        self.mean(self.fallback)
    }
}

/// Side of the square tiles a worker renders in turn, and height of the
/// bands of rows that workers take.
const TILE: usize = 8;

/// Shading points timed for the phase estimates: one in `TIME_EVERY`.
const TIME_EVERY: u32 = 16;

/// How many neighbourhoods a worker keeps per recursion depth: a tile's
/// next row of pixels finds the previous row's.
const NEAR_KEPT: usize = 8;

/// LMM1 updates the last point's groups instead of building its own when
/// the two points' candidates differ by at most this many.
pub const UPDATE_MAX: u32 = 12;

/// The last [`NEAR_KEPT`] neighbourhoods filled, `next` the last one, and
/// for LMM1 the groups of the last point lit through each.
#[derive(Default)]
struct RecentNeighbourhoods {
    slots: [Neighbourhood; NEAR_KEPT],
    kept: [Kept; NEAR_KEPT],
    next: usize,
}

/// The candidates of the last point lit through a neighbourhood (its flags)
/// and their groups; `valid` until the neighbourhood is refilled.
#[derive(Default)]
struct Kept {
    valid: bool,
    flags: Vec<u64>,
    groups: Groups,
}

/// The candidates of a shading point grouped by mask, and what formula (2)
/// needs of them besides `Q`.
#[derive(Default)]
struct Groups {
    words: usize,
    /// Candidates after step 2, and after step 3 (m).
    step2: u32,
    m: u32,
    /// The distinct masks, `masks[j * words + word]`, and how many
    /// candidates have each.
    masks: Vec<u64>,
    weights: Vec<u32>,
    /// Per word: the AND and the OR of the masks.
    all_any: Vec<(u64, u64)>,
    /// Formula (2)'s weight of each light (64 per word): 1 where every
    /// candidate sees it, `c_i / m` where some do, 0 where none does.
    light_w: Vec<f32>,
    /// Lights in the OR.
    seen: usize,
}

impl Groups {
    fn clear(&mut self, words: usize) {
        self.words = words;
        self.step2 = 0;
        self.m = 0;
        self.masks.clear();
        self.weights.clear();
    }

    /// One more candidate, with mask `held`.
    #[inline]
    fn add(&mut self, held: &[u64]) {
        self.m += 1;
        let known = if self.words == 1 {
            self.masks.iter().position(|&x| x == held[0])
        } else {
            self.masks.chunks_exact(self.words).position(|x| x == held)
        };
        match known {
            Some(j) => self.weights[j] += 1,
            None => {
                self.masks.extend_from_slice(held);
                self.weights.push(1);
            }
        }
    }

    /// One candidate fewer, with mask `held` (one of those added).
    fn remove(&mut self, held: &[u64]) {
        let words = self.words;
        let j = self
            .masks
            .chunks_exact(words)
            .position(|x| x == held)
            .expect("a mask of the groups");
        self.m -= 1;
        self.weights[j] -= 1;
        if self.weights[j] == 0 {
            // The last group takes its place: the order of the groups does
            // not change formula (2)'s bits (ANDs, ORs and whole counts).
            let last = self.weights.len() - 1;
            self.weights.swap_remove(j);
            self.masks
                .copy_within(last * words..(last + 1) * words, j * words);
            self.masks.truncate(last * words);
        }
    }

    /// The ANDs, ORs and counts, once every candidate is in.
    fn finish(&mut self) {
        self.all_any.clear();
        self.light_w.clear();
        self.seen = 0;
        if self.m == 0 {
            return;
        }
        let inv_m = 1.0 / self.m as f32;
        let words = self.words;
        for word in 0..words {
            let (mut all, mut any) = (!0u64, 0u64);
            for j in 0..self.weights.len() {
                let bits = self.masks[j * words + word];
                all &= bits;
                any |= bits;
            }
            self.seen += any.count_ones() as usize;
            self.all_any.push((all, any));
            // Zero where no candidate sees the light, 1 where all do, else
            // the share that do.
            let base = self.light_w.len();
            self.light_w.resize(base + 64, 0.0);
            let w = &mut self.light_w[base..];
            let mut bits = all;
            while bits != 0 {
                w[bits.trailing_zeros() as usize] = 1.0;
                bits &= bits - 1;
            }
            let partial = any & !all;
            if partial != 0 {
                let mut c = [0u32; 64];
                for (j, &n) in self.weights.iter().enumerate() {
                    let mut bits = self.masks[j * words + word] & partial;
                    while bits != 0 {
                        c[bits.trailing_zeros() as usize] += n;
                        bits &= bits - 1;
                    }
                }
                let mut bits = partial;
                while bits != 0 {
                    let b = bits.trailing_zeros() as usize;
                    w[b] = c[b] as f32 * inv_m;
                    bits &= bits - 1;
                }
            }
        }
    }
}

/// One worker's scratch space and counters (a worker shades one band of
/// rows, tile by tile).
#[derive(Default)]
pub struct Worker {
    /// Whether the last camera ray hit the scene (for the film's alpha),
    /// and the albedo, shading normal and distance of what it hit (zero,
    /// zero and infinity if nothing) for the film's [`Aovs`].
    pub primary_hit: bool,
    pub primary: (Vec3, Vec3, f32),
    pub counts: RayCounts,
    pub lmm: LmmStats,
    candidates: Vec<Candidate>,
    /// Light points around recent shading points, per recursion depth
    /// (neighbouring pixels' points, and their mirror images, are close).
    near: Vec<RecentNeighbourhoods>,
    /// Per light, what last blocked a shadow segment of this worker
    /// ([`Accelerator::occluded_hinted`]): neighbouring pixels' segments to a
    /// light are often blocked by the same object.
    hints: Vec<ShadowHint>,
    /// Recursion depth of the shading point being lit.
    depth: usize,
    /// Seed of the current camera sample (the reference method's samples
    /// depend on it and on the depth and light only, not on the thread).
    pub seed: u64,
    /// The camera sample's place `[sx, sy]` in its pixel's `n x n` grid,
    /// and `n`: the adaptive mesh's sphere samples of a pixel's camera
    /// samples interleave, so that together they stratify the sphere
    /// `n` times finer.
    pub stratum: [u32; 3],
    /// The spacing of camera samples on the surface at the current shading
    /// point ([`Whitted::sample_angle`]; 0 where unknown).
    pub footprint: f32,
    /// The camera ray's path length to the mirror the current ray left.
    path_to_mirror: f32,
    /// Where this worker's last mask lookup went in the mesh's tree.
    finger: Finger,
    /// The adaptive mesh's scratch space.
    adaptive: adaptive::Scratch,
    /// The current shading point's candidates grouped by mask (LMM; LMM1
    /// keeps them in `near`).
    groups: Groups,
    /// `Q(i, P)` of every light at the current shading point, and `V(i, P)`
    /// (RRTA).
    q: LightTerms,
    visible: Vec<f32>,
    tick: u32,
    timed_points: u64,
    /// Nanoseconds on timed points: gather, step 3, lookups + formula.
    timed_ns: [u64; 3],
    mask_ns: u64,
}

impl Worker {
    /// Seed of the sphere-light samples of light `li` at the current shading
    /// point: a function of the camera sample, the depth and the light.
    fn sample_seed(&self, li: usize) -> u64 {
        self.seed
            ^ (li as u64).wrapping_mul(0xA24B_AED4_963E_E407)
            ^ (self.depth as u64 + 1).wrapping_mul(0x9FB2_1C65_1E98_DF25)
    }

    fn absorb(&mut self, o: &Worker) {
        self.counts = self.counts + o.counts;
        self.lmm.merge(&o.lmm);
        self.timed_points += o.timed_points;
        for k in 0..3 {
            self.timed_ns[k] += o.timed_ns[k];
        }
        self.mask_ns += o.mask_ns;
    }

    fn times(&self) -> LmmTimes {
        let scale = if self.timed_points == 0 {
            0.0
        } else {
            self.lmm.shading_points as f64 / self.timed_points as f64 * 1e-9
        };
        LmmTimes {
            gather: self.timed_ns[0] as f64 * scale,
            visibility: self.timed_ns[1] as f64 * scale,
            masks: self.mask_ns as f64 * 1e-9,
            shading: self.timed_ns[2] as f64 * scale,
        }
    }
}

/// The Whitted tracer over any accelerator, with the direct light of
/// `method`.
pub struct Whitted<'a, A: Accelerator> {
    pub scene: &'a Scene,
    pub accel: &'a A,
    pub method: Method,
    /// The light mesh, for LMM and LMM1.
    pub mesh: Option<&'a LightMesh>,
    lights: LightArrays,
    /// [`Scene::light_radii`].
    radii: Vec<f32>,
    /// [`adaptive::hard_lights`] of `radii`.
    hard: Vec<u64>,
    /// The angle between neighbouring camera samples (0: unknown). The
    /// adaptive mesh lights a camera ray's point from lattices no finer
    /// than the samples' spacing there ([`Worker::footprint`]).
    pub sample_angle: f32,
}

impl<'a, A: Accelerator> Whitted<'a, A> {
    /// RRTA.
    pub fn new(scene: &'a Scene, accel: &'a A) -> Self {
        Self::with_method(scene, accel, Method::Rrta, None)
    }

    /// `method` over `mesh`; LMM and LMM1 need a mesh built for this scene's
    /// lights.
    pub fn with_method(
        scene: &'a Scene,
        accel: &'a A,
        method: Method,
        mesh: Option<&'a LightMesh>,
    ) -> Self {
        assert!(
            !method.uses_mesh() || mesh.is_some_and(|m| m.lights() == scene.lights.len()),
            "{method} needs a light mesh over the scene's {} lights",
            scene.lights.len()
        );
        let radii = scene.light_radii();
        Self {
            scene,
            accel,
            method,
            mesh,
            lights: LightArrays::new(&scene.lights),
            hard: adaptive::hard_lights(&radii),
            radii,
            sample_angle: 0.0,
        }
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
        let material = self.scene.objects[hit.instance as usize].material;
        ShadingPoint {
            p: s.p,
            n_geom,
            n,
            rv: n * (2.0 * n.dot(v)) - v,
            material,
            albedo: self.scene.materials[material as usize].albedo_at(s.uv),
            offset_scale: s.offset_scale,
        }
    }

    /// Formula (1) of the paper: `U_RT(P) = sum_i V(i, P) Q(i, P)`, one shadow
    /// segment per light whose `Q` is not zero (with fresh scratch space; the
    /// render loop keeps one per worker).
    pub fn direct(&self, sp: &ShadingPoint, counts: &mut RayCounts) -> Vec3 {
        let mut w = Worker::default();
        let l = self.direct_in(sp, &mut w);
        *counts = *counts + w.counts;
        l
    }

    /// `V(i, P)` for one light whose `Q` is `q`, 1 or 0: a shadow segment
    /// only where `q` is not zero.
    #[inline]
    fn visible(
        &self,
        sp: &ShadingPoint,
        light: &Light,
        q: Vec3,
        counts: &mut RayCounts,
        hint: &mut ShadowHint,
    ) -> f32 {
        if q == Vec3::ZERO {
            return 0.0;
        }
        counts.shadow += 1;
        let (seg, t_max) = light_segment(sp, light);
        if self.accel.occluded_hinted(&seg, t_max, hint) {
            0.0
        } else {
            1.0
        }
    }

    /// [`Whitted::direct`] with `Q` of all lights computed at once into the
    /// worker's scratch space.
    fn direct_in(&self, sp: &ShadingPoint, w: &mut Worker) -> Vec3 {
        let m = &self.scene.materials[sp.material as usize];
        light_terms(m, sp, &self.lights, &mut w.q);
        let lights = &self.scene.lights;
        if w.hints.len() < lights.len() {
            w.hints.resize(lights.len(), ShadowHint::default());
        }
        w.visible.clear();
        w.visible.resize(w.q.r.len(), 0.0);
        for (i, (light, hint)) in lights.iter().zip(&mut w.hints).enumerate() {
            w.visible[i] = self.visible(sp, light, w.q.get(i), &mut w.counts, hint);
        }
        weighted_sum(&w.q, &w.visible)
    }

    /// The soft-shadow ground truth at `sp`: for each light, a sphere of
    /// its radius `R` ([`Scene::light_radius`]) with radiance
    /// `Le = I c / (pi R^2)`, and
    ///
    /// ```text
    /// direct = integral over the cone of Vis(w) Le [(albedo/pi) max(0, N.w)
    ///          + (ks/pi) max(0, w.Rv)^n] dw
    /// ```
    ///
    /// estimated with `samples` (`s x s`) stratified directions, uniform in
    /// the cone's solid angle. A light whose sphere holds the shading point is
    /// treated as a point light.
    pub fn direct_reference(&self, sp: &ShadingPoint, samples: u32, w: &mut Worker) -> Vec3 {
        let m = &self.scene.materials[sp.material as usize];
        let grid = sample_grid(samples);
        let mut sum = Vec3::ZERO;
        for (li, light) in self.scene.lights.iter().enumerate() {
            let radius = self.radii[li];
            let Some(cone) = SphereCone::new(sp, light, radius) else {
                let mut hint = ShadowHint::default();
                let q = light_term(m, sp, light);
                if self.visible(sp, light, q, &mut w.counts, &mut hint) != 0.0 {
                    sum += q;
                }
                continue;
            };
            let le = light.color * (light.intensity / (PI * radius * radius));
            let mut acc = Vec3::ZERO;
            cone.samples(sp, grid, w.sample_seed(li), |dir, ray, t_max| {
                let f = reflectance(m, sp, dir) * falloff(light, dir, cone.d2);
                if f == Vec3::ZERO {
                    return;
                }
                w.counts.shadow += 1;
                if !self.accel.occluded(&ray, t_max) {
                    acc += f;
                }
            });
            // (1/N) sum f Le / pdf, pdf = 1 / solid_angle; f carries albedo
            // and ks, the 1/pi of both terms is applied here.
            sum += acc * le * (cone.solid_angle / (PI * (grid.0 * grid.1) as f32));
        }
        sum
    }

    /// Steps 1-6 of LMM (step 3 skipped for LMM1) at `sp`.
    ///
    /// Formula (2), `U_LM(P) = (1/m) sum_k sum_{i : N^{x_k}(i) = 1} Q(i, P)`, is
    /// evaluated regrouped as `sum_i (c_i / m) Q(i, P)`, where `c_i` counts the
    /// candidates that see light `i`: `Q` once per light, not once per
    /// candidate and light. Where all candidates agree, `c_i` is 0 or m and
    /// the sum is formula (1)'s, bit for bit.
    pub fn direct_lmm(&self, mesh: &LightMesh, sp: &ShadingPoint, w: &mut Worker) -> Vec3 {
        w.lmm.shading_points += 1;
        w.tick = w.tick.wrapping_add(1);
        let timed = w.tick % TIME_EVERY == 0;
        let t0 = timed.then(Instant::now);
        let Some(level) = mesh.level_at(sp.p) else {
            w.lmm.outside += 1;
            w.lmm.fallback += 1;
            return self.direct_in(sp, w);
        };
        // Steps 1-2, through the recent neighbourhood that covers P, else
        // the oldest, refilled.
        let d = w.depth.min(3);
        if w.near.len() <= d {
            w.near.resize_with(d + 1, Default::default);
        }
        let near = &mut w.near[d];
        let k = match near.slots.iter().position(|nb| nb.covers(level, sp.p)) {
            Some(k) => k,
            None => {
                near.next = (near.next + 1) % NEAR_KEPT;
                near.kept[near.next].valid = false;
                near.next
            }
        };
        let nb = &mut near.slots[k];
        w.lmm.step1 += mesh.select_near(nb, level, sp.p, sp.n_geom) as u64;
        // LMM1 at a point with the same candidates as the last point lit
        // through this neighbourhood (a neighbouring pixel, usually): the
        // same masks, so the same groups for formula (2).
        let kept = &mut near.kept[k];
        let reuse = self.method == Method::Lmm1 && kept.valid && kept.flags == nb.kept();
        // Or a few candidates apart: the groups updated.
        let update = !reuse
            && self.method == Method::Lmm1
            && kept.valid
            && kept
                .flags
                .iter()
                .zip(nb.kept())
                .map(|(a, b)| (a ^ b).count_ones())
                .sum::<u32>()
                <= UPDATE_MAX;
        let mut mask_ns = 0;
        let (t1, t2);
        if reuse {
            w.lmm.reused += 1;
            t1 = timed.then(Instant::now);
            t2 = t1;
        } else if update {
            w.lmm.updated += 1;
            t1 = timed.then(Instant::now);
            t2 = t1;
            kept.valid = false;
            let words = mesh.words();
            let Kept { flags, groups, .. } = &mut *kept;
            for word in 0..flags.len() {
                let (old, new) = (flags[word], nb.kept()[word]);
                let mut gone = old & !new;
                while gone != 0 {
                    let s = word * 64 + gone.trailing_zeros() as usize;
                    gone &= gone - 1;
                    groups.remove(&nb.masks[s * words..(s + 1) * words]);
                }
                let mut came = new & !old;
                while came != 0 {
                    let s = word * 64 + came.trailing_zeros() as usize;
                    came &= came - 1;
                    let (held, ns) = mesh.held(nb, level, s, self.accel, &mut w.finger);
                    mask_ns += ns;
                    groups.add(held);
                }
            }
            groups.step2 = nb.kept().iter().map(|f| f.count_ones()).sum();
            groups.finish();
            flags.copy_from_slice(nb.kept());
            kept.valid = true;
        } else {
            w.candidates.clear();
            nb.push_kept(&mut w.candidates);
            let step2 = w.candidates.len() as u32;
            t1 = timed.then(Instant::now);
            // Step 3 (LMM only): keep the light points visible from P.
            if self.method == Method::Lmm && !w.candidates.is_empty() {
                let tests = w.candidates.len() as u64;
                w.lmm.step3_tests += tests;
                w.counts.visibility += tests;
                w.candidates.retain(|c| {
                    let (seg, t_max) = sp.spawn_segment(c.x);
                    !self.accel.occluded(&seg, t_max)
                });
            }
            t2 = timed.then(Instant::now);
            // Step 4: D_LM(P) = {x_1 .. x_m}, grouped by mask (masks looked
            // up once per neighbourhood, then held there).
            // Kept's groups count only once finished (below): a lookup that
            // panics leaves them invalid.
            kept.valid = false;
            let g = if self.method == Method::Lmm1 {
                &mut kept.groups
            } else {
                &mut w.groups
            };
            g.clear(mesh.words());
            g.step2 = step2;
            for c in &w.candidates {
                let (held, ns) = mesh.held(nb, level, c.slot as usize, self.accel, &mut w.finger);
                mask_ns += ns;
                g.add(held);
            }
            g.finish();
            if self.method == Method::Lmm1 {
                kept.flags.clear();
                kept.flags.extend_from_slice(nb.kept());
                kept.valid = true;
            }
        }
        let g = if self.method == Method::Lmm1 {
            &near.kept[k].groups
        } else {
            &w.groups
        };
        w.lmm.step2 += g.step2 as u64;
        w.lmm.used += g.m as u64;
        let sum = if g.m == 0 {
            // Step 6: formula (1).
            w.lmm.fallback += 1;
            self.direct_in(sp, w)
        } else {
            // Step 5: formula (2).
            self.formula2(sp, g)
        };
        w.mask_ns += mask_ns;
        if let (Some(t0), Some(t1), Some(t2)) = (t0, t1, t2) {
            let t3 = Instant::now();
            w.timed_points += 1;
            w.timed_ns[0] += (t1 - t0).as_nanos() as u64;
            w.timed_ns[1] += (t2 - t1).as_nanos() as u64;
            w.timed_ns[2] += ((t3 - t2).as_nanos() as u64).saturating_sub(mask_ns);
        }
        sum
    }

    /// Formula (2) over the groups `g` of the candidates' masks: per light,
    /// `Q(i, P)` weighted by 1 where every candidate sees it (the AND of the
    /// masks: no counting), by `c_i / m` in the penumbra (counted by
    /// [`Groups::finish`]), summed as formula (1) sums ([`weighted_sum`]).
    fn formula2(&self, sp: &ShadingPoint, g: &Groups) -> Vec3 {
        let mat = &self.scene.materials[sp.material as usize];
        let lights = &self.scene.lights;
        if g.seen * 4 >= lights.len() {
            // `Q` in lanes, of the blocks of 8 lights some candidate sees.
            light_sum(
                mat,
                sp,
                &self.lights,
                &g.light_w,
                #[inline(always)]
                |b| g.all_any[b / 8].1 >> (b % 8 * 8) & 0xff != 0,
            )
        } else {
            // Few are seen (a street lamp's neighbours hide most of the
            // others): those one by one, to the same bits.
            let seen = (0..lights.len()).filter(|&i| g.light_w[i] != 0.0);
            weighted_sum_scalar(seen.map(|i| (i, light_term(mat, sp, &lights[i]), g.light_w[i])))
        }
    }

    /// Direct light at `sp` by the tracer's method (at the worker's depth
    /// and camera sample: [`Worker::seed`], [`Worker::stratum`]).
    pub fn direct_light(&self, sp: &ShadingPoint, w: &mut Worker) -> Vec3 {
        match (self.method, self.mesh) {
            (Method::Lmm | Method::Lmm1, Some(mesh)) if mesh.is_adaptive() => {
                self.direct_adaptive(mesh, sp, w)
            }
            (Method::Lmm | Method::Lmm1, Some(mesh)) => self.direct_lmm(mesh, sp, w),
            (Method::Reference { samples }, _) => self.direct_reference(sp, samples, w),
            _ => self.direct_in(sp, w),
        }
    }

    /// Radiance along `ray` at recursion level `depth` (0 = camera ray).
    pub fn radiance_in(&self, ray: &Ray, depth: u32, w: &mut Worker) -> Vec3 {
        let found = self.accel.intersect(ray, f32::INFINITY);
        if depth == 0 {
            w.primary_hit = found.is_some();
            w.primary = (Vec3::ZERO, Vec3::ZERO, f32::INFINITY);
        }
        let Some(hit) = found else {
            return self.scene.background;
        };
        w.counts.shading_points += 1;
        w.depth = depth as usize;
        let sp = self.shading_point(ray, &hit);
        if depth == 0 {
            w.primary = (sp.albedo, sp.n, hit.t);
        }
        // How far apart neighbouring camera samples land here: their
        // angle times the path's length (through flat mirrors; a curved one
        // spreads them more, and more samples than needed are taken).
        let path = if depth == 0 {
            hit.t
        } else {
            w.path_to_mirror + hit.t
        };
        let cos = sp.n_geom.dot(-ray.d).abs().max(0.25);
        w.footprint = path * self.sample_angle / cos;
        let mut l = self.direct_light(&sp, w);
        let kr = self.scene.materials[sp.material as usize].kr;
        if kr > 0.0 && depth + 1 < self.scene.max_depth {
            w.counts.reflection += 1;
            w.path_to_mirror = path;
            let reflected = sp.spawn_ray(sp.rv);
            l += self.radiance_in(&reflected, depth + 1, w) * kr;
        }
        l
    }

    /// [`Whitted::radiance_in`] with fresh scratch space, adding to `counts`.
    pub fn radiance(&self, ray: &Ray, depth: u32, counts: &mut RayCounts) -> Vec3 {
        let mut w = Worker::default();
        let l = self.radiance_in(ray, depth, &mut w);
        *counts = *counts + w.counts;
        l
    }
}

/// The cone of directions in which a sphere light is seen from a shading
/// point, and its stratified samples (the reference method's, and the
/// adaptive mesh's for penumbrae narrower than it resolves).
pub(crate) struct SphereCone {
    /// Squared distance to the light's centre.
    pub d2: f32,
    to_c: Vec3,
    axis: Vec3,
    radius: f32,
    one_minus_cos: f32,
    pub solid_angle: f32,
}

impl SphereCone {
    /// `None` for a light with no size (radius 0, directional) or whose
    /// sphere holds the shading point: a point light there.
    pub fn new(sp: &ShadingPoint, light: &Light, radius: f32) -> Option<Self> {
        let to_c = light.position - sp.p;
        let d2 = to_c.length_squared();
        if d2 <= radius * radius || radius <= 0.0 || light.is_directional() {
            return None;
        }
        let d = d2.sqrt();
        // 1 - cos(theta_max), without cancellation for small spheres.
        let sin2 = radius * radius / d2;
        let one_minus_cos = sin2 / (1.0 + (1.0 - sin2).max(0.0).sqrt());
        Some(Self {
            d2,
            to_c,
            axis: to_c / d,
            radius,
            one_minus_cos,
            solid_angle: 2.0 * PI * one_minus_cos,
        })
    }

    /// Calls `f(direction, segment, t_max)` for each of `su x sv`
    /// stratified directions (`grid`: `su` strata of the angle from the
    /// axis, `sv` around it), uniform in the cone's solid angle, that leave
    /// the surface on its seen side; the segment ends where the direction
    /// enters the sphere. The directions depend on `seed` alone.
    pub fn samples(
        &self,
        sp: &ShadingPoint,
        grid: (u32, u32),
        seed: u64,
        f: impl FnMut(Vec3, Ray, f32),
    ) {
        self.interleaved(sp, grid, [0, 0, 1], seed, f)
    }

    /// [`SphereCone::samples`] in the cells `(a n + sx, b n + sy)`, `a < su,
    /// b < sv`, of an `su n x sv n` grid (`stratum = [sx, sy, n]`): the
    /// `n x n` calls of a pixel's camera samples together cover every cell
    /// once.
    pub fn interleaved(
        &self,
        sp: &ShadingPoint,
        (su, sv): (u32, u32),
        stratum: [u32; 3],
        seed: u64,
        mut f: impl FnMut(Vec3, Ray, f32),
    ) {
        let [ox, oy, n] = stratum;
        let n = n.max(1);
        let (inv_u, inv_v) = (1.0 / (su * n) as f32, 1.0 / (sv * n) as f32);
        let (t1, t2) = orthonormal_basis(self.axis);
        let mut rng = crate::rng::SplitMix64::new(seed);
        for sy in 0..sv {
            for sx in 0..su {
                let u = ((sx * n + ox) as f32 + rng.f32()) * inv_u;
                let v = ((sy * n + oy) as f32 + rng.f32()) * inv_v;
                let cos_t = 1.0 - u * self.one_minus_cos;
                let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
                let phi = 2.0 * PI * v;
                let dir = (t1 * (sin_t * phi.cos()) + t2 * (sin_t * phi.sin()) + self.axis * cos_t)
                    .normalize();
                if sp.n_geom.dot(dir) <= 0.0 {
                    continue;
                }
                let b = dir.dot(self.to_c);
                let t_sphere = b
                    - (b * b - (self.d2 - self.radius * self.radius))
                        .max(0.0)
                        .sqrt();
                let origin =
                    crate::geometry::offset_ray_origin(sp.p, sp.n_geom, dir, sp.offset_scale);
                let t_max = t_sphere - (origin - sp.p).dot(dir);
                f(dir, Ray::new(origin, dir), t_max);
            }
        }
    }
}

/// Two unit vectors that complete `n` (unit) to an orthonormal basis
/// (Duff et al. 2017).
fn orthonormal_basis(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn bits(v: Vec3) -> [u32; 3] {
        v.to_array().map(f32::to_bits)
    }

    /// Lights of every kind around a random shading point, with a random
    /// material: case `case` of the light-term tests.
    fn random_case(rng: &mut SplitMix64, case: usize) -> (Vec<Light>, Material, ShadingPoint) {
        let mut v = |s: f32| Vec3::new(rng.f32(), rng.f32(), rng.f32()) * 2.0 * s - s;
        let lights: Vec<Light> = (0..1 + case % 70)
            .map(|i| Light {
                // Every kind in a third of the cases, point lights alone
                // (the branch without falloff) in the rest.
                kind: match (case % 3, i % 3) {
                    (0, 1) => LightKind::Spot {
                        direction: v(1.0).normalize(),
                        inner_cone: 0.2,
                        outer_cone: 0.9,
                    },
                    (0, 2) => LightKind::Directional {
                        direction: v(1.0).normalize(),
                    },
                    _ => LightKind::Point,
                },
                range: (case % 3 == 0 && i % 4 == 0).then_some(4.0),
                radius: None,
                // Some lights at the shading point itself (d = 0).
                position: if i % 13 == 5 { Vec3::ZERO } else { v(5.0) },
                color: v(1.0).abs(),
                intensity: v(100.0).x.abs(),
            })
            .collect();
        let n = v(1.0).normalize();
        let material = Material {
            albedo_texture: None,
            name: "m".into(),
            albedo: v(1.0).abs(),
            ks: if case % 3 == 0 { 0.0 } else { v(1.0).x.abs() },
            // Whole exponents (raised by squaring) in half the cases,
            // some above `SQUARING_MAX` (through `powf`, as the others).
            n: match case % 4 {
                0 => 1.0 + v(100.0).x.abs(),
                1 => (1.0 + v(100.0).x.abs()).round(),
                2 => (1.0 + v(2000.0).x.abs()).round(),
                _ => 1.0 + v(3.0).x.abs(),
            },
            kr: 0.0,
        };
        let sp = ShadingPoint {
            p: Vec3::ZERO,
            n_geom: n,
            n: (n + v(0.2)).normalize(),
            rv: v(1.0).normalize(),
            material: 0,
            albedo: material.albedo,
            offset_scale: 1.0,
        };
        let rv = sp.rv;
        // Some lights in the middle of the Phong lobe (c close to 1).
        let lights: Vec<Light> = lights
            .into_iter()
            .enumerate()
            .map(|(i, l)| match (i % 5, l.kind) {
                (4, LightKind::Point) => Light {
                    position: rv * 3.0 + v(0.01),
                    ..l
                },
                _ => l,
            })
            .collect();
        (lights, material, sp)
    }

    #[test]
    fn light_terms_equal_light_term_bit_for_bit() {
        let mut rng = SplitMix64::new(3);
        let mut out = LightTerms::default();
        for case in 0..2000 {
            let (lights, material, sp) = random_case(&mut rng, case);
            let arrays = LightArrays::new(&lights);
            for (path, terms) in [
                ("dispatched", light_terms as fn(&_, &_, &_, &mut _)),
                ("portable", light_terms_portable),
            ] {
                terms(&material, &sp, &arrays, &mut out);
                for (i, l) in lights.iter().enumerate() {
                    let want = light_term(&material, &sp, l);
                    assert_eq!(
                        bits(out.get(i)),
                        bits(want),
                        "case {case} light {i}, {path}"
                    );
                }
            }
        }
    }

    /// Formula (1)'s and (2)'s sum gives the same bits on every path: after
    /// `light_terms` (dispatched or portable lanes), `Q` computed on the way
    /// (skipping blocks of weight 0 or not), and one light at a time.
    #[test]
    fn light_sums_agree_bit_for_bit_on_every_path() {
        let mut rng = SplitMix64::new(5);
        let mut q = LightTerms::default();
        for case in 0..2000 {
            let (lights, material, sp) = random_case(&mut rng, case);
            let arrays = LightArrays::new(&lights);
            // Weights as formula (2) makes them: 0, 1 or c / m, with runs of
            // zeros so that whole blocks of 8 are skipped.
            let m = 1 + (case % 17) as u32;
            let w: Vec<f32> = (0..arrays.x.len())
                .map(|i| match (rng.f32() * 4.0) as u32 {
                    _ if i >= lights.len() || (i / 8 + case) % 3 == 0 => 0.0,
                    0 => 0.0,
                    1 => 1.0,
                    _ => (1 + rng.next_u64() as u32 % m) as f32 * (1.0 / m as f32),
                })
                .collect();
            let live = |b: usize| w[b * LANES..(b + 1) * LANES].iter().any(|&x| x != 0.0);
            light_terms(&material, &sp, &arrays, &mut q);
            let want = bits(weighted_sum(&q, &w));
            let scalar = weighted_sum_scalar(
                (0..lights.len())
                    .filter(|&i| w[i] != 0.0)
                    .map(|i| (i, light_term(&material, &sp, &lights[i]), w[i])),
            );
            let mut got = vec![
                ("portable", weighted_sum_lanes::<crate::simd::F32x4>(&q, &w)),
                ("fused", light_sum(&material, &sp, &arrays, &w, live)),
                (
                    "fused, every block",
                    light_sum(&material, &sp, &arrays, &w, |_| true),
                ),
                (
                    "fused portable",
                    light_sum_lanes::<crate::simd::F32x4>(&material, &sp, &arrays, &w, live),
                ),
                ("scalar", scalar),
            ];
            light_terms_portable(&material, &sp, &arrays, &mut q);
            got.push(("after portable terms", weighted_sum(&q, &w)));
            for (path, v) in got {
                assert_eq!(bits(v), want, "case {case}, {path}");
            }
            // Not vacuous: the sum is that of the weighted terms.
            let plain: Vec3 = (0..lights.len())
                .map(|i| light_term(&material, &sp, &lights[i]) * w[i])
                .sum();
            let got = Vec3::from_array(want.map(f32::from_bits));
            assert!(
                (got - plain).abs().max_element() <= 1e-4 * (1.0 + plain.abs().max_element()),
                "case {case}: {got} against {plain}"
            );
        }
    }

    /// A light of weight 0 adds exactly 0 on every path, even when its `Q`
    /// overflowed to infinity (a light 1e-20 above the surface, in the
    /// Phong lobe): the pixel stays that of the other lights.
    #[test]
    fn a_light_of_weight_zero_adds_nothing_even_with_an_infinite_q() {
        let point = |position: Vec3, intensity: f32| Light {
            kind: LightKind::Point,
            range: None,
            radius: None,
            position,
            color: Vec3::ONE,
            intensity,
        };
        let mut lights = vec![point(Vec3::new(0.0, 1e-20, 0.0), 100.0)];
        lights.extend((0..9).map(|k| point(Vec3::new(k as f32, 3.0, 1.0), 10.0)));
        let material = Material {
            albedo_texture: None,
            name: "m".into(),
            albedo: Vec3::splat(0.8),
            ks: 0.5,
            n: 10.0,
            kr: 0.0,
        };
        let sp = ShadingPoint {
            p: Vec3::ZERO,
            n_geom: Vec3::Y,
            n: Vec3::Y,
            rv: Vec3::Y,
            material: 0,
            albedo: material.albedo,
            offset_scale: 1.0,
        };
        assert!(light_term(&material, &sp, &lights[0]).x.is_infinite());
        let arrays = LightArrays::new(&lights);
        let mut q = LightTerms::default();
        light_terms(&material, &sp, &arrays, &mut q);
        let mut w = vec![0.0f32; arrays.x.len()];
        w[1] = 1.0;
        let want = light_term(&material, &sp, &lights[1]);
        assert!(want.x > 0.0 && want.is_finite());
        for (path, got) in [
            ("lanes", weighted_sum(&q, &w)),
            ("portable", weighted_sum_lanes::<crate::simd::F32x4>(&q, &w)),
            ("fused", light_sum(&material, &sp, &arrays, &w, |_| true)),
            (
                "scalar",
                weighted_sum_scalar((0..lights.len()).map(|i| (i, q.get(i), w[i]))),
            ),
        ] {
            assert_eq!(bits(got), bits(want), "{path}");
        }
    }

    /// Groups updated by taking masks out and putting others in hold what
    /// groups built afresh from the same candidates hold: the same masks
    /// and weights (in another order), and the same bits for formula (2).
    #[test]
    fn updated_groups_equal_groups_built_afresh() {
        let mut rng = SplitMix64::new(11);
        let mut emptied = 0;
        for case in 0..3000 {
            let words = 1 + case % 3;
            let pool: Vec<Vec<u64>> = (0..1 + case % 6)
                .map(|_| {
                    (0..words)
                        .map(|_| rng.next_u64() & rng.next_u64())
                        .collect()
                })
                .collect();
            let mut held: Vec<usize> = Vec::new();
            let mut g = Groups::default();
            g.clear(words);
            for _ in 0..40 {
                if !held.is_empty() && rng.next_u64() % 2 == 0 {
                    let x = held.swap_remove((rng.next_u64() % held.len() as u64) as usize);
                    g.remove(&pool[x]);
                } else {
                    let x = (rng.next_u64() % pool.len() as u64) as usize;
                    held.push(x);
                    g.add(&pool[x]);
                }
                g.finish();
                emptied += held.is_empty() as u32;
                let mut f = Groups::default();
                f.clear(words);
                for &x in &held {
                    f.add(&pool[x]);
                }
                f.finish();
                assert_eq!(
                    (g.m, g.seen, &g.all_any),
                    (f.m, f.seen, &f.all_any),
                    "case {case}"
                );
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&g.light_w), bits(&f.light_w), "case {case}");
                let sorted = |g: &Groups| {
                    let mut v: Vec<(Vec<u64>, u32)> = g
                        .masks
                        .chunks(words)
                        .map(<[u64]>::to_vec)
                        .zip(g.weights.iter().copied())
                        .collect();
                    v.sort();
                    v
                };
                assert_eq!(sorted(&g), sorted(&f), "case {case}");
            }
        }
        assert!(
            emptied > 100,
            "{emptied} sequences went back to no candidate"
        );
    }

    /// Squaring stays within `n` ulps of the exact power (here, of `f64`'s),
    /// on the exponents that take it.
    #[test]
    fn phong_lobe_is_close_to_the_exact_power() {
        let mut rng = SplitMix64::new(11);
        let mut worst = 0.0f64;
        for case in 0..200_000 {
            let n = match case % 3 {
                0 => 1 + case % 16,
                1 => 1 + case % 400,
                _ => 1 + case % 1024,
            } as f32;
            // c from 1 down to where c^n underflows.
            let c = (-(rng.f32() as f64) * 80.0 / n as f64).exp() as f32;
            let got = phong_lobe(c, n) as f64;
            let want = (c as f64).powf(n as f64);
            if want < f32::MIN_POSITIVE as f64 {
                continue;
            }
            let ulps = ((got - want) / want).abs() / f32::EPSILON as f64;
            assert!(ulps <= n as f64, "{c}^{n}: {got} against {want}");
            worst = worst.max(ulps / n as f64);
        }
        assert!(worst > 0.0, "no rounding seen: the test reaches nothing");
        // Not whole, or above the squaring range: powf itself.
        for (c, n) in [(0.7f32, 2.5f32), (0.99, 2000.0), (0.5, 0.5)] {
            assert_eq!(phong_lobe(c, n).to_bits(), c.powf(n).to_bits());
        }
    }
}
