//! Maps the core's [`ValidationError`] paths (`objects[3] (red_sphere).radius`)
//! to the terms and places of a scene file.

use std::ops::Range;

use lightmesh_core::scene::{Scene, ValidationError};

use crate::error::{Invalid, key};

/// The part of a scene file a validation error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Section {
    Camera,
    Background,
    MaxDepth,
    SoftLightRadius,
    Material(usize),
    Object(usize),
    Light(usize),
    /// A key of `[light_mesh]`.
    LightMesh(MeshKey),
    /// A key of region `i` of the light mesh.
    Region(usize, MeshKey),
    Other,
}

/// A key of the light mesh or of one of its regions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum MeshKey {
    Step,
    K,
    Penumbra,
    /// The box: `bounds` of the outer level, `min` and `max` of a region.
    Bounds,
    Other,
}

impl MeshKey {
    fn of(field: &str) -> Self {
        match field {
            "step" => Self::Step,
            "k" => Self::K,
            "penumbra" => Self::Penumbra,
            "bounds" => Self::Bounds,
            _ => Self::Other,
        }
    }
}

/// Splits `prefix[i]rest` into `(i, rest)`.
fn indexed<'a>(path: &'a str, prefix: &str) -> Option<(usize, &'a str)> {
    let rest = path.strip_prefix(prefix)?.strip_prefix('[')?;
    let close = rest.find(']')?;
    let i = rest[..close].parse().ok()?;
    Some((i, &rest[close + 1..]))
}

/// Rewrites `e` in the terms of the file: objects named in quotes
/// (`objects[3] ("red_sphere").radius`), materials by their key
/// (`materials.red.ks`), the camera's field of view by `hfov_key`, light mesh
/// regions named in quotes with their box as the region itself
/// (`light_mesh.regions[0] ("table")`, whose keys are `min` and `max`); `locate`
/// gives the span of a section where the format knows one.
pub(crate) fn map_validation(
    e: ValidationError,
    scene: &Scene,
    hfov_key: &str,
    locate: impl Fn(Section) -> Option<Range<usize>>,
) -> Invalid {
    let ValidationError { path, message } = e;
    let (section, path) = if let Some((i, rest)) = indexed(&path, "objects") {
        let rest = scene
            .objects
            .get(i)
            .and_then(|o| rest.strip_prefix(&format!(" ({})", o.name)).map(|r| (o, r)));
        match rest {
            Some((o, r)) => (
                Section::Object(i),
                format!("objects[{i}] ({:?}){r}", o.name),
            ),
            None => (Section::Object(i), path.clone()),
        }
    } else if let Some((i, rest)) = indexed(&path, "materials") {
        let rest = scene
            .materials
            .get(i)
            .and_then(|m| rest.strip_prefix(&format!(" ({})", m.name)).map(|r| (m, r)));
        match rest {
            Some((m, r)) => (
                Section::Material(i),
                format!("materials.{}{r}", key(&m.name)),
            ),
            None => (Section::Material(i), path.clone()),
        }
    } else if let Some(rest) = path.strip_prefix("light_mesh.") {
        match indexed(rest, "regions") {
            Some((i, field)) => {
                let field = field.strip_prefix('.').unwrap_or(field);
                let key = MeshKey::of(field);
                let p = match scene.light_mesh.regions.get(i) {
                    Some(r) if key == MeshKey::Bounds => {
                        format!("light_mesh.regions[{i}] ({:?})", r.name)
                    }
                    Some(r) => format!("light_mesh.regions[{i}] ({:?}).{field}", r.name),
                    None => path.clone(),
                };
                (Section::Region(i, key), p)
            }
            None => (Section::LightMesh(MeshKey::of(rest)), path.clone()),
        }
    } else if path == "light_mesh" {
        (Section::LightMesh(MeshKey::Other), path.clone())
    } else if let Some((i, _)) = indexed(&path, "lights") {
        (Section::Light(i), path.clone())
    } else if path == "camera" || path.starts_with("camera.") {
        let p = match path.strip_prefix("camera.hfov") {
            Some("") => format!("camera.{hfov_key}"),
            _ => path.clone(),
        };
        (Section::Camera, p)
    } else if path == "background" {
        (Section::Background, path.clone())
    } else if path == "max_depth" {
        (Section::MaxDepth, path.clone())
    } else if path == "soft_light_radius" {
        (Section::SoftLightRadius, path.clone())
    } else {
        (Section::Other, path.clone())
    };
    Invalid {
        path,
        message,
        span: locate(section),
    }
}
