//! The edited scene: a native description ([`SceneFile`]) that the window
//! changes through checked edits, writes as TOML, and renders only by
//! writing that TOML and parsing it back with the scene crate, so that what
//! the window shows is what `lightmesh render saved.toml` renders.
//!
//! A `.toml` file keeps its description as written (imports stay imports).
//! A glTF or OBJ file becomes a description that imports it, with its lights
//! and camera spelt out; a reference `.json` file and the built-in scenes
//! become the equivalent native file (`base` is `scenes/base.toml`).

use std::path::{Path, PathBuf};

use lightmesh_core::camera::Camera;
use lightmesh_core::glam::Vec3;
use lightmesh_core::scene::{Scene, validate_resolution};
use lightmesh_scene::native::{
    BoundsDesc, CameraDesc, ImportDesc, LightDesc, LightMeshDesc, LightType, MAX_GRID_LIGHTS,
    MeshRegionDesc, SceneFile, Spanned, Vec3OrScalar,
};
use lightmesh_scene::{LoadOptions, Loaded, SceneError};

use crate::ViewError;
use crate::describe;

/// `scenes/base.toml`, the native file of the built-in `base`.
const BASE_TOML: &str = include_str!("../../../scenes/base.toml");

/// Intensity of a light added to a scene without lights, in W/sr.
pub const NEW_LIGHT_INTENSITY: f64 = 100.0;

/// A value placed nowhere in a file (edits have no span; the text written
/// from the description gets its own when parsed back).
pub(crate) fn sp<T>(v: T) -> Spanned<T> {
    Spanned::new(0..0, v)
}

/// One `[[lights]]` entry as the window shows it: the values as written,
/// defaults filled in where the format has one.
#[derive(Clone, Debug, PartialEq)]
pub struct LightFields {
    /// Point, spot or directional.
    pub kind: LightType,
    /// Where it is (`None` for a directional light).
    pub position: Option<Vec3>,
    /// Where a spot light points or directional light travels.
    pub direction: Option<Vec3>,
    /// A spot light's cones, inner and outer half-angles in degrees (the
    /// format's defaults, 0 and 45, where unset); `None` for other kinds.
    pub cones_deg: Option<(f32, f32)>,
    /// Linear RGB, default white.
    pub color: Vec3,
    /// W/sr (point, spot) or W/m^2 (directional).
    pub intensity: f32,
    /// The light's own radius; `None`: the scene's default.
    pub radius: Option<f32>,
}

/// The edited scene, and where its imports are found.
#[derive(Clone, Debug, PartialEq)]
pub struct Document {
    pub(crate) desc: SceneFile,
    /// The folder relative `[[imports]]` paths start from.
    base: PathBuf,
    /// The file it was opened from or last saved to; `None` for a built-in
    /// or a file of another format not yet saved.
    path: Option<PathBuf>,
    /// What was opened (a path or a built-in's name), for titles.
    origin: String,
    /// The native text it was opened from or last saved as: a save lays
    /// the description over it, keeping comments and formatting
    /// (`merge::over`). `None` for other formats and most built-ins.
    source: Option<String>,
}

