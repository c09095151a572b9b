//! Helpers shared by the integration tests: where the reference files are
//! (`reference.rs`), and a world-space comparison of two scenes.

#![allow(dead_code)]

use std::path::PathBuf;

mod reference;
#[allow(unused_imports)] // each test module uses its own part
pub use reference::{reference_dir, reference_model, reference_scene};

use lightmesh_core::glam::{DVec3, Vec3};
use lightmesh_core::scene::{Object, Scene, Shape};

/// The workspace root (holding `scenes/` and `docs/`).
pub fn workspace_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

fn d(v: Vec3) -> DVec3 {
    v.as_dvec3()
}

fn close3(what: &str, a: DVec3, b: DVec3, tol: f64) -> Result<(), String> {
    if (a - b).abs().max_element() <= tol {
        Ok(())
    } else {
        Err(format!("{what}: {a} != {b}"))
    }
}

fn close(what: &str, a: f64, b: f64, tol: f64) -> Result<(), String> {
    if (a - b).abs() <= tol {
        Ok(())
    } else {
        Err(format!("{what}: {a} != {b}"))
    }
}

/// World-space points of an object's mesh, in f64.
fn world_points(o: &Object, pts: &[Vec3]) -> Vec<DVec3> {
    let m = o.world_from_object.as_daffine3();
    pts.iter().map(|&p| m.transform_point3(d(p))).collect()
}

/// Compares two scenes as a renderer sees them: the same settings, materials
/// and lights, and objects with the same names, materials (by name) and
/// world-space geometry (transforms applied), all within `tol`.
pub fn compare_scenes(a: &Scene, b: &Scene, tol: f64) -> Result<(), String> {
    if a.name != b.name {
        return Err(format!("name: {:?} != {:?}", a.name, b.name));
    }
    let (ca, cb) = (&a.camera, &b.camera);
    close3("camera.position", d(ca.position), d(cb.position), tol)?;
    close3("camera.look_at", d(ca.look_at), d(cb.look_at), tol)?;
    close3("camera.up", d(ca.up), d(cb.up), tol)?;
    close("camera.hfov", ca.hfov_deg as f64, cb.hfov_deg as f64, tol)?;
    if (ca.width, ca.height) != (cb.width, cb.height) {
        return Err(format!(
            "camera resolution: {}x{} != {}x{}",
            ca.width, ca.height, cb.width, cb.height
        ));
    }
    close3("background", d(a.background), d(b.background), tol)?;
    if a.max_depth != b.max_depth {
        return Err(format!("max_depth: {} != {}", a.max_depth, b.max_depth));
    }
    match (a.soft_light_radius, b.soft_light_radius) {
        (Some(x), Some(y)) => close("soft_light_radius", x as f64, y as f64, tol)?,
        (None, None) => {}
        (x, y) => return Err(format!("soft_light_radius: {x:?} != {y:?}")),
    }
    if a.materials.len() != b.materials.len() {
        return Err(format!(
            "{} materials != {}",
            a.materials.len(),
            b.materials.len()
        ));
    }
    for (i, (ma, mb)) in a.materials.iter().zip(&b.materials).enumerate() {
        let p = |f: &str| format!("materials[{i}] ({}).{f}", ma.name);
        if ma.name != mb.name {
            return Err(format!("{}: {:?} != {:?}", p("name"), ma.name, mb.name));
        }
        close3(&p("albedo"), d(ma.albedo), d(mb.albedo), tol)?;
        close(&p("ks"), ma.ks as f64, mb.ks as f64, tol)?;
        close(&p("n"), ma.n as f64, mb.n as f64, tol)?;
        close(&p("kr"), ma.kr as f64, mb.kr as f64, tol)?;
    }
    if a.lights.len() != b.lights.len() {
        return Err(format!("{} lights != {}", a.lights.len(), b.lights.len()));
    }
    for (i, (la, lb)) in a.lights.iter().zip(&b.lights).enumerate() {
        close3(
            &format!("lights[{i}].position"),
            d(la.position),
            d(lb.position),
            tol,
        )?;
        close3(&format!("lights[{i}].color"), d(la.color), d(lb.color), tol)?;
        close(
            &format!("lights[{i}].intensity"),
            la.intensity as f64,
            lb.intensity as f64,
            tol,
        )?;
    }
    if a.objects.len() != b.objects.len() {
        return Err(format!(
            "{} objects != {}",
            a.objects.len(),
            b.objects.len()
        ));
    }
    for (i, (oa, ob)) in a.objects.iter().zip(&b.objects).enumerate() {
        let p = |f: &str| format!("objects[{i}] ({}).{f}", oa.name);
        if oa.name != ob.name {
            return Err(format!("{}: {:?} != {:?}", p("name"), oa.name, ob.name));
        }
        let (na, nb) = (
            &a.materials[oa.material as usize].name,
            &b.materials[ob.material as usize].name,
        );
        if na != nb {
            return Err(format!("{}: {na:?} != {nb:?}", p("material")));
        }
        match (&oa.shape, &ob.shape) {
            (Shape::Mesh(ma), Shape::Mesh(mb)) => {
                if ma.positions.len() != mb.positions.len() {
                    return Err(format!(
                        "{}: {} != {}",
                        p("vertices.len"),
                        ma.positions.len(),
                        mb.positions.len()
                    ));
                }
                for (k, (pa, pb)) in world_points(oa, &ma.positions)
                    .into_iter()
                    .zip(world_points(ob, &mb.positions))
                    .enumerate()
                {
                    close3(&p(&format!("vertices[{k}]")), pa, pb, tol)?;
                }
                if ma.indices != mb.indices {
                    return Err(format!("{}: differ", p("triangles")));
                }
                match (&ma.normals, &mb.normals) {
                    (None, None) => {}
                    (Some(x), Some(y)) if x.len() == y.len() => {
                        let na = oa.world_from_object.matrix3.inverse().transpose();
                        let nb = ob.world_from_object.matrix3.inverse().transpose();
                        for (k, (u, v)) in x.iter().zip(y).enumerate() {
                            let (u, v) = ((na * *u).normalize(), (nb * *v).normalize());
                            close3(&p(&format!("normals[{k}]")), d(u), d(v), tol)?;
                        }
                    }
                    _ => return Err(format!("{}: differ", p("normals"))),
                }
            }
            (Shape::Sphere(sa), Shape::Sphere(sb)) => {
                let (ta, tb) = (
                    oa.world_from_object.as_daffine3(),
                    ob.world_from_object.as_daffine3(),
                );
                close3(
                    &p("center"),
                    ta.transform_point3(d(sa.center)),
                    tb.transform_point3(d(sb.center)),
                    tol,
                )?;
                let scale = |m: lightmesh_core::glam::DAffine3| m.matrix3.x_axis.length();
                close(
                    &p("radius"),
                    sa.radius as f64 * scale(ta),
                    sb.radius as f64 * scale(tb),
                    tol,
                )?;
            }
            _ => return Err(format!("{}: different kinds of shape", p("shape"))),
        }
    }
    Ok(())
}

pub fn assert_same_scene(a: &Scene, b: &Scene, tol: f64) {
    if let Err(e) = compare_scenes(a, b, tol) {
        panic!(
            "scenes {:?} and {:?} differ (tolerance {tol}): {e}",
            a.name, b.name
        );
    }
}
