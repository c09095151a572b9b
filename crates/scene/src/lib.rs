//! # lightmesh-scene
//!
//! Scene files for lightmesh, turned into the core's
//! [`Scene`]s, plus the built-in scenes.
//!
//! ## Formats
//!
//! - **Native format, `.toml`** ([`native`], user's guide in
//!   `docs/SCENE_FORMAT.md`): written by hand. Defaults for everything that has
//!   an obvious one; named materials; objects of `type` `sphere`, `mesh`,
//!   `box`, `quad` (alias `plane`) and `instance` (another placement of an
//!   earlier object's shape, sharing its mesh), each with an optional
//!   `transform` (translate, rotations about X, Y, Z in degrees, scale, or a
//!   4x4 matrix); point lights; the light mesh's step, `kI`, penumbra
//!   width, box and regions (`[light_mesh]`).
//! - **Reference layout, `.json`** ([`reference`](mod@reference)): the plain layout of
//!   `shared/scenes/*.json`, every value spelt out, meshes and spheres in
//!   world space, for exchange with other renderers.
//!
//! ```toml
//! [camera]
//! position = [0, 3.2, 9.5]
//! look_at = [0, 0.9, 0]
//!
//! [materials.red]
//! albedo = [0.8, 0.12, 0.1]
//! ks = 0.4
//! n = 40
//!
//! [[objects]]
//! type = "sphere"
//! material = "red"
//! center = [-2.4, 0.7, 1.3]
//! radius = 0.7
//!
//! [[lights]]
//! position = [4, 7, 5]
//! intensity = 160
//! ```
//!
//! Both formats are parsed into typed descriptions with `deny_unknown_fields`
//! first (never by walking an untyped value), then converted and checked: all
//! numbers finite and within `f32` range, indices in range, radii positive,
//! materials defined, and finally [`Scene::validate`](lightmesh_core::scene::Scene::validate).
//! Every refusal is a [`SceneError`] whose message starts with the file and,
//! where the format keeps positions (TOML always, JSON for syntax errors),
//! `line:column`:
//!
//! ```text
//! scenes/foo.toml:12:1: objects[3]: unknown field `radiuss`, expected one of `type`, `name`, ...
//! scenes/foo.toml:14:10: objects[3] ("red_sphere").radius: -1 is not a positive radius
//! scenes/foo.json: objects[2] ("ball").material: unknown material "gold" (defined: red, white)
//! ```
//!
//! ## Built-in scenes
//!
//! [`BUILTINS`] lists them; [`builtin()`] builds one ([`builtins`] has the
//! generators). `base`, `many` and
//! `leaves` are the reference scenes of `shared/scenes/README.md`, generated
//! in code and equal to the JSON files there within `f32` rounding; `street`
//! ([`street::street`]) is a procedural night street of about a million
//! triangles, most of them instances of shared meshes.
//!
//! [`resolve`] is what a command line wants: a file if there is one, else a
//! built-in of that name.

pub mod builtins;
mod error;
pub mod gltf;
pub mod import;
pub mod mesh;
pub mod native;
pub mod reference;
pub mod street;
mod validation;

use std::path::Path;

use lightmesh_core::scene::Scene;

pub use builtins::{BUILTINS, builtin};
pub use error::{Location, SceneError};
pub use import::{ImportOptions, Imported, LightUnits, NamedCamera};
pub use native::parse_toml;
pub use reference::{parse_reference_json, to_reference_json};
pub use street::street;

/// Reads `path` as text; a missing file is [`SceneError::NotFound`].
fn read(path: &Path) -> Result<String, SceneError> {
    let file = path.display().to_string();
    std::fs::read_to_string(path).map_err(|source| match source.kind() {
        std::io::ErrorKind::NotFound => SceneError::NotFound { file },
        _ => SceneError::Read { file, source },
    })
}

/// Loads a scene file in the native TOML format.
pub fn load_toml(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
    let path = path.as_ref();
    parse_toml(&read(path)?, &path.display().to_string())
}

/// Loads a scene file in the reference JSON layout.
pub fn load_reference_json(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
    let path = path.as_ref();
    parse_reference_json(&read(path)?, &path.display().to_string())
}

/// Loads a scene file, choosing the format by extension: `.toml` native,
/// `.json` the reference layout (either case); anything else is refused
/// before the file is read.
pub fn load(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
    let path = path.as_ref();
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("toml") => load_toml(path),
        Some("json") => load_reference_json(path),
        _ => Err(SceneError::UnsupportedExtension {
            file: path.display().to_string(),
        }),
    }
}

/// A scene from a command-line argument: the built-in of that name if `arg`
/// names one and no such file exists, else the file. An argument that is
/// neither a file nor a built-in is [`SceneError::UnknownBuiltin`] when it has
/// no extension (a mistyped built-in) and [`SceneError::NotFound`] otherwise.
pub fn resolve(arg: &str) -> Result<Scene, SceneError> {
    let path = Path::new(arg);
    if !path.exists() {
        if let Some(scene) = builtin(arg) {
            return Ok(scene);
        }
        if path.extension().is_none() {
            return Err(SceneError::UnknownBuiltin {
                name: arg.to_string(),
            });
        }
    }
    load(path)
}
