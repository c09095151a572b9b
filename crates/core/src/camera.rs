//! The pinhole camera of `assets/reference/scenes/README.md`.

use glam::Vec3;

use crate::geometry::Ray;

#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub position: Vec3,
    pub look_at: Vec3,
    pub up: Vec3,
    /// Horizontal field of view in degrees.
    pub hfov_deg: f32,
    pub width: u32,
    pub height: u32,
}

/// The camera's basis and image-plane scales, computed once per render.
#[derive(Clone, Copy, Debug)]
pub struct CameraFrame {
    pub origin: Vec3,
    pub f: Vec3,
    pub r: Vec3,
    pub u: Vec3,
    /// `tan(hfov / 2)` and `t * H / W`.
    pub t: f32,
    pub tv: f32,
    pub width: f32,
    pub height: f32,
}

impl Camera {
    pub fn frame(&self) -> CameraFrame {
        // The direction in f64: two far-apart finite points have a finite
        // unit direction even where their f32 difference overflows.
        let f = (self.look_at.as_dvec3() - self.position.as_dvec3())
            .normalize()
            .as_vec3();
        let r = f.cross(self.up).normalize();
        let u = r.cross(f);
        let t = (self.hfov_deg.to_radians() * 0.5).tan();
        CameraFrame {
            origin: self.position,
            f,
            r,
            u,
            t,
            tv: t * self.height as f32 / self.width as f32,
            width: self.width as f32,
            height: self.height as f32,
        }
    }
}

impl CameraFrame {
    /// Camera ray through column `i`, row `j` (0 = top) at sub-pixel offset
    /// `(a, b)` in `[0, 1)^2`; `(0.5, 0.5)` is the pixel centre:
    /// `d = normalize(f + (2(i+a)/W - 1) t r + (1 - 2(j+b)/H) tv u)`.
    #[inline]
    pub fn ray(&self, i: u32, j: u32, a: f32, b: f32) -> Ray {
        let x = 2.0 * (i as f32 + a) / self.width - 1.0;
        let y = 1.0 - 2.0 * (j as f32 + b) / self.height;
        let d = (self.f + self.r * (x * self.t) + self.u * (y * self.tv)).normalize();
        Ray::new(self.origin, d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_pixel_looks_along_f_and_corners_span_the_fov() {
        let cam = Camera {
            position: Vec3::ZERO,
            look_at: -Vec3::Z,
            up: Vec3::Y,
            hfov_deg: 90.0,
            width: 2,
            height: 2,
        };
        let fr = cam.frame();
        assert!((fr.ray(1, 1, 0.0, 0.0).d - -Vec3::Z).length() < 1e-6);
        // Left edge of the image: 45 degrees to the left.
        let d = fr.ray(0, 1, 0.0, 0.0).d;
        assert!((d - Vec3::new(-1.0, 0.0, -1.0).normalize()).length() < 1e-6);
        // Row 0 is the top.
        assert!(fr.ray(1, 0, 0.0, 0.0).d.y > 0.0);
    }
}
