//! Minimal 4-wide (SSE) and 8-wide (AVX) `f32` vectors for BVH node and triangle tests
//! and for the light terms of a shading point.
//!
//! On x86_64 the 4 lanes wrap SSE2 (part of the x86_64 baseline, so no runtime
//! detection is needed); elsewhere they fall back to plain arrays, which LLVM
//! vectorises well. The 8 lanes wrap AVX and exist only behind the runtime
//! check: their vectors are made through an `Avx2` proof that only
//! `Avx2::detect` returns, and `simd_dispatch!` writes the one pattern
//! that uses it (a generic body run with AVX2 where the CPU has it, inlined
//! into a `target_feature` function, else with SSE). Only the handful of
//! operations that traversal and shading need exist.

#[cfg(target_arch = "x86_64")]
mod imp {
    use std::arch::x86_64::*;

    /// Four `f32` lanes.
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub struct F32x4(pub(crate) __m128);

    impl F32x4 {
        /// All four lanes `v`.
        #[inline(always)]
        pub fn splat(v: f32) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline.
            unsafe { Self(_mm_set1_ps(v)) }
        }
        /// The lanes `a[0], ..., a[3]`.
        #[inline(always)]
        pub fn from_array(a: [f32; 4]) -> Self {
            // SAFETY: unaligned load from a stack array of four floats.
            unsafe { Self(_mm_loadu_ps(a.as_ptr())) }
        }
        /// The four floats at `a`.
        #[inline(always)]
        pub fn load(a: &[f32; 4]) -> Self {
            // SAFETY: `a` points at four valid floats.
            unsafe { Self(_mm_loadu_ps(a.as_ptr())) }
        }
        /// Loads the first four floats of `a` (panics if it is shorter).
        #[inline(always)]
        pub fn load_slice(a: &[f32]) -> Self {
            assert!(a.len() >= 4);
            // SAFETY: checked above that four floats are readable.
            unsafe { Self(_mm_loadu_ps(a.as_ptr())) }
        }
        /// Stores into the first four floats of `a` (panics if it is shorter).
        #[inline(always)]
        pub fn store_slice(self, a: &mut [f32]) {
            assert!(a.len() >= 4);
            // SAFETY: checked above that four floats are writable.
            unsafe { _mm_storeu_ps(a.as_mut_ptr(), self.0) }
        }
        /// The lanes as an array.
        #[inline(always)]
        pub fn to_array(self) -> [f32; 4] {
            let mut out = [0.0f32; 4];
            // SAFETY: `out` has room for four floats.
            unsafe { _mm_storeu_ps(out.as_mut_ptr(), self.0) };
            out
        }
        /// Lane-wise minimum; returns `b` where either lane is NaN.
        #[inline(always)]
        pub fn min(self, b: Self) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { Self(_mm_min_ps(self.0, b.0)) }
        }
        /// Lane-wise maximum; returns `b` where either lane is NaN.
        #[inline(always)]
        pub fn max(self, b: Self) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { Self(_mm_max_ps(self.0, b.0)) }
        }
        /// Bit mask of the lanes where `self <= b` (bit k for lane k).
        #[inline(always)]
        pub fn le_mask(self, b: Self) -> u32 {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { _mm_movemask_ps(_mm_cmple_ps(self.0, b.0)) as u32 }
        }
        /// Bit mask of the lanes where `self < b`.
        #[inline(always)]
        pub fn lt_mask(self, b: Self) -> u32 {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { _mm_movemask_ps(_mm_cmplt_ps(self.0, b.0)) as u32 }
        }
        /// Bit mask of the lanes where `self > b`.
        #[inline(always)]
        pub fn gt_mask(self, b: Self) -> u32 {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { _mm_movemask_ps(_mm_cmpgt_ps(self.0, b.0)) as u32 }
        }
        /// Bit mask of the lanes where `self == b`.
        #[inline(always)]
        pub fn eq_mask(self, b: Self) -> u32 {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { _mm_movemask_ps(_mm_cmpeq_ps(self.0, b.0)) as u32 }
        }
        /// Bit mask of the lanes whose sign bit is set.
        #[inline(always)]
        pub fn sign_mask(self) -> u32 {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { _mm_movemask_ps(self.0) as u32 }
        }
        /// Lane-wise `self ^ b` on the bit patterns (used to flip signs).
        #[inline(always)]
        pub fn xor(self, b: Self) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { Self(_mm_xor_ps(self.0, b.0)) }
        }
        /// Keeps only the sign bits.
        #[inline(always)]
        pub fn sign_bits(self) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { Self(_mm_and_ps(self.0, _mm_set1_ps(-0.0))) }
        }
        /// Absolute value.
        #[inline(always)]
        pub fn abs(self) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { Self(_mm_andnot_ps(_mm_set1_ps(-0.0), self.0)) }
        }
        /// Lane-wise square root (correctly rounded, as `f32::sqrt`).
        #[inline(always)]
        pub fn sqrt(self) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { Self(_mm_sqrt_ps(self.0)) }
        }
        /// All ones in the lanes where `self > b` (false for NaN), else 0.
        #[inline(always)]
        pub fn gt(self, b: Self) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { Self(_mm_cmpgt_ps(self.0, b.0)) }
        }
        /// All ones in the lanes where `self != b` (true for NaN, as `!=`).
        #[inline(always)]
        pub fn ne(self, b: Self) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { Self(_mm_cmpneq_ps(self.0, b.0)) }
        }
        /// Lane-wise `self & b` on the bit patterns.
        #[inline(always)]
        pub fn and(self, b: Self) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { Self(_mm_and_ps(self.0, b.0)) }
        }
        /// `a` in the lanes where the mask `self` (from `gt`, `ne`) is set,
        /// else `b`.
        #[inline(always)]
        pub fn select(self, a: Self, b: Self) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe {
                Self(_mm_or_ps(
                    _mm_and_ps(self.0, a.0),
                    _mm_andnot_ps(self.0, b.0),
                ))
            }
        }
    }

    impl std::ops::Add for F32x4 {
        type Output = Self;
        #[inline(always)]
        fn add(self, b: Self) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { Self(_mm_add_ps(self.0, b.0)) }
        }
    }
    impl std::ops::Sub for F32x4 {
        type Output = Self;
        #[inline(always)]
        fn sub(self, b: Self) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { Self(_mm_sub_ps(self.0, b.0)) }
        }
    }
    impl std::ops::Mul for F32x4 {
        type Output = Self;
        #[inline(always)]
        fn mul(self, b: Self) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { Self(_mm_mul_ps(self.0, b.0)) }
        }
    }
    impl std::ops::Div for F32x4 {
        type Output = Self;
        #[inline(always)]
        fn div(self, b: Self) -> Self {
            // SAFETY: SSE2 is part of the x86_64 baseline; no memory is touched.
            unsafe { Self(_mm_div_ps(self.0, b.0)) }
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod imp {
    /// Four `f32` lanes (portable fallback).
    #[derive(Clone, Copy, Debug)]
    #[repr(C, align(16))]
    pub struct F32x4(pub(crate) [f32; 4]);

    #[inline(always)]
    fn mask(f: impl Fn(usize) -> bool) -> u32 {
        (f(0) as u32) | ((f(1) as u32) << 1) | ((f(2) as u32) << 2) | ((f(3) as u32) << 3)
    }

    impl F32x4 {
        /// All four lanes `v`.
        #[inline(always)]
        pub fn splat(v: f32) -> Self {
            Self([v; 4])
        }
        /// The lanes `a[0], ..., a[3]`.
        #[inline(always)]
        pub fn from_array(a: [f32; 4]) -> Self {
            Self(a)
        }
        /// The four floats at `a`.
        #[inline(always)]
        pub fn load(a: &[f32; 4]) -> Self {
            Self(*a)
        }
        #[inline(always)]
        pub fn load_slice(a: &[f32]) -> Self {
            Self([a[0], a[1], a[2], a[3]])
        }
        #[inline(always)]
        pub fn store_slice(self, a: &mut [f32]) {
            a[..4].copy_from_slice(&self.0);
        }
        /// The lanes as an array.
        #[inline(always)]
        pub fn to_array(self) -> [f32; 4] {
            self.0
        }
        #[inline(always)]
        pub fn min(self, b: Self) -> Self {
            Self(std::array::from_fn(|k| {
                if self.0[k] < b.0[k] {
                    self.0[k]
                } else {
                    b.0[k]
                }
            }))
        }
        #[inline(always)]
        pub fn max(self, b: Self) -> Self {
            Self(std::array::from_fn(|k| {
                if self.0[k] > b.0[k] {
                    self.0[k]
                } else {
                    b.0[k]
                }
            }))
        }
        #[inline(always)]
        pub fn le_mask(self, b: Self) -> u32 {
            mask(|k| self.0[k] <= b.0[k])
        }
        #[inline(always)]
        pub fn lt_mask(self, b: Self) -> u32 {
            mask(|k| self.0[k] < b.0[k])
        }
        #[inline(always)]
        pub fn gt_mask(self, b: Self) -> u32 {
            mask(|k| self.0[k] > b.0[k])
        }
        #[inline(always)]
        pub fn eq_mask(self, b: Self) -> u32 {
            mask(|k| self.0[k] == b.0[k])
        }
        #[inline(always)]
        pub fn sign_mask(self) -> u32 {
            mask(|k| self.0[k].is_sign_negative())
        }
        #[inline(always)]
        pub fn xor(self, b: Self) -> Self {
            Self(std::array::from_fn(|k| {
                f32::from_bits(self.0[k].to_bits() ^ b.0[k].to_bits())
            }))
        }
        #[inline(always)]
        pub fn sign_bits(self) -> Self {
            Self(std::array::from_fn(|k| {
                f32::from_bits(self.0[k].to_bits() & 0x8000_0000)
            }))
        }
        #[inline(always)]
        pub fn abs(self) -> Self {
            Self(std::array::from_fn(|k| self.0[k].abs()))
        }
        #[inline(always)]
        pub fn sqrt(self) -> Self {
            Self(self.0.map(f32::sqrt))
        }
        #[inline(always)]
        fn bits(f: impl Fn(usize) -> bool) -> Self {
            Self(std::array::from_fn(|k| {
                f32::from_bits(if f(k) { !0 } else { 0 })
            }))
        }
        #[inline(always)]
        pub fn gt(self, b: Self) -> Self {
            Self::bits(|k| self.0[k] > b.0[k])
        }
        #[inline(always)]
        pub fn ne(self, b: Self) -> Self {
            Self::bits(|k| self.0[k] != b.0[k])
        }
        #[inline(always)]
        pub fn and(self, b: Self) -> Self {
            Self(std::array::from_fn(|k| {
                f32::from_bits(self.0[k].to_bits() & b.0[k].to_bits())
            }))
        }
        #[inline(always)]
        pub fn select(self, a: Self, b: Self) -> Self {
            Self(std::array::from_fn(|k| {
                if self.0[k].to_bits() != 0 {
                    a.0[k]
                } else {
                    b.0[k]
                }
            }))
        }
    }

    impl std::ops::Add for F32x4 {
        type Output = Self;
        #[inline(always)]
        fn add(self, b: Self) -> Self {
            Self(std::array::from_fn(|k| self.0[k] + b.0[k]))
        }
    }
    impl std::ops::Sub for F32x4 {
        type Output = Self;
        #[inline(always)]
        fn sub(self, b: Self) -> Self {
            Self(std::array::from_fn(|k| self.0[k] - b.0[k]))
        }
    }
    impl std::ops::Mul for F32x4 {
        type Output = Self;
        #[inline(always)]
        fn mul(self, b: Self) -> Self {
            Self(std::array::from_fn(|k| self.0[k] * b.0[k]))
        }
    }
    impl std::ops::Div for F32x4 {
        type Output = Self;
        #[inline(always)]
        fn div(self, b: Self) -> Self {
            Self(std::array::from_fn(|k| self.0[k] / b.0[k]))
        }
    }
}

pub use imp::F32x4;

/// Eight `f32` lanes on AVX, for 8-wide node, triangle and light tests.
///
/// Its methods are safe functions that run AVX instructions, which is sound
/// only because a value of it exists only on a CPU with AVX2: the field is
/// private to this module, and the one way to fill it is through an
/// [`Avx2`] proof ([`Simd::splat`], [`Simd::load`]), which only
/// [`Avx2::detect`] makes, after the runtime check. Every other method makes
/// its result from an `F32x8` it was given, so it inherits that proof.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub(crate) struct F32x8(std::arch::x86_64::__m256);

/// The operations on vectors that exist, over 4 or 8 lanes, so that one generic
/// test serves SSE and AVX. Making a vector from floats belongs to [`Simd`],
/// which needs the lane set's proof; these only use vectors already made, so
/// they need none.
pub(crate) trait Lanes: Copy {
    const N: usize;
    /// `v` in every lane, a vector of the same set as `self`.
    fn splat_like(self, v: f32) -> Self;
    /// Stores into the first `N` floats of `a` (panics if it is shorter).
    fn store(self, a: &mut [f32]);
    fn add(self, b: Self) -> Self;
    fn sub(self, b: Self) -> Self;
    fn mul(self, b: Self) -> Self;
    fn xor(self, b: Self) -> Self;
    fn abs(self) -> Self;
    fn sign_bits(self) -> Self;
    fn lt_mask(self, b: Self) -> u32;
    fn gt_mask(self, b: Self) -> u32;
    fn eq_mask(self, b: Self) -> u32;
    fn le_mask(self, b: Self) -> u32;
    /// Returns `b` where either lane is NaN (SSE's rule, which the box tests rely on).
    fn min(self, b: Self) -> Self;
    /// Returns `b` where either lane is NaN.
    fn max(self, b: Self) -> Self;
    fn div(self, b: Self) -> Self;
    fn sqrt(self) -> Self;
    /// All ones in the lanes where `self > b` (false for NaN), else 0.
    fn gt(self, b: Self) -> Self;
    /// All ones in the lanes where `self != b` (true for NaN).
    fn ne(self, b: Self) -> Self;
    fn and(self, b: Self) -> Self;
    /// `a` where the mask `self` is set, else `b`.
    fn select(self, a: Self, b: Self) -> Self;
}

/// A set of lanes that this CPU runs: a zero-sized value whose existence
/// proves it, and the constructors of its vectors. Generic code takes one
/// (`s: S`) and makes its vectors with `s.splat(x)` and `s.load(a)`; the
/// dispatch of [`simd_dispatch!`] hands it [`Avx2`] or [`Sse`].
pub(crate) trait Simd: Copy {
    /// The vector of this set.
    type V: Lanes;
    /// Lanes per vector (`Self::V::N`).
    const N: usize;
    /// `v` in every lane.
    fn splat(self, v: f32) -> Self::V;
    /// Loads the first `N` floats of `a` (panics if it is shorter).
    fn load(self, a: &[f32]) -> Self::V;
}

/// The 4 lanes of [`F32x4`] that every CPU runs (SSE2, part of the x86_64
/// baseline; plain arrays elsewhere), so anyone may make one.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Sse;

impl Simd for Sse {
    type V = F32x4;
    const N: usize = 4;
    #[inline(always)]
    fn splat(self, v: f32) -> F32x4 {
        F32x4::splat(v)
    }
    #[inline(always)]
    fn load(self, a: &[f32]) -> F32x4 {
        F32x4::load_slice(a)
    }
}

/// The proof that this CPU has AVX2, and so the 8 lanes of [`F32x8`]. The
/// private field keeps anyone outside this module from making one; only
/// [`Avx2::detect`] does, after the runtime check. A function that holds an
/// `Avx2` may therefore run AVX2 code, and [`simd_dispatch!`]'s
/// `target_feature` twins take one for that reason.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx2(());

#[cfg(target_arch = "x86_64")]
impl Avx2 {
    /// The proof, where this CPU has AVX2 (checked once, then cached by std).
    #[inline(always)]
    pub(crate) fn detect() -> Option<Self> {
        std::arch::is_x86_feature_detected!("avx2").then_some(Self(()))
    }
}

#[cfg(target_arch = "x86_64")]
impl Simd for Avx2 {
    type V = F32x8;
    const N: usize = 8;
    #[inline(always)]
    fn splat(self, v: f32) -> F32x8 {
        // SAFETY: `self` proves that the CPU has AVX2 (see `Avx2`).
        unsafe { F32x8(std::arch::x86_64::_mm256_set1_ps(v)) }
    }
    #[inline(always)]
    fn load(self, a: &[f32]) -> F32x8 {
        assert!(a.len() >= 8);
        // SAFETY: `self` proves that the CPU has AVX2, and checked above that
        // eight floats are readable.
        unsafe { F32x8(std::arch::x86_64::_mm256_loadu_ps(a.as_ptr())) }
    }
}

/// Defines `$name`, which runs the generic body `$body` (a function or a
/// `&self` method taking a lane set `s: S` where `S: Simd` before its other
/// arguments) with [`Avx2`] where the CPU has it, else with [`Sse`]; and
/// `$avx`, the `#[target_feature(enable = "avx2")]` function in which the
/// whole body is inlined as AVX code (so the body and what it calls must be
/// `#[inline(always)]`). Both lane sets compute the same operations in the
/// same order, so results do not depend on the CPU.
///
/// ```text
/// simd_dispatch!(pub fn sum / sum_avx2(xs: &[f32]) -> f32 => sum_lanes);
/// simd_dispatch!(fn occluded / occluded_avx2(&self, ray: &Ray, t_max: f32) -> bool => occluded_with);
/// ```
macro_rules! simd_dispatch {
    (
        $(#[$attr:meta])*
        $vis:vis fn $name:ident / $avx:ident (&self $(, $arg:ident: $ty:ty)* $(,)?)
            $(-> $ret:ty)? => $body:ident
    ) => {
        $(#[$attr])*
        #[inline]
        $vis fn $name(&self $(, $arg: $ty)*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            if let Some(s) = $crate::simd::Avx2::detect() {
                // SAFETY: `s` is an `Avx2`, made only by `Avx2::detect` after
                // it found AVX2 on this CPU: `$avx`'s one requirement.
                return unsafe { self.$avx(s $(, $arg)*) };
            }
            self.$body($crate::simd::Sse $(, $arg)*)
        }

        #[doc = concat!("`", stringify!($name), "` with AVX2, for the proof `s` that the CPU has it.")]
        ///
        /// # Safety
        ///
        /// The CPU must support AVX2, as `s` proves it does.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        unsafe fn $avx(&self, s: $crate::simd::Avx2 $(, $arg: $ty)*) $(-> $ret)? {
            self.$body(s $(, $arg)*)
        }
    };
    (
        $(#[$attr:meta])*
        $vis:vis fn $name:ident / $avx:ident ($($arg:ident: $ty:ty),* $(,)?)
            $(-> $ret:ty)? => $body:ident
    ) => {
        $(#[$attr])*
        #[inline]
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            if let Some(s) = $crate::simd::Avx2::detect() {
                // SAFETY: `s` is an `Avx2`, made only by `Avx2::detect` after
                // it found AVX2 on this CPU: `$avx`'s one requirement.
                return unsafe { $avx(s $(, $arg)*) };
            }
            $body($crate::simd::Sse $(, $arg)*)
        }

        #[doc = concat!("`", stringify!($name), "` with AVX2, for the proof `s` that the CPU has it.")]
        ///
        /// # Safety
        ///
        /// The CPU must support AVX2, as `s` proves it does.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        unsafe fn $avx(s: $crate::simd::Avx2 $(, $arg: $ty)*) $(-> $ret)? {
            $body(s $(, $arg)*)
        }
    };
}
pub(crate) use simd_dispatch;

impl Lanes for F32x4 {
    const N: usize = 4;
    #[inline(always)]
    fn splat_like(self, v: f32) -> Self {
        F32x4::splat(v)
    }
    #[inline(always)]
    fn store(self, a: &mut [f32]) {
        self.store_slice(a)
    }
    #[inline(always)]
    fn add(self, b: Self) -> Self {
        self + b
    }
    #[inline(always)]
    fn sub(self, b: Self) -> Self {
        self - b
    }
    #[inline(always)]
    fn mul(self, b: Self) -> Self {
        self * b
    }
    #[inline(always)]
    fn xor(self, b: Self) -> Self {
        F32x4::xor(self, b)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F32x4::abs(self)
    }
    #[inline(always)]
    fn sign_bits(self) -> Self {
        F32x4::sign_bits(self)
    }
    #[inline(always)]
    fn lt_mask(self, b: Self) -> u32 {
        F32x4::lt_mask(self, b)
    }
    #[inline(always)]
    fn gt_mask(self, b: Self) -> u32 {
        F32x4::gt_mask(self, b)
    }
    #[inline(always)]
    fn eq_mask(self, b: Self) -> u32 {
        F32x4::eq_mask(self, b)
    }
    #[inline(always)]
    fn le_mask(self, b: Self) -> u32 {
        F32x4::le_mask(self, b)
    }
    #[inline(always)]
    fn min(self, b: Self) -> Self {
        F32x4::min(self, b)
    }
    #[inline(always)]
    fn max(self, b: Self) -> Self {
        F32x4::max(self, b)
    }
    #[inline(always)]
    fn div(self, b: Self) -> Self {
        self / b
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        F32x4::sqrt(self)
    }
    #[inline(always)]
    fn gt(self, b: Self) -> Self {
        F32x4::gt(self, b)
    }
    #[inline(always)]
    fn ne(self, b: Self) -> Self {
        F32x4::ne(self, b)
    }
    #[inline(always)]
    fn and(self, b: Self) -> Self {
        F32x4::and(self, b)
    }
    #[inline(always)]
    fn select(self, a: Self, b: Self) -> Self {
        F32x4::select(self, a, b)
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unused_unsafe)]
impl Lanes for F32x8 {
    const N: usize = 8;
    #[inline(always)]
    fn splat_like(self, v: f32) -> Self {
        // SAFETY: `self` exists, so the CPU has AVX2.
        unsafe { Self(std::arch::x86_64::_mm256_set1_ps(v)) }
    }
    #[inline(always)]
    fn store(self, a: &mut [f32]) {
        assert!(a.len() >= 8);
        // SAFETY: `self` exists, so the CPU has AVX2; checked above that
        // eight floats are writable.
        unsafe { std::arch::x86_64::_mm256_storeu_ps(a.as_mut_ptr(), self.0) }
    }
    #[inline(always)]
    fn add(self, b: Self) -> Self {
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { Self(std::arch::x86_64::_mm256_add_ps(self.0, b.0)) }
    }
    #[inline(always)]
    fn sub(self, b: Self) -> Self {
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { Self(std::arch::x86_64::_mm256_sub_ps(self.0, b.0)) }
    }
    #[inline(always)]
    fn mul(self, b: Self) -> Self {
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { Self(std::arch::x86_64::_mm256_mul_ps(self.0, b.0)) }
    }
    #[inline(always)]
    fn xor(self, b: Self) -> Self {
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { Self(std::arch::x86_64::_mm256_xor_ps(self.0, b.0)) }
    }
    #[inline(always)]
    fn abs(self) -> Self {
        use std::arch::x86_64::*;
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { Self(_mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0)) }
    }
    #[inline(always)]
    fn sign_bits(self) -> Self {
        use std::arch::x86_64::*;
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { Self(_mm256_and_ps(self.0, _mm256_set1_ps(-0.0))) }
    }
    #[inline(always)]
    fn lt_mask(self, b: Self) -> u32 {
        use std::arch::x86_64::*;
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(self.0, b.0)) as u32 }
    }
    #[inline(always)]
    fn gt_mask(self, b: Self) -> u32 {
        use std::arch::x86_64::*;
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(self.0, b.0)) as u32 }
    }
    #[inline(always)]
    fn eq_mask(self, b: Self) -> u32 {
        use std::arch::x86_64::*;
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(self.0, b.0)) as u32 }
    }
    #[inline(always)]
    fn le_mask(self, b: Self) -> u32 {
        use std::arch::x86_64::*;
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(self.0, b.0)) as u32 }
    }
    #[inline(always)]
    fn min(self, b: Self) -> Self {
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { Self(std::arch::x86_64::_mm256_min_ps(self.0, b.0)) }
    }
    #[inline(always)]
    fn max(self, b: Self) -> Self {
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { Self(std::arch::x86_64::_mm256_max_ps(self.0, b.0)) }
    }
    #[inline(always)]
    fn div(self, b: Self) -> Self {
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { Self(std::arch::x86_64::_mm256_div_ps(self.0, b.0)) }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { Self(std::arch::x86_64::_mm256_sqrt_ps(self.0)) }
    }
    #[inline(always)]
    fn gt(self, b: Self) -> Self {
        use std::arch::x86_64::*;
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { Self(_mm256_cmp_ps::<_CMP_GT_OQ>(self.0, b.0)) }
    }
    #[inline(always)]
    fn ne(self, b: Self) -> Self {
        use std::arch::x86_64::*;
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { Self(_mm256_cmp_ps::<_CMP_NEQ_UQ>(self.0, b.0)) }
    }
    #[inline(always)]
    fn and(self, b: Self) -> Self {
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { Self(std::arch::x86_64::_mm256_and_ps(self.0, b.0)) }
    }
    #[inline(always)]
    fn select(self, a: Self, b: Self) -> Self {
        // SAFETY: `self` exists, so the CPU has AVX2; no memory is touched.
        unsafe { Self(std::arch::x86_64::_mm256_blendv_ps(b.0, a.0, self.0)) }
    }
}

