//! The pinhole camera of `assets/reference/scenes/README.md`.

use glam::Vec3;

use crate::geometry::Ray;

/// A pinhole camera in world space (metres), with square pixels: the
/// horizontal field of view sets the vertical one through the aspect ratio.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// The eye, in world space.
    pub position: Vec3,
    /// A world-space point the camera looks at: the image centre's ray goes
    /// through it. Must differ from `position`.
    pub look_at: Vec3,
    /// Which way is up in the image: need not be perpendicular to the view
    /// direction (only its component across it counts), but must not be
    /// parallel to it.
    pub up: Vec3,
    /// Horizontal field of view in degrees, in `(0, 180)`.
    pub hfov_deg: f32,
    /// Image width in pixels: the one place a render's size is set (CPU and
    /// GPU alike); to render another size, render a copy of the scene whose
    /// camera has it.
    pub width: u32,
    /// Image height in pixels (see `width`).
    pub height: u32,
}

/// The camera's basis and image-plane scales, computed once per render.
#[derive(Clone, Copy, Debug)]
pub struct CameraFrame {
    /// The eye ([`Camera::position`]), where every camera ray starts.
    pub origin: Vec3,
    /// Unit forward vector, towards [`Camera::look_at`].
    pub f: Vec3,
    /// Unit right vector, `normalize(f x up)`: image columns grow along it.
    pub r: Vec3,
    /// Unit up vector of the image plane, `r x f`: image rows grow against it.
    pub u: Vec3,
    /// `tan(hfov / 2)`: the image plane's half width at unit distance.
    pub t: f32,
    /// `t * H / W`: the image plane's half height at unit distance.
    pub tv: f32,
    /// Image width in pixels, as a float for the ray formula.
    pub width: f32,
    /// Image height in pixels, as a float for the ray formula.
    pub height: f32,
}

impl Camera {
    /// The camera's orthonormal basis and image-plane scales, for
    /// [`CameraFrame::ray`]: compute once per image, not per ray.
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