fn vec3(v: [f64; 3]) -> Vec3 {
    Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

fn arr(v: Vec3) -> [f64; 3] {
    [v.x as f64, v.y as f64, v.z as f64]
}

/// A number the format takes: finite and within `f32` range.
fn finite(field: &str, v: f64) -> Result<f64, ViewError> {
    if v.is_finite() && v.abs() <= f32::MAX as f64 {
        Ok(v)
    } else {
        Err(ViewError::invalid(
            field,
            format!("{v} is not a finite number"),
        ))
    }
}

fn non_negative(field: &str, v: f64) -> Result<f64, ViewError> {
    if finite(field, v)? < 0.0 {
        return Err(ViewError::invalid(field, format!("{v} is negative")));
    }
    Ok(v)
}

fn finite3(field: &str, v: Vec3) -> Result<[f64; 3], ViewError> {
    for x in v.to_array() {
        finite(field, x as f64)?;
    }
    Ok(arr(v))
}

fn io(path: &Path, source: std::io::Error) -> ViewError {
    ViewError::Io {
        path: path.display().to_string(),
        source,
    }
}

impl Document {
    /// Opens what `lightmesh render ARG` would render: a file of that name if
    /// there is one (by extension: `.toml`, `.json`, `.gltf`/`.glb`, `.obj`),
    /// else the built-in scene of that name.
    pub fn open(arg: &str) -> Result<Self, ViewError> {
        let path = Path::new(arg);
        if path.is_file() {
            return Self::open_file(path);
        }
        if lightmesh_scene::builtin(arg).is_some() {
            return Self::builtin(arg);
        }
        // Neither: the scene crate's own refusal (unknown built-in, folder,
        // missing file).
        match lightmesh_scene::resolve(arg) {
            Err(e) => Err(e.into()),
            Ok(_) => Self::open_file(path),
        }
    }

    /// Opens a scene file, by its extension.
    pub fn open_file(path: &Path) -> Result<Self, ViewError> {
        let file = path.display().to_string();
        let base = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."))
            .to_path_buf();
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        let mut source = None;
        let desc = match ext.as_deref() {
            Some("toml") => {
                let bytes = lightmesh_scene::read_bytes(path)?;
                let text = String::from_utf8(bytes).map_err(|_| {
                    io(
                        path,
                        std::io::Error::new(
                            std::io::ErrorKind::InvalidData,
                            "stream did not contain valid UTF-8",
                        ),
                    )
                })?;
                // The scene crate's checks first, with its messages; then the
                // description as written.
                lightmesh_scene::native::parse_toml_with(
                    &text,
                    &file,
                    Some(&base),
                    &LoadOptions::default(),
                )?;
                let desc = toml::from_str::<SceneFile>(&text).map_err(|e| SceneError::Parse {
                    file: file.clone(),
                    location: None,
                    message: e.message().to_string(),
                })?;
                source = Some(text);
                desc
            }
            Some("json") => describe::scene_file(&lightmesh_scene::load_reference_json(path)?)?,
            Some("gltf" | "glb" | "obj") => {
                let loaded = lightmesh_scene::load_with(path, &LoadOptions::default())?;
                let name = path
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                describe::importing(&loaded.scene, &name)
            }
            _ => return Err(SceneError::UnsupportedExtension { file }.into()),
        };
        Ok(Self {
            desc,
            base,
            path: Some(path.to_path_buf()).filter(|_| ext.as_deref() == Some("toml")),
            origin: file,
            source,
        })
    }

    /// The built-in scene `name` as a native description: `base` is
    /// `scenes/base.toml`, the others are written from their core scene
    /// (spheres as spheres, meshes inline, shared meshes as instances); a
    /// built-in animation (`base`, `street`) becomes the `[animation]` table.
    pub fn builtin(name: &str) -> Result<Self, ViewError> {
        let scene = lightmesh_scene::builtin(name).ok_or_else(|| SceneError::UnknownBuiltin {
            name: name.to_string(),
        })?;
        let mut desc = if name == "base" {
            toml::from_str::<SceneFile>(BASE_TOML).map_err(|e| SceneError::Parse {
                file: "scenes/base.toml".into(),
                location: None,
                message: e.message().to_string(),
            })?
        } else {
            describe::scene_file(&scene)?
        };
        if let Some(a) = lightmesh_scene::animations::builtin_animation(name, &scene) {
            desc.animation = Some(sp(describe::animation(&a, &scene)?));
        }
        Ok(Self {
            desc,
            base: PathBuf::from("."),
            path: None,
            origin: name.to_string(),
            source: (name == "base").then(|| BASE_TOML.to_string()),
        })
    }

    /// A document of `desc`, whose relative imports are found in `base`.
    pub fn from_description(desc: SceneFile, base: &Path) -> Self {
        Self {
            desc,
            base: base.to_path_buf(),
            path: None,
            origin: "untitled".into(),
            source: None,
        }
    }

    /// The description being edited.
    pub fn description(&self) -> &SceneFile {
        &self.desc
    }

    /// The file opened or last saved, if it is a native file.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// What was opened: a path or a built-in's name.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// The name errors and the scene's default name take: the file, else
    /// the origin with `.toml`.
    fn file_name(&self) -> String {
        match &self.path {
            Some(p) => p.display().to_string(),
            None => {
                let stem = Path::new(&self.origin)
                    .file_stem()
                    .map_or_else(|| "untitled".into(), |s| s.to_string_lossy().into_owned());
                format!("{stem}.toml")
            }
        }
    }

    /// The description as native TOML, as [`Document::save`] writes it.
    pub fn to_toml(&self) -> Result<String, ViewError> {
        toml::to_string(&self.desc).map_err(|e| ViewError::Serialize(e.to_string()))
    }

    /// The scene and what the loaders said (warnings, notes, the animation),
    /// built by parsing [`Document::to_toml`] as `lightmesh render` parses a
    /// saved file.
    pub fn loaded(&self) -> Result<Loaded, ViewError> {
        let text = self.to_toml()?;
        Ok(lightmesh_scene::native::parse_toml_with(
            &text,
            &self.file_name(),
            Some(&self.base),
            &LoadOptions::default(),
        )?)
    }

    /// The scene to render (at rest: [`Document::scene_at`] for a time).
    pub fn scene(&self) -> Result<Scene, ViewError> {
        self.loaded().map(|l| l.scene)
    }

    /// Writes the description to `path` atomically: a temporary file beside
    /// it, renamed over it once complete. Relative imports are rewritten to
    /// absolute paths when the folder changes, so they still resolve.
    pub fn save(&mut self, path: &Path) -> Result<(), ViewError> {
        let folder = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."))
            .to_path_buf();
        let mut moved = self.clone();
        let same = match (
            std::fs::canonicalize(&folder),
            std::fs::canonicalize(&self.base),
        ) {
            (Ok(a), Ok(b)) => a == b,
            _ => false,
        };
        if !same {
            for import in &mut moved.desc.imports {
                let file = Path::new(import.get_ref().file.get_ref());
                if file.is_relative() {
                    let abs = self.base.join(file);
                    let abs = std::fs::canonicalize(&abs).unwrap_or(abs);
                    import.get_mut().file = sp(abs.display().to_string());
                }
            }
        }
        // Over the text it came from, comments and all, where there is one.
        let fresh = moved.to_toml()?;
        let text = self
            .source
            .as_deref()
            .and_then(|old| crate::merge::over(old, &fresh))
            .unwrap_or(fresh);
        let name = path
            .file_name()
            .ok_or_else(|| io(path, std::io::ErrorKind::InvalidInput.into()))?;
        let tmp = folder.join(format!(
            ".{}.tmp-{}",
            name.to_string_lossy(),
            std::process::id()
        ));
        let written = std::fs::write(&tmp, text.as_bytes())
            .and_then(|()| std::fs::rename(&tmp, path))
            .map_err(|e| io(path, e));
        if written.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        written?;
        moved.base = folder;
        moved.path = Some(path.to_path_buf());
        moved.source = Some(text);
        *self = moved;
        Ok(())
    }

    // ---- lights ----

    /// The `[[lights]]` entries (grid and imported lights are not editable
    /// here; in the scene they come after these, so index `i` is light `i`
    /// of [`Document::scene`] too).
    pub fn lights(&self) -> Vec<LightFields> {
        self.desc
            .lights
            .iter()
            .map(|l| {
                let l = l.get_ref();
                LightFields {
                    kind: l.kind.as_ref().map_or(LightType::Point, |k| *k.get_ref()),
                    position: l.position.as_ref().map(|p| vec3(*p.get_ref())),
                    direction: l.direction.as_ref().map(|p| vec3(*p.get_ref())),
                    cones_deg: (l.kind.as_ref().map(|k| *k.get_ref()) == Some(LightType::Spot))
                        .then(|| {
                            let deg = |v: &Option<Spanned<f64>>, d: f64| {
                                v.as_ref().map_or(d, |v| *v.get_ref()) as f32
                            };
                            (deg(&l.inner_cone_deg, 0.0), deg(&l.outer_cone_deg, 45.0))
                        }),
                    color: l.color.as_ref().map_or(Vec3::ONE, |c| vec3(c.get_ref().0)),
                    intensity: *l.intensity.get_ref() as f32,
                    radius: l.radius.as_ref().map(|r| *r.get_ref() as f32),
                }
            })
            .collect()
    }

    fn light_mut(&mut self, i: usize) -> Result<&mut LightDesc, ViewError> {
        let count = self.desc.lights.len();
        self.desc
            .lights
            .get_mut(i)
            .map(|l| l.get_mut())
            .ok_or(ViewError::NoSuchLight { index: i, count })
    }

    /// Lights from `[[lights]]` and `[[light_grids]]` together.
    fn native_light_count(&self) -> u64 {
        let grids: u64 = self
            .desc
            .light_grids
            .iter()
            .map(|g| {
                g.get_ref()
                    .count
                    .get_ref()
                    .iter()
                    .map(|&c| c as u64)
                    .product::<u64>()
            })
            .sum();
        self.desc.lights.len() as u64 + grids
    }

    /// Inserts `light` as `[[lights]]` entry `i`, renumbering the animation
    /// tracks of the lights after it.
    fn insert_light(&mut self, light: LightDesc) -> Result<usize, ViewError> {
        if self.native_light_count() >= MAX_GRID_LIGHTS {
            return Err(ViewError::invalid(
                "lights",
                format!("a scene holds at most {MAX_GRID_LIGHTS} lights of its own"),
            ));
        }
        let i = self.desc.lights.len();
        crate::keys::renumber_light_tracks(&mut self.desc, i, 1);
        self.desc.lights.push(sp(light));
        Ok(i)
    }

    /// Adds a white point light at `position` with the last light's
    /// intensity (else [`NEW_LIGHT_INTENSITY`]); returns its index.
    pub fn add_light(&mut self, position: Vec3) -> Result<usize, ViewError> {
        let position = finite3("position", position)?;
        let intensity = self
            .desc
            .lights
            .last()
            .map_or(NEW_LIGHT_INTENSITY, |l| *l.get_ref().intensity.get_ref());
        self.insert_light(LightDesc {
            kind: None,
            position: Some(sp(position)),
            direction: None,
            color: None,
            intensity: sp(intensity),
            range: None,
            inner_cone_deg: None,
            outer_cone_deg: None,
            radius: None,
        })
    }

    /// Adds a copy of light `i` (after the last light); returns its index.
    /// Its animation tracks are not copied.
    pub fn duplicate_light(&mut self, i: usize) -> Result<usize, ViewError> {
        let copy = self.light_mut(i)?.clone();
        self.insert_light(copy)
    }

    /// Deletes light `i`, with its animation tracks; the tracks of later
    /// lights are renumbered.
    pub fn delete_light(&mut self, i: usize) -> Result<(), ViewError> {
        self.light_mut(i)?;
        self.desc.lights.remove(i);
        crate::keys::remove_light_tracks(&mut self.desc, i);
        Ok(())
    }

    /// Moves light `i` (a point or spot light) to `position`.
    pub fn set_light_position(&mut self, i: usize, position: Vec3) -> Result<(), ViewError> {
        let field = format!("lights[{i}].position");
        let v = finite3(&field, position)?;
        let l = self.light_mut(i)?;
        if l.kind.as_ref().map(|k| *k.get_ref()) == Some(LightType::Directional) {
            return Err(ViewError::invalid(
                field,
                "a directional light has no position",
            ));
        }
        l.position = Some(sp(v));
        Ok(())
    }

    /// Points light `i` (a spot or directional light) along `direction`
    /// (finite, not zero; the format normalises it).
    pub fn set_light_direction(&mut self, i: usize, direction: Vec3) -> Result<(), ViewError> {
        let field = format!("lights[{i}].direction");
        let v = finite3(&field, direction)?;
        if direction == Vec3::ZERO {
            return Err(ViewError::invalid(field, "is zero"));
        }
        let l = self.light_mut(i)?;
        if l.kind.as_ref().map_or(LightType::Point, |k| *k.get_ref()) == LightType::Point {
            return Err(ViewError::invalid(field, "a point light has no direction"));
        }
        l.direction = Some(sp(v));
        Ok(())
    }

    /// Sets spot light `i`'s cones, half-angles in degrees, as the format
    /// takes them: `0 <= inner < outer <= 90`.
    pub fn set_light_cones(&mut self, i: usize, inner: f32, outer: f32) -> Result<(), ViewError> {
        let field = format!("lights[{i}].outer_cone_deg");
        let (a, b) = (
            non_negative(&format!("lights[{i}].inner_cone_deg"), inner as f64)?,
            non_negative(&field, outer as f64)?,
        );
        if !(a < b && b <= 90.0) {
            return Err(ViewError::invalid(
                field,
                format!("cones of {inner} and {outer} degrees are not 0 <= inner < outer <= 90"),
            ));
        }
        let l = self.light_mut(i)?;
        if l.kind.as_ref().map(|k| *k.get_ref()) != Some(LightType::Spot) {
            return Err(ViewError::invalid(field, "only a spot light has cones"));
        }
        l.inner_cone_deg = Some(sp(a));
        l.outer_cone_deg = Some(sp(b));
        Ok(())
    }

    /// Sets light `i`'s linear RGB colour (components finite and >= 0).
    pub fn set_light_colour(&mut self, i: usize, colour: Vec3) -> Result<(), ViewError> {
        let field = format!("lights[{i}].color");
        let v = finite3(&field, colour)?;
        if v.iter().any(|&c| c < 0.0) {
            return Err(ViewError::invalid(
                field,
                format!("{colour} has a negative component"),
            ));
        }
        self.light_mut(i)?.color = Some(sp(Vec3OrScalar(v)));
        Ok(())
    }

    /// Sets light `i`'s intensity (finite and >= 0).
    pub fn set_light_intensity(&mut self, i: usize, intensity: f32) -> Result<(), ViewError> {
        let v = non_negative(&format!("lights[{i}].intensity"), intensity as f64)?;
        self.light_mut(i)?.intensity = sp(v);
        Ok(())
    }

    /// Sets light `i`'s radius (finite and >= 0; `None`: the scene's
    /// default). A directional light takes none.
    pub fn set_light_radius(&mut self, i: usize, radius: Option<f32>) -> Result<(), ViewError> {
        let field = format!("lights[{i}].radius");
        let v = radius.map(|r| non_negative(&field, r as f64)).transpose()?;
        let l = self.light_mut(i)?;
        if v.is_some() && l.kind.as_ref().map(|k| *k.get_ref()) == Some(LightType::Directional) {
            return Err(ViewError::invalid(
                field,
                "a directional light has no radius",
            ));
        }
        l.radius = v.map(sp);
        Ok(())
    }

    // ---- camera ----

    /// The `[camera]` as written, if there is one.
    pub fn camera(&self) -> Option<&CameraDesc> {
        self.desc.camera.as_ref().map(|c| c.get_ref())
    }

    /// Sets the `[camera]` to `camera`, every key spelt out.
    pub fn set_camera(&mut self, camera: &Camera) -> Result<(), ViewError> {
        let position = finite3("camera.position", camera.position)?;
        let look_at = finite3("camera.look_at", camera.look_at)?;
        let up = finite3("camera.up", camera.up)?;
        if !(camera.hfov_deg > 0.0 && camera.hfov_deg < 180.0) {
            return Err(ViewError::invalid(
                "camera.hfov",
                format!("{} degrees is not in (0, 180)", camera.hfov_deg),
            ));
        }
        validate_resolution(camera.width, camera.height)
            .map_err(|e| ViewError::invalid(e.path, e.message))?;
        let f = camera.look_at - camera.position;
        if f == Vec3::ZERO || f.cross(camera.up).length_squared() == 0.0 {
            return Err(ViewError::invalid(
                "camera",
                "the eye must be apart from the point looked at, and up not along the view",
            ));
        }
        self.desc.camera = Some(sp(CameraDesc {
            position: sp(position),
            look_at: sp(look_at),
            up: Some(sp(up)),
            hfov: Some(sp(camera.hfov_deg as f64)),
            width: Some(sp(camera.width)),
            height: Some(sp(camera.height)),
        }));
        Ok(())
    }

    // ---- light mesh ----

    /// The `[light_mesh]` table as written, if there is one.
    pub fn light_mesh(&self) -> Option<&LightMeshDesc> {
        self.desc.light_mesh.as_ref().map(|m| m.get_ref())
    }

    /// Applies `edit` to a copy of the `[light_mesh]` table, keeps it if the
    /// native format accepts it and refuses it (with the format's message)
    /// otherwise.
    fn edit_mesh(
        &mut self,
        edit: impl FnOnce(&mut LightMeshDesc) -> Result<(), ViewError>,
    ) -> Result<(), ViewError> {
        let mut mesh = self.light_mesh().cloned().unwrap_or_default();
        edit(&mut mesh)?;
        check_light_mesh(&mesh)?;
        self.desc.light_mesh = Some(sp(mesh));
        Ok(())
    }

    /// Sets the mesh step `h` (`None`: the default); a step replaces a
    /// penumbra width, as the format takes one or the other.
    pub fn set_mesh_step(&mut self, step: Option<f64>) -> Result<(), ViewError> {
        self.edit_mesh(|m| {
            if step.is_some() {
                m.penumbra = None;
            }
            m.step = step.map(sp);
            Ok(())
        })
    }

    /// Sets `kI` (`None`: the default).
    pub fn set_mesh_k(&mut self, k: Option<f64>) -> Result<(), ViewError> {
        self.edit_mesh(|m| {
            m.k = k.map(sp);
            Ok(())
        })
    }

    /// Sets the penumbra width instead of the step (`None`: none).
    pub fn set_mesh_penumbra(&mut self, penumbra: Option<f64>) -> Result<(), ViewError> {
        self.edit_mesh(|m| {
            if penumbra.is_some() {
                m.step = None;
            }
            m.penumbra = penumbra.map(sp);
            Ok(())
        })
    }

    /// Adds a `[[light_mesh.regions]]` box from `min` to `max` (taking the
    /// outer level's density until set); returns its index.
    pub fn add_region(
        &mut self,
        name: Option<String>,
        min: Vec3,
        max: Vec3,
    ) -> Result<usize, ViewError> {
        let mut at = 0;
        self.edit_mesh(|m| {
            m.regions.push(sp(MeshRegionDesc {
                name,
                min: sp(finite3("min", min)?),
                max: sp(finite3("max", max)?),
                step: None,
                k: None,
                penumbra: None,
            }));
            at = m.regions.len() - 1;
            Ok(())
        })?;
        Ok(at)
    }

    /// Removes region `i`.
    pub fn remove_region(&mut self, i: usize) -> Result<(), ViewError> {
        self.edit_region(i, |_| Ok(()))?;
        self.edit_mesh(|m| {
            m.regions.remove(i);
            Ok(())
        })
    }

    /// Applies `edit` to region `i`, checked as [`Document::edit_mesh`] does.
    fn edit_region(
        &mut self,
        i: usize,
        edit: impl FnOnce(&mut MeshRegionDesc) -> Result<(), ViewError>,
    ) -> Result<(), ViewError> {
        self.edit_mesh(|m| {
            let count = m.regions.len();
            let r = m
                .regions
                .get_mut(i)
                .ok_or(ViewError::NoSuchRegion { index: i, count })?;
            edit(r.get_mut())
        })
    }

    /// Resizes region `i` to the box from `min` to `max`.
    pub fn set_region_bounds(&mut self, i: usize, min: Vec3, max: Vec3) -> Result<(), ViewError> {
        self.edit_region(i, |r| {
            r.min = sp(finite3("min", min)?);
            r.max = sp(finite3("max", max)?);
            Ok(())
        })
    }

    /// Sets region `i`'s step (replacing its penumbra; `None`: the outer
    /// level's).
    pub fn set_region_step(&mut self, i: usize, step: Option<f64>) -> Result<(), ViewError> {
        self.edit_region(i, |r| {
            if step.is_some() {
                r.penumbra = None;
            }
            r.step = step.map(sp);
            Ok(())
        })
    }

    /// Sets region `i`'s `kI` (`None`: the outer level's).
    pub fn set_region_k(&mut self, i: usize, k: Option<f64>) -> Result<(), ViewError> {
        self.edit_region(i, |r| {
            r.k = k.map(sp);
            Ok(())
        })
    }

    /// Sets region `i`'s penumbra width (replacing its step).
    pub fn set_region_penumbra(
        &mut self,
        i: usize,
        penumbra: Option<f64>,
    ) -> Result<(), ViewError> {
        self.edit_region(i, |r| {
            if penumbra.is_some() {
                r.step = None;
            }
            r.penumbra = penumbra.map(sp);
            Ok(())
        })
    }

    /// Sets the outer level's box (`None`: the scene's bounds).
    pub fn set_mesh_bounds(&mut self, bounds: Option<(Vec3, Vec3)>) -> Result<(), ViewError> {
        self.edit_mesh(|m| {
            m.bounds = match bounds {
                Some((min, max)) => Some(sp(BoundsDesc {
                    min: sp(finite3("light_mesh.bounds.min", min)?),
                    max: sp(finite3("light_mesh.bounds.max", max)?),
                })),
                None => None,
            };
            Ok(())
        })
    }
}

/// Whether the native format accepts `mesh` as a `[light_mesh]` table: it is
/// written into a file of its own beside a camera and parsed, so that every
/// rule (and message) is the format's.
fn check_light_mesh(mesh: &LightMeshDesc) -> Result<(), ViewError> {
    let probe = SceneFile {
        name: None,
        max_depth: None,
        background: None,
        soft_light_radius: None,
        camera: Some(sp(CameraDesc {
            position: sp([0.0, 0.0, 1.0]),
            look_at: sp([0.0, 0.0, 0.0]),
            up: None,
            hfov: None,
            width: None,
            height: None,
        })),
        materials: Default::default(),
        objects: Vec::new(),
        lights: Vec::new(),
        light_grids: Vec::new(),
        imports: Vec::<Spanned<ImportDesc>>::new(),
        animation: None,
        light_mesh: Some(sp(mesh.clone())),
    };
    let text = toml::to_string(&probe).map_err(|e| ViewError::Serialize(e.to_string()))?;
    lightmesh_scene::parse_toml(&text, "light_mesh")?;
    Ok(())
}
