//! `Q(i, P)` of every light at once, in SIMD lanes (AVX2, SSE or portable),
//! bit for bit [`light_term`](super::light_term)'s, and the weighted sum `sum_i w_i Q(i, P)` that
//! formulas (1) and (2) share, added in one fixed order on every path.

use std::f32::consts::PI;

use glam::Vec3;

use crate::scene::{Light, LightKind, Material};
use crate::simd::{Lanes, Simd, Sse, simd_dispatch};

use super::shading::{ShadingPoint, integer_exponent, inv_range2, light_origin, power_by_squaring};

/// The scene's lights as arrays, one per field, for [`light_terms`], each
/// padded with zeros to a whole number of [`LANES`] (the padding's terms are
/// computed, and weighted by 0 in [`weighted_sum`]).
#[derive(Clone, Debug, Default)]
pub struct LightArrays {
    /// [`light_origin`]: position and `pw`.
    pub(super) x: Vec<f32>,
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
/// Lights per group of [`LightArrays`]: one 8-wide AVX2 vector, or two SSE ones.
pub const LANES: usize = 8;

impl LightArrays {
    /// The lights' parameters, one array per field, padded with zeros to a
    /// whole number of [`LANES`] lanes.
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

    /// The number of lights (without the padding).
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether there are no lights.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
}

/// `Q(i, P)` of every light, as [`light_terms`] leaves them.
#[derive(Clone, Debug, Default)]
pub struct LightTerms {
    /// The red channel of each light's term (padded like [`LightArrays`]).
    pub r: Vec<f32>,
    /// The green channel.
    pub g: Vec<f32>,
    /// The blue channel.
    pub b: Vec<f32>,
}

impl LightTerms {
    /// Light `i`'s term as a colour.
    #[inline]
    pub fn get(&self, i: usize) -> Vec3 {
        Vec3::new(self.r[i], self.g[i], self.b[i])
    }
}

simd_dispatch!(
    /// [`light_term`](super::light_term) for every light at once, bit for bit the same values: the
    /// same IEEE operations in the same order, [`LANES`] lights at a time with
    /// AVX where the CPU has it, else 4 with SSE (or the portable lanes), in one
    /// pass (the Phong lobe by squaring every lane for a whole exponent, else
    /// `powf` per light).
    pub fn light_terms / light_terms_avx2(
        m: &Material,
        sp: &ShadingPoint,
        l: &LightArrays,
        out: &mut LightTerms,
    ) => light_terms_lanes
);

/// [`light_terms`] 4 lanes at a time whatever the CPU: the path of CPUs
/// without AVX2. Tests compare the two, which must agree bit for bit.
pub fn light_terms_portable(
    m: &Material,
    sp: &ShadingPoint,
    l: &LightArrays,
    out: &mut LightTerms,
) {
    light_terms_lanes(Sse, m, sp, l, out)
}

#[inline(always)]
fn light_terms_lanes<S: Simd>(
    s: S,
    m: &Material,
    sp: &ShadingPoint,
    l: &LightArrays,
    out: &mut LightTerms,
) {
    let padded = l.x.len();
    for v in [&mut out.r, &mut out.g, &mut out.b] {
        v.resize(padded, 0.0);
    }
    let terms = Terms::new(s, m, sp);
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
struct SumTerms<'a, S: Simd> {
    s: S,
    acc: PartialSums<S::V>,
    w: &'a [f32],
}

impl<S: Simd> TermSink<S::V> for SumTerms<'_, S> {
    #[inline(always)]
    fn take(&mut self, j: usize, q: [S::V; 3]) {
        self.acc.add(j, q, self.s.load(&self.w[j..]));
    }
}

simd_dispatch!(
    /// `sum_i w_i Q(i, P)`, the sum of formulas (1) and (2) with the weights
    /// `w` (1 for a light seen, `c_i / m` for one in the penumbra, 0 else),
    /// from the `Q` that [`light_terms`] left in `q`.
    ///
    /// Light `i` goes into partial sum `i % 8`, lights in index order, whatever
    /// the lanes; the 8 partial sums are then added in one fixed order
    /// (`add_partial_sums`). So the dispatched and portable paths, and
    /// `light_sum` (which computes `Q` on the way), give the same bits for the
    /// same weights; a light of weight 0 adds exactly 0 and may be skipped.
    pub fn weighted_sum / weighted_sum_avx2(q: &LightTerms, w: &[f32]) -> Vec3 => weighted_sum_lanes
);

#[inline(always)]
fn weighted_sum_lanes<S: Simd>(s: S, q: &LightTerms, w: &[f32]) -> Vec3 {
    let mut acc = PartialSums::new(s);
    for j in (0..q.r.len().min(w.len())).step_by(S::N) {
        let at = |a: &[f32]| s.load(&a[j..]);
        acc.add(j, [at(&q.r), at(&q.g), at(&q.b)], at(w));
    }
    acc.total()
}

