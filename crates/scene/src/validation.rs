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
    Other,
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
/// (`materials.red.ks`), the camera's field of view by `hfov_key`; `locate`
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
