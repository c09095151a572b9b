//! The shadow cache: what blocked a light's last segments, tried first.

use crate::geometry::Ray;

/// What blocked the last segments of one light, for
/// [`Accelerator::occluded_hinted`](super::Accelerator::occluded_hinted): two items of the structure, the most
/// recent first (a building's walls and its trim take turns), tried only
/// while the light's segments are being blocked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShadowHint {
    pub(super) first: u32,
    pub(super) second: u32,
    /// Whether the last segment was blocked.
    pub(super) armed: bool,
}

/// Whether [`Accelerator::occluded_hinted`](super::Accelerator::occluded_hinted) may try a hint for `ray`: then
/// a box that passes the box test lies only inside boxes that pass it too,
/// so a hinted item is one that traversal reaches. That needs a finite
/// origin and every reciprocal of the direction finite and non-zero: with a
/// component of 0 (or subnormal) the reciprocal is infinite, a plane through
/// the origin gives `0 * inf = NaN`, and the box test drops that plane and
/// the one before it in its chain, so a box can pass where the box holding
/// it fails. (Found by a review's fuzzing: 9 hinted answers in 1.5e8 that
/// traversal did not give, all with a zero direction component.)
#[inline(always)]
pub(super) fn hints_apply(ray: &Ray) -> bool {
    let ok = |v: f32| (f32::MIN_POSITIVE..=f32::MAX).contains(&v.abs());
    ok(ray.d.x) && ok(ray.d.y) && ok(ray.d.z) && ray.o.is_finite()
}

impl ShadowHint {
    /// A hint naming top-level item `item`, ready to be tried: for tests
    /// that aim a hint at every item in turn.
    #[doc(hidden)]
    pub fn naming(item: u32) -> Self {
        Self {
            first: item,
            second: NO_HINT,
            armed: true,
        }
    }

    /// The top-level item that blocked the most recent blocked segment.
    pub fn blocker(&self) -> Option<u32> {
        (self.first != NO_HINT).then_some(self.first)
    }
}

/// A hint that names nothing.
pub(super) const NO_HINT: u32 = u32::MAX;

impl Default for ShadowHint {
    fn default() -> Self {
        Self {
            first: NO_HINT,
            second: NO_HINT,
            armed: false,
        }
    }
}