/// Hints the CPU to start loading `bytes` bytes at `p` into cache. Never faults.
#[inline(always)]
pub fn prefetch(p: *const u8, bytes: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        let mut off = 0;
        while off < bytes {
            // SAFETY: prefetch is a hint and never faults, whatever the address.
            unsafe {
                std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                    p.wrapping_add(off) as *const i8,
                )
            };
            off += 64;
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (p, bytes);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_and_masks() {
        let a = F32x4::from_array([1.0, -2.0, 3.0, f32::NAN]);
        let b = F32x4::splat(2.0);
        assert_eq!(a.le_mask(b), 0b0011);
        assert_eq!(a.lt_mask(b), 0b0011);
        assert_eq!(a.gt_mask(b), 0b0100);
        assert_eq!(a.sign_mask() & 0b0111, 0b0010);
        let m = a.min(b).to_array();
        assert_eq!(&m[..3], &[1.0, -2.0, 2.0]);
        // NaN lanes return the second operand, as SSE does.
        assert_eq!(m[3], 2.0);
        assert_eq!((a * b + b - b).to_array()[2], 6.0);
        assert_eq!(a.abs().to_array()[1], 2.0);
        assert_eq!(a.xor(F32x4::splat(-0.0)).to_array()[0], -1.0);
        assert_eq!(
            F32x4::splat(-3.0).sign_bits().to_array()[0].to_bits(),
            0x8000_0000
        );
    }
}