simd_dispatch!(
    /// [`light_terms`] and [`weighted_sum`] in one pass, skipping the blocks of
    /// [`LANES`] lights that `live` rejects (block `b` holds lights `8b ..
    /// 8b + 8`; the caller knows their weights are all 0): the bits of
    /// `weighted_sum` after `light_terms`.
    pub(super) fn light_sum / light_sum_avx2(
        m: &Material,
        sp: &ShadingPoint,
        l: &LightArrays,
        w: &[f32],
        live: impl Fn(usize) -> bool + Copy,
    ) -> Vec3 => light_sum_lanes
);

#[inline(always)]
fn light_sum_lanes<S: Simd>(
    s: S,
    m: &Material,
    sp: &ShadingPoint,
    l: &LightArrays,
    w: &[f32],
    live: impl Fn(usize) -> bool + Copy,
) -> Vec3 {
    let terms = Terms::new(s, m, sp);
    let mut sink = SumTerms {
        s,
        acc: PartialSums::new(s),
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
    fn new<S: Simd<V = L>>(s: S) -> Self {
        Self {
            v: [[s.splat(0.0); 2]; 3],
        }
    }

    /// Adds `q * w` of the lights `j .. j + L::N`; exactly 0 where `w` is 0,
    /// even for a `Q` that overflowed to infinity (a light almost on the
    /// surface), as a light left out adds nothing.
    #[inline(always)]
    fn add(&mut self, j: usize, q: [L; 3], w: L) {
        let half = (j % LANES) / L::N;
        let weighed = w.ne(w.splat_like(0.0));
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
pub(super) fn add_partial_sums(a: [f32; LANES]) -> f32 {
    ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]))
}

/// [`weighted_sum`] one light at a time, for a few lights: `terms` yields
/// `(i, Q(i, P), w_i)` in increasing `i`, each light added to its partial
/// sum as the lanes add it.
pub(super) fn weighted_sum_scalar(terms: impl Iterator<Item = (usize, Vec3, f32)>) -> Vec3 {
    let mut acc = [[0.0f32; LANES]; 3];
    for (i, q, w) in terms.filter(|t| t.2 != 0.0) {
        for (a, q) in acc.iter_mut().zip(q.to_array()) {
            a[i % LANES] += q * w;
        }
    }
    Vec3::from_array(acc.map(add_partial_sums))
}

/// What [`light_term`](super::light_term) needs of a material and shading point, splatted
/// into lanes.
struct Terms<S: Simd> {
    s: S,
    p: [S::V; 3],
    ng: Vec3,
    nn: Vec3,
    rv: Vec3,
    alb: [S::V; 3],
    ks: S::V,
    specular: bool,
    exponent: Option<u32>,
    n: f32,
}

impl<S: Simd> Terms<S> {
    #[inline(always)]
    fn new(s: S, m: &Material, sp: &ShadingPoint) -> Self {
        let v = |x: f32| s.splat(x);
        Self {
            s,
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

    /// Gives `sink` `Q` for each block of `S::N` lights from `j` whose
    /// [`LANES`]-block `live` accepts; `FALLOFF` false skips the spot cone
    /// and range window (all 1 for point lights without a range, so the
    /// bits are the same).
    #[inline(always)]
    fn each<const FALLOFF: bool>(
        &self,
        l: &LightArrays,
        live: impl Fn(usize) -> bool,
        sink: &mut impl TermSink<S::V>,
    ) {
        // Not `s`, the name of the loop's irradiance factor.
        let lanes = self.s;
        let v = |x: f32| lanes.splat(x);
        let [px, py, pz] = self.p;
        let (zero, one, pi, big) = (v(0.0), v(1.0), v(PI), v(f32::MAX));
        let dot = |a: Vec3, x: S::V, y: S::V, z: S::V| {
            v(a.x).mul(x).add(v(a.y).mul(y)).add(v(a.z).mul(z))
        };
        for j in (0..l.x.len()).step_by(S::N) {
            if !live(j / LANES) {
                continue;
            }
            let at = |a: &[f32]| lanes.load(&a[j..]);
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
                        lanes.load(&lobe)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrator::light_term;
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
                ("portable", weighted_sum_lanes(Sse, &q, &w)),
                ("fused", light_sum(&material, &sp, &arrays, &w, live)),
                (
                    "fused, every block",
                    light_sum(&material, &sp, &arrays, &w, |_| true),
                ),
                (
                    "fused portable",
                    light_sum_lanes(Sse, &material, &sp, &arrays, &w, live),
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
            ("portable", weighted_sum_lanes(Sse, &q, &w)),
            ("fused", light_sum(&material, &sp, &arrays, &w, |_| true)),
            (
                "scalar",
                weighted_sum_scalar((0..lights.len()).map(|i| (i, q.get(i), w[i]))),
            ),
        ] {
            assert_eq!(bits(got), bits(want), "{path}");
        }
    }
}
