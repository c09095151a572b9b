//! The film: linear RGB in `f32`, and the 8-bit sRGB encoding of the scenes README.

use glam::Vec3;

#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    /// Row-major, row 0 at the top, linear RGB.
    pub pixels: Vec<Vec3>,
}

impl Film {
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            pixels: vec![Vec3::ZERO; width as usize * height as usize],
        }
    }

    pub fn get(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// Interleaved 8-bit sRGB, row-major.
    pub fn to_srgb8(&self) -> Vec<u8> {
        self.pixels
            .iter()
            .flat_map(|p| [p.x, p.y, p.z].map(linear_to_srgb8))
            .collect()
    }
}

/// IEC 61966-2-1 sRGB transfer function of a linear value clamped to [0, 1].
pub fn linear_to_srgb(x: f32) -> f32 {
    let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// Clamp, encode with the sRGB transfer function, quantise to 8 bits.
///
/// Quantisation truncates (`floor(255 s)`): the scenes README's calibration value
/// (linear 0.7958 -> 230, where 255 s = 230.57) is only met that way; rounding to
/// nearest would give 231. See `docs/FORMULAS.md`.
pub fn linear_to_srgb8(x: f32) -> u8 {
    let x = if x.is_nan() {
        0.0
    } else {
        x.clamp(0.0, 1.0) as f64
    };
    let s = if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    };
    // Double precision and a nudge of 1e-9 keep exact codes (1.0 -> 255) exact.
    (s * 255.0 + 1e-9).floor().clamp(0.0, 255.0) as u8
}

/// Inverse of [`linear_to_srgb`].
pub fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.040_45 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_matches_the_calibration_value() {
        // White plane, I = 10 W/sr, 2 m: 10 / (4 pi) = 0.7958 -> 230.
        assert_eq!(linear_to_srgb8(10.0 / (4.0 * std::f32::consts::PI)), 230);
        assert_eq!(linear_to_srgb8(0.0), 0);
        assert_eq!(linear_to_srgb8(1.0), 255);
        assert_eq!(linear_to_srgb8(7.0), 255);
        assert_eq!(linear_to_srgb8(-1.0), 0);
        assert_eq!(linear_to_srgb8(f32::NAN), 0);
        for k in 0..=100 {
            let x = k as f32 / 100.0;
            assert!((srgb_to_linear(linear_to_srgb(x)) - x).abs() < 1e-5);
        }
    }
}
