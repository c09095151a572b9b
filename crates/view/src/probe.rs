//! The light mesh at one pixel, made visible: the shading point the pixel's
//! primary ray hits, the light points that steps 1 and 2 choose for it (the
//! lattice points of its level within the interpolation radius, on the
//! side its normal faces), and each one's mask bit for one light, so that
//! formula (2)'s share for that light, `c_i / m`, can be read off the
//! picture. The window draws it under the cursor (docs/VIEW.md).
//!
//! The bits are traced here (`LightMesh::evaluate`), not read from a
//! render's storage, so a probe needs only the scene, its acceleration
//! structure and a light mesh over it (whose storage may be empty).

use lightmesh_core::accel::{Accelerator, SceneAccel, surface_at};
use lightmesh_core::camera::Camera;
use lightmesh_core::glam::Vec3;
use lightmesh_core::lightmesh::{Candidate, Level, LightMesh};
use lightmesh_core::scene::Scene;

use crate::pick::primary_ray;

/// What the light mesh does at one shading point.
#[derive(Clone, Debug, PartialEq)]
pub struct Probe {
    /// The shading point `P` (world space).
    pub point: Vec3,
    /// Its geometric normal, facing the camera.
    pub normal: Vec3,
    /// The lattice step `h` of the level at `P`.
    pub step: f32,
    /// The interpolation radius `r` of that level.
    pub radius: f32,
    /// The light whose bits [`ProbePoint::sees`] holds.
    pub light: usize,
    /// The candidates of steps 1 and 2, in the mesh's order.
    pub points: Vec<ProbePoint>,
}

/// One candidate light point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProbePoint {
    /// Its position `x_k`.
    pub x: Vec3,
    /// Its mask bit `N^{x_k}(light)`: whether the light is seen from it.
    pub sees: bool,
}

impl Probe {
    /// How many candidates see the light (`c_i` of formula (2)).
    pub fn seeing(&self) -> usize {
        self.points.iter().filter(|p| p.sees).count()
    }

    /// Formula (2)'s weight of the light at `P`, `c_i / m` (0 without
    /// candidates: the renderer then falls back to a shadow ray).
    pub fn share(&self) -> f32 {
        if self.points.is_empty() {
            0.0
        } else {
            self.seeing() as f32 / self.points.len() as f32
        }
    }
}

/// The probe at pixel coordinates `(x, y)` of `camera` (the one the image
/// was rendered through, which may not be the scene's) for light `light`:
/// `None` where the ray hits nothing, `P` lies outside every level of the
/// mesh, or there is no such light.
pub fn probe(
    scene: &Scene,
    camera: &Camera,
    accel: &SceneAccel,
    mesh: &LightMesh,
    x: f32,
    y: f32,
    light: usize,
) -> Option<Probe> {
    if light >= scene.lights.len() || light >= mesh.lights() {
        return None;
    }
    let mut candidates: Vec<Candidate> = Vec::new();
    let (point, normal, level) = steps_1_2(scene, camera, accel, mesh, x, y, &mut candidates)?;
    let points = candidates
        .iter()
        .map(|c| ProbePoint {
            x: c.x,
            sees: mesh.evaluate(c.x, accel)[light / 64] >> (light % 64) & 1 == 1,
        })
        .collect();
    Some(Probe {
        point,
        normal,
        step: level.params.step,
        radius: level.params.radius,
        light,
        points,
    })
}

/// How many light points steps 1 and 2 choose at pixel `(x, y)` (`m` of
/// formula (2)): the window's heat map. `None` where [`probe`] has none.
pub fn candidates(
    scene: &Scene,
    camera: &Camera,
    accel: &SceneAccel,
    mesh: &LightMesh,
    x: f32,
    y: f32,
    out: &mut Vec<Candidate>,
) -> Option<usize> {
    out.clear();
    steps_1_2(scene, camera, accel, mesh, x, y, out).map(|_| out.len())
}

/// The shading point at pixel `(x, y)`, its normal facing the camera and
/// its level, with steps 1-2's candidates appended to `out`.
fn steps_1_2<'m>(
    scene: &Scene,
    camera: &Camera,
    accel: &SceneAccel,
    mesh: &'m LightMesh,
    x: f32,
    y: f32,
    out: &mut Vec<Candidate>,
) -> Option<(Vec3, Vec3, &'m Level)> {
    let ray = primary_ray(camera, x, y)?;
    let hit = accel.intersect(&ray, f32::INFINITY)?;
    let surface = surface_at(scene, &accel.placement(hit.instance), &hit, &ray);
    let normal = if surface.n_geom.dot(ray.d) > 0.0 {
        -surface.n_geom
    } else {
        surface.n_geom
    };
    let level = mesh.level_at(surface.p)?;
    mesh.gather(level, surface.p, normal, out);
    Some((surface.p, normal, level))
}
