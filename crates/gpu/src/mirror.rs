//! Rust mirrors of the shaders' pure functions (`shaders/common.wgsl`): the
//! cube-map face convention, the texel a direction falls in, and the bias
//! policy. The renderer builds its views with them, and the tests use them to
//! say where a depth map samples the scene.

use glam::Vec3;

/// Bias policy: a depth map stores a surface's distance plus
/// `texel * (BIAS_SLOPE * min(tan theta, BIAS_TAN_MAX) + BIAS_CONST)`, where
/// `texel` is the world size of a texel at that distance (`2 d / res` on a
/// cube face, the texel's size on an orthographic map) and `theta` the angle
/// between the surface's normal and the direction to the light.
///
/// A point of a lit surface sits at most half a texel's diagonal (`sqrt(2) d /
/// res` sideways) from where its texel sampled the surface, where the
/// surface's distance differs by at most that times `tan theta`; the bias is
/// `2 d / res * tan theta`, so lit surfaces do not shadow themselves up to
/// `theta = atan(BIAS_TAN_MAX)` (84 degrees), where Lambert's term is below
/// 0.1 anyway. `BIAS_CONST` covers rounding. The price is light leaking
/// through the same distance behind an occluder.
pub const BIAS_SLOPE: f32 = 1.0;
pub const BIAS_CONST: f32 = 0.1;
pub const BIAS_TAN_MAX: f32 = 10.0;

/// `depth_bias` of the shaders.
pub fn depth_bias(texel: f32, cos_theta: f32) -> f32 {
    let c = cos_theta.abs().max(1e-6);
    let tan_theta = (1.0 - c * c).max(0.0).sqrt() / c;
    texel * (BIAS_SLOPE * tan_theta.min(BIAS_TAN_MAX) + BIAS_CONST)
}

/// Forward, right and up of cube face `f`: +x, -x, +y, -y, +z, -z forward;
/// right the next axis; up = forward x right.
pub fn face_basis(f: u32) -> (Vec3, Vec3, Vec3) {
    let axis = (f / 2) as usize;
    let mut fwd = Vec3::ZERO;
    fwd[axis] = if f & 1 == 1 { -1.0 } else { 1.0 };
    let mut right = Vec3::ZERO;
    right[(axis + 1) % 3] = 1.0;
    (fwd, right, fwd.cross(right))
}

/// The texel `(x, y, face)` of a cube map of resolution `res` that the
/// direction `d` (not zero) falls in; row 0 is the top (NDC y = 1).
pub fn cube_texel(d: Vec3, res: u32) -> (u32, u32, u32) {
    let a = d.abs();
    let axis = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    let f = axis * 2 + (d[axis as usize] < 0.0) as u32;
    let (fwd, right, up) = face_basis(f);
    let w = d.dot(fwd);
    let (u, v) = (d.dot(right) / w, d.dot(up) / w);
    let n = res as f32;
    let tx = ((u * 0.5 + 0.5) * n).floor().clamp(0.0, n - 1.0) as u32;
    let ty = ((0.5 - v * 0.5) * n).floor().clamp(0.0, n - 1.0) as u32;
    (tx, ty, f)
}

/// The unit direction through the centre of texel `(x, y)` of face `f`: the
/// ray along which the rasteriser sampled that texel.
pub fn texel_direction(x: u32, y: u32, f: u32, res: u32) -> Vec3 {
    let (fwd, right, up) = face_basis(f);
    let n = res as f32;
    let u = (x as f32 + 0.5) / n * 2.0 - 1.0;
    let v = 1.0 - (y as f32 + 0.5) / n * 2.0;
    (fwd + right * u + up * v).normalize()
}

/// The world size of a cube-map texel at distance `d`: `2 d / res`.
pub fn cube_texel_size(d: f32, res: u32) -> f32 {
    2.0 * d / res as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faces_are_orthonormal_and_texel_centres_map_back_to_their_texel() {
        for f in 0..6 {
            let (fwd, right, up) = face_basis(f);
            assert_eq!(fwd.cross(right), up);
            assert_eq!(fwd.dot(right), 0.0);
            for (x, y) in [(0, 0), (3, 7), (15, 15), (8, 0)] {
                let d = texel_direction(x, y, f, 16);
                assert_eq!(cube_texel(d, 16), (x, y, f), "face {f}");
            }
        }
        // Row 0 is the top of the face: up is positive there.
        let d = texel_direction(5, 0, 0, 16);
        assert!(d.dot(face_basis(0).2) > 0.0);
    }

    #[test]
    fn bias_grows_with_the_slope_and_is_capped() {
        assert!((depth_bias(1.0, 1.0) - BIAS_CONST).abs() < 1e-6);
        let at45 = depth_bias(1.0, std::f32::consts::FRAC_1_SQRT_2);
        assert!((at45 - (1.0 + BIAS_CONST)).abs() < 1e-4);
        assert_eq!(depth_bias(1.0, 0.0), BIAS_TAN_MAX + BIAS_CONST);
        assert_eq!(depth_bias(2.0, -1.0), depth_bias(2.0, 1.0));
    }
}
