//! The native scene format: TOML, written by hand. `docs/SCENE_FORMAT.md` is
//! the user's guide; each type here documents its own part with a snippet
//! that is parsed as a doctest.
//!
//! A file is a [`SceneFile`]: top-level settings, a `[camera]`
//! ([`CameraDesc`]), named `[materials.NAME]` ([`MaterialDesc`]),
//! `[[objects]]` ([`ObjectDesc`], one of the [`ObjectKind`]s, each with an
//! optional [`TransformDesc`]), `[[lights]]` ([`LightDesc`]) and the light
//! mesh's `[light_mesh]` ([`LightMeshDesc`], with `[[light_mesh.regions]]`,
//! [`MeshRegionDesc`]). Unknown keys are refused everywhere. Every value
//! keeps its place in the file ([`Spanned`]), so that errors found after
//! parsing (a negative radius, an unknown material, an empty mesh region)
//! still say `file:line:column`.
//!
//! Numbers are read as `f64` and must be finite and within `f32` range: TOML
//! allows `inf` and `nan`, a scene does not.

use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;

use lightmesh_core::animation::{Animation, Interpolation, NodeGraph, Target, Track, Value};
use lightmesh_core::camera::Camera;
use lightmesh_core::geometry::Aabb;
use lightmesh_core::glam::{Affine3A, DAffine3, DMat3, DVec3, Quat, Vec3};
use lightmesh_core::lightmesh::{LightMeshSettings, MeshRegion};
use lightmesh_core::scene::{
    Light, LightKind, MAX_DEPTH, MAX_IMAGE_SIDE, Material, Object, Scene, Shape,
    validate_resolution,
};
use lightmesh_core::shape::{Sphere, TriangleMesh};
use serde::de::{self, Deserializer, IgnoredAny, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
pub use toml::Spanned;

use crate::error::{Invalid, Location, SceneError, fmt3, key, num as fmt_num, to_f32};
use crate::input::Budget;
use crate::mesh::MeshBuilder;
use crate::reference::unknown_material;
use crate::validation::{MeshKey, Section, map_validation};
use crate::{LoadOptions, Loaded};

/// A whole scene file. Every part may be left out; without a `[camera]`, the
/// camera is the first imported file's (or the one `--camera` names), else
/// one that frames the scene.
///
/// ```
/// let scene = lightmesh_scene::parse_toml(r#"
/// name = "my scene"           # default: the file's name without extension
/// max_depth = 5               # ray segments per path, 1..=64; default 5
/// background = [0, 0, 0.02]   # radiance of rays that miss; default black
/// soft_light_radius = 0.5     # sphere-light radius of the soft-shadow reference; default none
///
/// [camera]
/// position = [0, 3.2, 9.5]
/// look_at = [0, 0.9, 0]
/// "#, "scenes/my.toml")?;
/// assert_eq!(scene.name, "my scene");
/// assert_eq!(scene.max_depth, 5);
/// assert_eq!(scene.soft_light_radius, Some(0.5));
/// # Ok::<(), lightmesh_scene::SceneError>(())
/// ```
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub name: Option<String>,
    pub max_depth: Option<Spanned<u32>>,
    pub background: Option<Spanned<Vec3OrScalar>>,
    pub soft_light_radius: Option<Spanned<f64>>,
    pub camera: Option<Spanned<CameraDesc>>,
    #[serde(default)]
    pub materials: BTreeMap<String, Spanned<MaterialDesc>>,
    #[serde(default)]
    pub objects: Vec<Spanned<ObjectDesc>>,
    #[serde(default)]
    pub lights: Vec<Spanned<LightDesc>>,
    #[serde(default)]
    pub light_grids: Vec<Spanned<LightGridDesc>>,
    #[serde(default)]
    pub imports: Vec<Spanned<ImportDesc>>,
    pub animation: Option<Spanned<AnimationDesc>>,
    pub light_mesh: Option<Spanned<LightMeshDesc>>,
}

/// `[camera]`: a pinhole camera at `position` looking at `look_at`.
///
/// ```
/// let scene = lightmesh_scene::parse_toml(r#"
/// [camera]
/// position = [0, 3.2, 9.5]
/// look_at = [0, 0.9, 0]
/// up = [0, 1, 0]      # default +Y
/// hfov = 60           # horizontal field of view in degrees, default 60
/// width = 640         # pixels, default 640
/// height = 480        # pixels, default 480
/// "#, "camera.toml")?;
/// assert_eq!((scene.camera.width, scene.camera.height), (640, 480));
/// assert_eq!(scene.camera.hfov_deg, 60.0);
/// # Ok::<(), lightmesh_scene::SceneError>(())
/// ```
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDesc {
    pub position: Spanned<[f64; 3]>,
    pub look_at: Spanned<[f64; 3]>,
    pub up: Option<Spanned<[f64; 3]>>,
    /// Degrees, horizontal.
    pub hfov: Option<Spanned<f64>>,
    pub width: Option<Spanned<u32>>,
    pub height: Option<Spanned<u32>>,
}

/// `[materials.NAME]`: a Whitted material, as in `assets/reference/scenes/README.md`:
/// diffuse `albedo` (linear RGB, or one number for grey), Phong lobe
/// `ks (w . Rv)^n`, and mirror reflectivity `kr`. The scene lists materials
/// sorted by name.
///
/// ```
/// let scene = lightmesh_scene::parse_toml(r#"
/// # [camera]
/// # position = [0, 1, 5]
/// # look_at = [0, 0, 0]
/// [materials.red]
/// albedo = [0.8, 0.12, 0.1]
/// ks = 0.4            # default 0
/// n = 40              # Phong exponent, default 1
/// kr = 0              # default 0
///
/// [materials.grey]
/// albedo = 0.5        # one number: the same for red, green and blue
/// "#, "materials.toml")?;
/// assert_eq!(scene.materials[0].name, "grey");
/// assert_eq!(scene.materials[1].ks, 0.4);
/// # Ok::<(), lightmesh_scene::SceneError>(())
/// ```
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialDesc {
    pub albedo: Spanned<Vec3OrScalar>,
    pub ks: Option<Spanned<f64>>,
    pub n: Option<Spanned<f64>>,
    pub kr: Option<Spanned<f64>>,
}

/// `[[lights]]`: a point light (the default), a spot light or a
/// directional light.
///
/// ```
/// let scene = lightmesh_scene::parse_toml(r#"
/// # [camera]
/// # position = [0, 1, 5]
/// # look_at = [0, 0, 0]
/// [[lights]]
/// position = [4, 7, 5]
/// color = [1, 0.95, 0.85]   # linear RGB, default white
/// intensity = 160           # W/sr
/// range = 30                # optional: no light beyond (glTF's smooth window)
///
/// [[lights]]
/// type = "spot"
/// position = [0, 4, 0]
/// direction = [0, -1, 0]    # where it points
/// inner_cone_deg = 20       # full intensity inside; default 0
/// outer_cone_deg = 35       # none outside; default 45, at most 90
/// intensity = 300
///
/// [[lights]]
/// type = "directional"
/// direction = [-1, -2, -0.5]   # the way the light travels
/// intensity = 2                # irradiance, W/m^2
/// "#, "lights.toml")?;
/// assert_eq!(scene.lights[0].intensity, 160.0);
/// assert!(scene.lights[2].is_directional());
/// # Ok::<(), lightmesh_scene::SceneError>(())
/// ```
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LightDesc {
    #[serde(rename = "type")]
    pub kind: Option<Spanned<LightType>>,
    pub position: Option<Spanned<[f64; 3]>>,
    pub direction: Option<Spanned<[f64; 3]>>,
    pub color: Option<Spanned<Vec3OrScalar>>,
    /// Radiant intensity in W/sr (irradiance in W/m^2 for directional).
    pub intensity: Spanned<f64>,
    pub range: Option<Spanned<f64>>,
    pub inner_cone_deg: Option<Spanned<f64>>,
    pub outer_cone_deg: Option<Spanned<f64>>,
    /// Radius of the sphere a point or spot light is (default: the
    /// scene's `soft_light_radius`, else the default of
    /// `lightmesh_core::scene::Scene::light_radius`); 0 is a true point.
    pub radius: Option<Spanned<f64>>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LightType {
    Point,
    Spot,
    Directional,
}

/// `[[light_grids]]`: `count = [nx, ny, nz]` point lights evenly spaced
/// over the box from `min` to `max` (cell centres), all of one colour and
/// intensity: many lights in a few lines. At most 65536 lights per grid.
///
/// ```
/// let scene = lightmesh_scene::parse_toml(r#"
/// # [camera]
/// # position = [0, 1, 5]
/// # look_at = [0, 0, 0]
/// [[light_grids]]
/// min = [-10, 6, -10]
/// max = [10, 6, 10]
/// count = [20, 1, 10]       # 200 lights
/// intensity = 2             # W/sr each
/// color = [1, 0.9, 0.8]     # default white
/// "#, "grid.toml")?;
/// assert_eq!(scene.lights.len(), 200);
/// # Ok::<(), lightmesh_scene::SceneError>(())
/// ```
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LightGridDesc {
    pub min: Spanned<[f64; 3]>,
    pub max: Spanned<[f64; 3]>,
    pub count: Spanned<[u32; 3]>,
    pub color: Option<Spanned<Vec3OrScalar>>,
    pub intensity: Spanned<f64>,
    /// Radius of every light of the grid, as `[[lights]]`'s `radius`.
    pub radius: Option<Spanned<f64>>,
}

/// `[animation]`: keyframe tracks, played at `fps` (default 24) for
/// `duration` seconds (default: the last key's time, the keys of animated
/// `[[imports]]` included; their node animations play beneath the tracks).
/// Each
/// `[[animation.tracks]]` animates one `target` through `times` (seconds,
/// increasing) and as many `values`, with `interpolation` `linear`
/// (default), `smooth` (Catmull-Rom through the keys) or `step`.
///
/// Targets: `camera.position`, `camera.look_at`, `camera.hfov`;
/// `lights[I].position`, `.direction`, `.color`, `.intensity` (I counts
/// `[[lights]]`, then `[[light_grids]]`, then imported lights);
/// `materials.NAME.albedo`, `.ks`, `.n`, `.kr`; `objects.NAME.translate`
/// (world-space offset), `.rotate_deg` (`[x, y, z]` degrees about the
/// object's own origin, `Rz Ry Rx`), `.scale` (in the object's own frame).
///
/// ```
/// let scene = lightmesh_scene::parse_toml_with(r#"
/// # [camera]
/// # position = [0, 1, 5]
/// # look_at = [0, 0, 0]
/// # [materials.white]
/// # albedo = 1
/// # [[objects]]
/// # type = "sphere"
/// # name = "ball"
/// # material = "white"
/// # radius = 1
/// # [[lights]]
/// # position = [0, 5, 0]
/// # intensity = 10
/// [animation]
/// fps = 24
/// duration = 2
///
/// [[animation.tracks]]
/// target = "objects.ball.translate"
/// times = [0, 1, 2]
/// values = [[0, 0, 0], [2, 0, 0], [0, 0, 0]]
/// interpolation = "smooth"
///
/// [[animation.tracks]]
/// target = "lights[0].intensity"
/// times = [0, 0.5, 1]
/// values = [10, 0, 10]
/// interpolation = "step"
/// "#, "anim.toml", None, &Default::default())?;
/// assert_eq!(scene.animation.unwrap().frames(), 49);
/// # Ok::<(), lightmesh_scene::SceneError>(())
/// ```
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AnimationDesc {
    pub fps: Option<Spanned<f64>>,
    pub duration: Option<Spanned<f64>>,
    #[serde(default)]
    pub tracks: Vec<Spanned<TrackDesc>>,
}

/// One `[[animation.tracks]]` entry (see [`AnimationDesc`]).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TrackDesc {
    pub target: Spanned<String>,
    pub interpolation: Option<Spanned<String>>,
    pub times: Spanned<Vec<f64>>,
    pub values: Spanned<Vec<Vec3OrScalar>>,
}

/// Most lights one `[[light_grids]]` entry makes, and all of a scene's
/// `[[lights]]` and `[[light_grids]]` together.
pub const MAX_GRID_LIGHTS: u64 = 65_536;

/// `[[imports]]`: the objects, materials, lights and cameras of a glTF 2.0
/// (`.gltf`, `.glb`) or OBJ (`.obj`) file, placed in this scene. `file` is
/// relative to this file's folder. Imported materials keep their mapping
/// (`docs/IMPORT.md`) unless `material` (all of them) or `materials`
/// (imported name = native name) replace them with materials of this file.
///
/// ```no_run
/// let scene = lightmesh_scene::load("scenes/blender.toml")?;
/// # Ok::<(), lightmesh_scene::SceneError>(())
/// ```
///
/// ```toml
/// [[imports]]
/// file = "../assets/base-blender.glb"
/// transform = { scale = 2, rotate_y_deg = 90 }   # applied on top of the file's own
/// lights = false                  # drop the file's lights (default: keep them)
/// light_units = "blender"         # auto (default), photometric, blender, raw
/// materials = { ground = "marble" }   # or: material = "marble" for all
/// ```
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ImportDesc {
    pub file: Spanned<String>,
    pub transform: Option<Spanned<TransformDesc>>,
    pub lights: Option<bool>,
    pub light_units: Option<Spanned<String>>,
    /// Radius of every light of the file (glTF and OBJ lights have no
    /// size), as `[[lights]]`'s `radius`.
    pub light_radius: Option<Spanned<f64>>,
    pub material: Option<Spanned<String>>,
    #[serde(default)]
    pub materials: BTreeMap<String, Spanned<String>>,
}

/// `[light_mesh]`: the light mesh of LMM and LMM1 (soft shadows), all keys
/// optional. The mesh step `h` is `step`, or comes from a penumbra width:
/// `r = penumbra / 2`, `h = r / k` (give one of the two, not both; with
/// neither, `h` is the median object size / 16). `k` is the interpolation factor
/// `kI` (`r = h kI`, default 2, at most 16). `bounds` is the box the mesh
/// covers (default: the scene's bounds). `[[light_mesh.regions]]`
/// ([`MeshRegionDesc`]) are boxes with their own density. The command line's
/// `--mesh-step`, `--mesh-k` and `--penumbra` override the outer level.
///
/// ```
/// let scene = lightmesh_scene::parse_toml(r#"
/// # [camera]
/// # position = [0, 1, 5]
/// # look_at = [0, 0, 0]
/// [light_mesh]
/// step = 0.05                                            # h, or instead: penumbra = 0.2
/// k = 2                                                  # kI: r = h kI
/// bounds = { min = [-10, 0, -10], max = [10, 5, 10] }    # default: the scene's bounds
/// "#, "light_mesh.toml")?;
/// let m = &scene.light_mesh;
/// assert_eq!((m.step, m.k, m.penumbra), (Some(0.05), Some(2.0), None));
/// assert_eq!(m.bounds.unwrap().max.y, 5.0);
/// # Ok::<(), lightmesh_scene::SceneError>(())
/// ```
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LightMeshDesc {
    /// `h`, scene units.
    pub step: Option<Spanned<f64>>,
    /// `kI`.
    pub k: Option<Spanned<f64>>,
    /// Penumbra width, instead of `step`.
    pub penumbra: Option<Spanned<f64>>,
    pub bounds: Option<Spanned<BoundsDesc>>,
    #[serde(default)]
    pub regions: Vec<Spanned<MeshRegionDesc>>,
    /// `false`: the paper's method (a box average of radius `r = h kI`
    /// everywhere) instead of penumbrae from the lights' sizes.
    pub adaptive: Option<bool>,
    /// Lattices per level of the adaptive mesh (`h, 2h, 4h, ...`).
    pub levels: Option<Spanned<i64>>,
    /// The adaptive mesh's weights: `"smooth"` (default) or `"box"`.
    pub weights: Option<Spanned<String>>,
}

/// An axis-aligned box, `{ min = [x, y, z], max = [x, y, z] }`; `min` may not
/// be above `max` on any axis.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BoundsDesc {
    pub min: Spanned<[f64; 3]>,
    pub max: Spanned<[f64; 3]>,
}

/// `[[light_mesh.regions]]`: a box from `min` to `max` with its own mesh
/// density: `step` or `penumbra`, and `k`, as in `[light_mesh]`. What a region
/// leaves out comes from the outer level (its `k`, and its `h` unless the
/// region gives a penumbra). A shading point uses the smallest region that
/// holds it, else the outer level. `name` (in reports and errors) defaults to
/// `region_INDEX`.
///
/// ```
/// let scene = lightmesh_scene::parse_toml(r#"
/// # [camera]
/// # position = [0, 1, 5]
/// # look_at = [0, 0, 0]
/// [light_mesh]
/// penumbra = 0.2
///
/// [[light_mesh.regions]]
/// name = "table"
/// min = [-1, 0, -1]
/// max = [1, 1.5, 1]
/// step = 0.02           # or penumbra; k from the outer level
///
/// [[light_mesh.regions]]
/// min = [2, 0, 2]
/// max = [3, 1, 3]
/// k = 3                 # h from the outer level
/// "#, "regions.toml")?;
/// let r = &scene.light_mesh.regions;
/// assert_eq!((r[0].name.as_str(), r[0].step, r[0].k), ("table", Some(0.02), None));
/// assert_eq!((r[1].name.as_str(), r[1].step, r[1].k), ("region_1", None, Some(3.0)));
/// # Ok::<(), lightmesh_scene::SceneError>(())
/// ```
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MeshRegionDesc {
    pub name: Option<String>,
    pub min: Spanned<[f64; 3]>,
    pub max: Spanned<[f64; 3]>,
    pub step: Option<Spanned<f64>>,
    pub k: Option<Spanned<f64>>,
    pub penumbra: Option<Spanned<f64>>,
}

impl LightMeshDesc {
    /// The core's settings: every number finite and within `f32` range (the
    /// rest, signs, ranges and `step` with `penumbra`, is
    /// [`LightMeshSettings::validate`]'s, mapped back to the file).
    fn to_settings(&self) -> R<LightMeshSettings> {
        let opt = |v: &Option<Spanned<f64>>, path: &dyn Fn() -> String| -> R<Option<f32>> {
            v.as_ref()
                .map(|v| num(v, path).map(|x| x as f32))
                .transpose()
        };
        let aabb =
            |min: &Spanned<[f64; 3]>, max: &Spanned<[f64; 3]>, p: &dyn Fn(&str) -> String| {
                Ok::<_, Invalid>(Aabb::new(
                    vec3(min, || p("min"))?.as_vec3(),
                    vec3(max, || p("max"))?.as_vec3(),
                ))
            };
        let p = |f: &str| format!("light_mesh.{f}");
        let mut regions = Vec::with_capacity(self.regions.len());
        for (i, r) in self.regions.iter().enumerate() {
            let r = r.get_ref();
            let name = r.name.clone().unwrap_or_else(|| format!("region_{i}"));
            let rp = |f: &str| region_path(i, &name, f);
            regions.push(MeshRegion {
                bounds: aabb(&r.min, &r.max, &rp)?,
                step: opt(&r.step, &|| rp("step"))?,
                k: opt(&r.k, &|| rp("k"))?,
                penumbra: opt(&r.penumbra, &|| rp("penumbra"))?,
                name,
            });
        }
        Ok(LightMeshSettings {
            step: opt(&self.step, &|| p("step"))?,
            k: opt(&self.k, &|| p("k"))?,
            penumbra: opt(&self.penumbra, &|| p("penumbra"))?,
            bounds: self
                .bounds
                .as_ref()
                .map(|b| {
                    let b = b.get_ref();
                    aabb(&b.min, &b.max, &|f| p(&format!("bounds.{f}")))
                })
                .transpose()?,
            regions,
            adaptive: self.adaptive,
            levels: match &self.levels {
                Some(n) => {
                    let max = lightmesh_core::lightmesh::MAX_LEVELS;
                    match u32::try_from(*n.get_ref()) {
                        Ok(v) if (1..=max).contains(&v) => Some(v),
                        _ => {
                            return Err(Invalid::new(
                                p("levels"),
                                format!("{} lattices per level is not in 1..={max}", n.get_ref()),
                            )
                            .at(n.span()));
                        }
                    }
                }
                None => None,
            },
            weights: self
                .weights
                .as_ref()
                .map(|w| {
                    w.get_ref()
                        .parse()
                        .map_err(|e: String| Invalid::new(p("weights"), e).at(w.span()))
                })
                .transpose()?,
        })
    }

    /// The span of `key` of the outer level (`None`) or of region `i`; the
    /// key's table where the key is absent.
    fn span_of(&self, region: Option<usize>, key: MeshKey, table: Range<usize>) -> Range<usize> {
        fn s<T>(v: &Option<Spanned<T>>) -> Option<Range<usize>> {
            v.as_ref().map(|v| v.span())
        }
        match region {
            None => match key {
                MeshKey::Step => s(&self.step),
                MeshKey::K => s(&self.k),
                MeshKey::Penumbra => s(&self.penumbra),
                MeshKey::Bounds => s(&self.bounds),
                MeshKey::Other => None,
            }
            .unwrap_or(table),
            Some(i) => match self.regions.get(i) {
                Some(r) => {
                    let d = r.get_ref();
                    match key {
                        MeshKey::Step => s(&d.step),
                        MeshKey::K => s(&d.k),
                        MeshKey::Penumbra => s(&d.penumbra),
                        MeshKey::Bounds => Some(d.min.span()),
                        MeshKey::Other => None,
                    }
                    .unwrap_or(r.span())
                }
                None => table,
            },
        }
    }
}

/// `light_mesh.regions[i] ("name").field`, as errors name a region's keys.
fn region_path(i: usize, name: &str, field: &str) -> String {
    format!("light_mesh.regions[{i}] ({name:?}).{field}")
}

/// The kind of an `[[objects]]` entry, its `type` key.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ObjectKind {
    /// `type = "sphere"`: an analytic sphere, `center` (default the origin)
    /// and `radius`.
    ///
    /// ```
    /// let scene = lightmesh_scene::parse_toml(r#"
    /// # [camera]
    /// # position = [0, 1, 5]
    /// # look_at = [0, 0, 0]
    /// # [materials.red]
    /// # albedo = [0.8, 0.12, 0.1]
    /// [[objects]]
    /// type = "sphere"
    /// name = "red_sphere"
    /// material = "red"
    /// center = [-2.4, 0.7, 1.3]
    /// radius = 0.7
    /// "#, "sphere.toml")?;
    /// assert_eq!(scene.objects[0].name, "red_sphere");
    /// # Ok::<(), lightmesh_scene::SceneError>(())
    /// ```
    Sphere,
    /// `type = "mesh"`: a triangle mesh, `vertices` (points), `triangles`
    /// (triples of 0-based vertex indices) and optional `normals` (one per
    /// vertex, for smooth shading).
    ///
    /// ```
    /// let scene = lightmesh_scene::parse_toml(r#"
    /// # [camera]
    /// # position = [0, 1, 5]
    /// # look_at = [0, 0, 0]
    /// # [materials.white]
    /// # albedo = 1
    /// [[objects]]
    /// type = "mesh"
    /// material = "white"
    /// vertices = [[-1, 0, -1], [-1, 0, 1], [1, 0, 1], [1, 0, -1]]
    /// triangles = [[0, 1, 2], [0, 2, 3]]
    /// normals = [[0, 1, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0]]   # optional
    /// "#, "mesh.toml")?;
    /// assert_eq!(scene.triangle_count(), 2);
    /// # Ok::<(), lightmesh_scene::SceneError>(())
    /// ```
    Mesh,
    /// `type = "box"`: an axis-aligned box (12 triangles), `center` (default
    /// the origin) and `half_extents`; turn it with a `transform`.
    ///
    /// ```
    /// let scene = lightmesh_scene::parse_toml(r#"
    /// # [camera]
    /// # position = [0, 1, 5]
    /// # look_at = [0, 0, 0]
    /// # [materials.green]
    /// # albedo = [0.2, 0.65, 0.25]
    /// [[objects]]
    /// type = "box"
    /// material = "green"
    /// center = [2.15, 0.75, -1.65]
    /// half_extents = [0.75, 0.75, 0.75]
    /// "#, "box.toml")?;
    /// assert_eq!(scene.triangle_count(), 12);
    /// # Ok::<(), lightmesh_scene::SceneError>(())
    /// ```
    Box,
    /// `type = "quad"` (or `"plane"`): a rectangle of two triangles. Either
    /// `size = [sx, sz]` around `center` (default the origin) in the plane
    /// with `normal` (default +Y: the rectangle spans x and z), or its four
    /// `corners` in order (triangles 0-1-2 and 0-2-3).
    ///
    /// ```
    /// let scene = lightmesh_scene::parse_toml(r#"
    /// # [camera]
    /// # position = [0, 1, 5]
    /// # look_at = [0, 0, 0]
    /// # [materials.ground]
    /// # albedo = 0.75
    /// [[objects]]
    /// type = "quad"
    /// material = "ground"
    /// size = [100, 100]     # x in [-50, 50], z in [-50, 50]
    ///
    /// [[objects]]
    /// type = "quad"
    /// material = "ground"
    /// center = [0, 2, -5]
    /// size = [4, 4]
    /// normal = [0, 0, 1]    # a wall facing +Z
    ///
    /// [[objects]]
    /// type = "plane"
    /// material = "ground"
    /// corners = [[0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 0]]
    /// "#, "quad.toml")?;
    /// assert_eq!(scene.triangle_count(), 6);
    /// # Ok::<(), lightmesh_scene::SceneError>(())
    /// ```
    #[serde(alias = "plane")]
    Quad,
    /// `type = "instance"`: another placement of an earlier object's shape,
    /// named by `of`. The shape is shared, not copied (a mesh is stored and
    /// its acceleration structure built once). The instance's `transform`
    /// acts in the original's frame, as a child's in a scene graph: the
    /// copy's `world_from_object` is the original's times the instance's, so
    /// `translate` moves the copy relative to the original and a rotation
    /// turns it about the original's own origin. `material` defaults to the
    /// original's.
    ///
    /// ```
    /// let scene = lightmesh_scene::parse_toml(r#"
    /// # [camera]
    /// # position = [0, 1, 5]
    /// # look_at = [0, 0, 0]
    /// # [materials.yellow]
    /// # albedo = [0.8, 0.7, 0.2]
    /// # [materials.red]
    /// # albedo = [0.8, 0.12, 0.1]
    /// [[objects]]
    /// type = "box"
    /// name = "crate"
    /// material = "yellow"
    /// half_extents = [0.5, 0.5, 0.5]
    ///
    /// [[objects]]
    /// type = "instance"
    /// of = "crate"
    /// material = "red"
    /// transform = { translate = [2, 0, 0], rotate_y_deg = 45 }
    /// "#, "instance.toml")?;
    /// use lightmesh_core::scene::Shape;
    /// let (Shape::Mesh(a), Shape::Mesh(b)) = (&scene.objects[0].shape, &scene.objects[1].shape)
    ///     else { panic!() };
    /// assert!(std::sync::Arc::ptr_eq(a, b));
    /// # Ok::<(), lightmesh_scene::SceneError>(())
    /// ```
    Instance,
}

impl ObjectKind {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Sphere => "sphere",
            Self::Mesh => "mesh",
            Self::Box => "box",
            Self::Quad => "quad",
            Self::Instance => "instance",
        }
    }

    /// "a" or "an", for messages.
    pub fn article(self) -> &'static str {
        match self {
            Self::Instance => "an",
            _ => "a",
        }
    }

    /// The shape keys an object of this kind takes (besides `type`, `name`,
    /// `material` and `transform`, which all take).
    pub fn keys(self) -> &'static [&'static str] {
        match self {
            Self::Sphere => &["center", "radius"],
            Self::Mesh => &["vertices", "triangles", "normals"],
            Self::Box => &["center", "half_extents"],
            Self::Quad => &["center", "size", "normal", "corners"],
            Self::Instance => &["of"],
        }
    }
}

impl fmt::Display for ObjectKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// `[[objects]]`: one object. `type` says which [`ObjectKind`] it is and so
/// which of the shape keys it takes; a key of another kind is refused.
/// `name` defaults to `TYPE_INDEX` (`sphere_3`); `material` names a
/// `[materials.NAME]` table.
///
/// ```
/// let scene = lightmesh_scene::parse_toml(r#"
/// # [camera]
/// # position = [0, 1, 5]
/// # look_at = [0, 0, 0]
/// # [materials.red]
/// # albedo = [0.8, 0.12, 0.1]
/// [[objects]]
/// type = "sphere"
/// material = "red"
/// radius = 0.7
/// transform = { translate = [-2.4, 0.7, 1.3] }
/// "#, "object.toml")?;
/// assert_eq!(scene.objects[0].name, "sphere_0");
/// # Ok::<(), lightmesh_scene::SceneError>(())
/// ```
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectDesc {
    #[serde(rename = "type")]
    pub kind: Spanned<ObjectKind>,
    pub name: Option<String>,
    pub material: Option<Spanned<String>>,
    pub transform: Option<Spanned<TransformDesc>>,
    /// sphere, box, quad.
    pub center: Option<Spanned<[f64; 3]>>,
    /// sphere.
    pub radius: Option<Spanned<f64>>,
    /// mesh.
    pub vertices: Option<Spanned<Vec<Spanned<[f64; 3]>>>>,
    /// mesh.
    pub triangles: Option<Spanned<Vec<Spanned<[u32; 3]>>>>,
    /// mesh.
    pub normals: Option<Spanned<Vec<Spanned<[f64; 3]>>>>,
    /// box.
    pub half_extents: Option<Spanned<[f64; 3]>>,
    /// quad.
    pub size: Option<Spanned<[f64; 2]>>,
    /// quad.
    pub normal: Option<Spanned<[f64; 3]>>,
    /// quad.
    pub corners: Option<Spanned<[[f64; 3]; 4]>>,
    /// instance.
    pub of: Option<Spanned<String>>,
}

impl ObjectDesc {
    /// The shape keys present, with their spans.
    fn shape_keys(&self) -> Vec<(&'static str, Range<usize>)> {
        fn s<T>(v: &Option<Spanned<T>>) -> Option<Range<usize>> {
            v.as_ref().map(|v| v.span())
        }
        [
            ("center", s(&self.center)),
            ("radius", s(&self.radius)),
            ("vertices", s(&self.vertices)),
            ("triangles", s(&self.triangles)),
            ("normals", s(&self.normals)),
            ("half_extents", s(&self.half_extents)),
            ("size", s(&self.size)),
            ("normal", s(&self.normal)),
            ("corners", s(&self.corners)),
            ("of", s(&self.of)),
        ]
        .into_iter()
        .filter_map(|(k, s)| s.map(|s| (k, s)))
        .collect()
    }
}

/// `transform`: where an object's shape is placed, as an inline table or an
/// `[objects.transform]` table. Either the parts, applied in the order scale,
/// rotate about X, about Y, about Z, translate (so `world_from_object =
/// T * Rz * Ry * Rx * S`; rotations are counter-clockwise looking down the
/// axis, right-handed), or a whole `matrix`, 4x4 row-major with last row
/// `[0, 0, 0, 1]`. A transform with a zero scale is refused.
///
/// ```
/// let scene = lightmesh_scene::parse_toml(r#"
/// # [camera]
/// # position = [0, 1, 5]
/// # look_at = [0, 0, 0]
/// # [materials.yellow]
/// # albedo = [0.8, 0.7, 0.2]
/// [[objects]]
/// type = "box"
/// material = "yellow"
/// half_extents = [0.4, 1.2, 0.4]
/// transform = { rotate_y_deg = 30, translate = [-1.3, 1.2, -2.2] }
///
/// [[objects]]
/// type = "sphere"
/// material = "yellow"
/// radius = 1
/// [objects.transform]
/// scale = [2, 1, 1]           # or one number
/// rotate_x_deg = 0
/// rotate_z_deg = 90
///
/// [[objects]]
/// type = "sphere"
/// material = "yellow"
/// radius = 1
/// transform.matrix = [[1, 0, 0, 5],
///                     [0, 1, 0, 0],
///                     [0, 0, 1, 0],
///                     [0, 0, 0, 1]]
/// "#, "transform.toml")?;
/// let m = scene.objects[2].world_from_object;
/// assert_eq!(m.translation.x, 5.0);
/// # Ok::<(), lightmesh_scene::SceneError>(())
/// ```
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TransformDesc {
    pub translate: Option<Spanned<[f64; 3]>>,
    pub rotate_x_deg: Option<Spanned<f64>>,
    pub rotate_y_deg: Option<Spanned<f64>>,
    pub rotate_z_deg: Option<Spanned<f64>>,
    pub scale: Option<Spanned<Vec3OrScalar>>,
    pub matrix: Option<Spanned<[[f64; 4]; 4]>>,
}

/// A number `x` (meaning `[x, x, x]`) or an array of three numbers: colours
/// and scales.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(transparent)]
pub struct Vec3OrScalar(pub [f64; 3]);

impl<'de> Deserialize<'de> for Vec3OrScalar {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Vec3OrScalar;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number or an array of 3 numbers")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Self::Value, E> {
                Ok(Vec3OrScalar([v; 3]))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Self::Value, E> {
                Ok(Vec3OrScalar([v as f64; 3]))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Self::Value, E> {
                Ok(Vec3OrScalar([v as f64; 3]))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                let mut out = [0.0; 3];
                for (k, o) in out.iter_mut().enumerate() {
                    *o = seq
                        .next_element::<f64>()?
                        .ok_or_else(|| de::Error::invalid_length(k, &self))?;
                }
                if seq.next_element::<IgnoredAny>()?.is_some() {
                    return Err(de::Error::invalid_length(4, &self));
                }
                Ok(Vec3OrScalar(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// Parses the native TOML format from `text`; `file` names it in errors and,
/// without a `name` key, gives the scene its name (the file stem).
pub fn parse_toml(text: &str, file: &str) -> Result<Scene, SceneError> {
    parse_toml_with(text, file, None, &LoadOptions::default()).map(|l| l.scene)
}

/// [`parse_toml`] with the folder `[[imports]]` are found in (`None`: a
/// file with imports is refused) and the load options, keeping the
/// importers' warnings and notes.
pub fn parse_toml_with(
    text: &str,
    file: &str,
    base: Option<&Path>,
    opts: &LoadOptions,
) -> Result<Loaded, SceneError> {
    parse_toml_in(text, file, base, opts, &Budget::of_bytes(text.len()))
}

/// [`parse_toml_with`] of a file read through `budget`.
pub(crate) fn parse_toml_in(
    text: &str,
    file: &str,
    base: Option<&Path>,
    opts: &LoadOptions,
    budget: &Budget,
) -> Result<Loaded, SceneError> {
    let doc: SceneFile = toml::from_str(text).map_err(|e| toml_error(&e, text, file))?;
    doc.to_scene_in(text, file, base, opts, budget)
}

fn toml_error(e: &toml::de::Error, text: &str, file: &str) -> SceneError {
    let span = e.span();
    let mut message = crate::error::plain_message(e.message().trim_end(), "table");
    if let Some(path) = span.as_ref().and_then(|s| toml_path_at(text, s.start)) {
        message = format!("{path}: {message}");
    }
    SceneError::Parse {
        file: file.to_string(),
        location: span.map(|s| Location::from_offset(text, s.start)),
        message,
    }
}

fn is_key_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_' || c == '-'
}

/// A dotted bare key `a.b_c`, or `None`.
fn bare_key(s: &str) -> Option<&str> {
    let s = s.trim();
    (!s.is_empty()
        && s.split('.')
            .all(|part| !part.trim().is_empty() && part.trim().chars().all(is_key_char)))
    .then_some(s)
}

/// A table header line: `Some(Some((name, is_array)))` for `[a.b]` or
/// `[[a]]`, `Some(None)` for a header this reader cannot name (quoted keys),
/// `None` for any other line.
fn header(line: &str) -> Option<Option<(&str, bool)>> {
    let t = line.trim();
    let t = match t.find('#') {
        Some(i) => t[..i].trim_end(),
        None => t,
    };
    if !(t.starts_with('[') && t.ends_with(']') && t.len() > 2) || t.contains([',', '=']) {
        return None;
    }
    if let Some(inner) = t.strip_prefix("[[").and_then(|t| t.strip_suffix("]]")) {
        return Some(bare_key(inner).map(|k| (k, true)));
    }
    let inner = &t[1..t.len() - 1];
    Some(bare_key(inner).map(|k| (k, false)))
}

/// A dotted table name with the blanks around its dots removed.
fn normalized(name: &str) -> String {
    name.split('.').map(str::trim).collect::<Vec<_>>().join(".")
}

/// Best effort at the dotted path of the value at byte `offset` of a TOML
/// text, for parse errors: the last table header above it (arrays of tables
/// numbered, `objects[2]`, `light_mesh.regions[0]`) and the keys that lead to
/// the value within that table ([`keys_at`]: `radius`, or `bounds.min` inside
/// an inline table). Only plain layouts are recognised; anything else gives
/// less or nothing, never a wrong guess.
fn toml_path_at(text: &str, offset: usize) -> Option<String> {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[offset..].find('\n').map_or(text.len(), |i| offset + i);
    // The header: this line if it is one (then no keys), else the nearest
    // above, whose table's body runs from the end of its line to `offset`.
    let this_line = &text[line_start..line_end];
    let (found, header_end, keys) = if let Some(h) = header(this_line) {
        (Some(h), line_end, Vec::new())
    } else {
        let mut found = None;
        let mut body_start = 0;
        let mut pos = 0;
        for line in text[..line_start].split_inclusive('\n') {
            pos += line.len();
            if let Some(h) = header(line) {
                found = Some(h);
                body_start = pos;
            }
        }
        let keys = keys_at(&text[body_start..offset]).unwrap_or_default();
        (found, line_start, keys)
    };
    let above = &text[..header_end];
    let (name, is_array) = match found {
        // Under a header that cannot be named, a bare key would mislead.
        Some(None) => return None,
        Some(Some((name, is_array))) => (Some(normalized(name)), is_array),
        None => (None, false),
    };
    let count = |table: &str| {
        above
            .lines()
            .filter(|l| matches!(header(l), Some(Some((n, true))) if normalized(n) == table))
            .count()
    };
    let table = name.map(|name| {
        let first = name.split('.').next().unwrap_or(&name).to_string();
        let rest = &name[first.len()..];
        match count(&first) {
            // Within an array of tables: `objects[2].transform`.
            n if n > 0 && (is_array || !rest.is_empty()) => format!("{first}[{}]{rest}", n - 1),
            // An array of tables inside a plain table: `light_mesh.regions[0]`.
            _ if is_array && !rest.is_empty() => format!("{name}[{}]", count(&name) - 1),
            _ => name.clone(),
        }
    });
    let keys = keys.join(".");
    match (table, keys.is_empty()) {
        (Some(t), false) => Some(format!("{t}.{keys}")),
        (Some(t), true) => Some(t),
        (None, false) => Some(keys),
        (None, true) => None,
    }
}

/// The keys that lead, within one table, to the end of `body` (the text of
/// the table from just after its header): `[]` at a key of the table itself,
/// `["radius"]` in `radius = ...`, `["bounds", "min"]` in `bounds = { min = [`
/// (inline tables may span lines, as TOML 1.1 allows, and so may arrays).
/// Keys inside an inline table within an array are not followed (the path
/// stops at the array); `None` where the scan meets what it does not read
/// (quoted keys, unbalanced brackets).
fn keys_at(body: &str) -> Option<Vec<&str>> {
    enum Frame {
        Array,
        /// An inline table; the number of keys leading to it.
        Inline(usize),
    }
    let b = body.as_bytes();
    let mut keys: Vec<&str> = Vec::new();
    let mut frames: Vec<Frame> = Vec::new();
    let mut expect_key = true;
    let mut i = 0;
    let skip_comment = |i: usize| {
        b[i..]
            .iter()
            .position(|&c| c == b'\n')
            .map_or(b.len(), |n| i + n)
    };
    while i < b.len() {
        let c = b[i];
        if expect_key {
            match c {
                b' ' | b'\t' | b'\r' | b'\n' | b',' => i += 1,
                b'#' => i = skip_comment(i),
                b'}' => {
                    let Some(Frame::Inline(base)) = frames.pop() else {
                        return None;
                    };
                    keys.truncate(base);
                    expect_key = false;
                    i += 1;
                }
                _ => {
                    let Some(eq) = b[i..].iter().position(|&c| c == b'=') else {
                        // Within a key: the path is the table's.
                        return Some(keys);
                    };
                    let key = &body[i..i + eq];
                    if !key.chars().all(|c| is_key_char(c) || " \t.".contains(c)) {
                        return None;
                    }
                    let parts: Vec<&str> = key.split('.').map(str::trim).collect();
                    if parts.iter().any(|p| p.is_empty()) {
                        return None;
                    }
                    if !frames.iter().any(|f| matches!(f, Frame::Array)) {
                        keys.extend(parts);
                    }
                    expect_key = false;
                    i += eq + 1;
                }
            }
            continue;
        }
        match c {
            b'"' | b'\'' => {
                let triple = b[i..].starts_with(&[c, c, c]);
                let mut j = i + if triple { 3 } else { 1 };
                loop {
                    if j >= b.len() || (!triple && b[j] == b'\n') {
                        // Within the string.
                        return Some(keys);
                    }
                    if c == b'"' && b[j] == b'\\' {
                        j += 2;
                    } else if b[j] == c && (!triple || b[j..].starts_with(&[c, c, c])) {
                        j += if triple { 3 } else { 1 };
                        // A closing `"""` may be followed by up to two quotes
                        // that belong to the string.
                        while triple && j < b.len() && b[j] == c {
                            j += 1;
                        }
                        break;
                    } else {
                        j += 1;
                    }
                }
                i = j;
                continue;
            }
            b'#' => {
                i = skip_comment(i);
                continue;
            }
            b'[' => frames.push(Frame::Array),
            b']' => match frames.pop() {
                Some(Frame::Array) => {}
                _ => return None,
            },
            b'{' => {
                frames.push(Frame::Inline(keys.len()));
                expect_key = true;
            }
            b'}' => {
                let Some(Frame::Inline(base)) = frames.pop() else {
                    return None;
                };
                keys.truncate(base);
            }
            b',' => {
                if let Some(Frame::Inline(base)) = frames.last() {
                    keys.truncate(*base);
                    expect_key = true;
                }
            }
            b'\n' if frames.is_empty() => {
                keys.clear();
                expect_key = true;
            }
            _ => {}
        }
        i += 1;
    }
    Some(keys)
}

type R<T> = Result<T, Invalid>;

fn num(v: &Spanned<f64>, path: impl FnOnce() -> String) -> R<f64> {
    to_f32(*v.get_ref())
        .map(|_| *v.get_ref())
        .map_err(|m| Invalid::new(path(), m).at(v.span()))
}

fn finite3(v: [f64; 3], span: Range<usize>, path: impl FnOnce() -> String) -> R<DVec3> {
    crate::error::to_f32x3(v)
        .map(|_| DVec3::from_array(v))
        .map_err(|m| Invalid::new(path(), m).at(span))
}

fn vec3(v: &Spanned<[f64; 3]>, path: impl FnOnce() -> String) -> R<DVec3> {
    finite3(*v.get_ref(), v.span(), path)
}

fn color(v: &Spanned<Vec3OrScalar>, path: impl FnOnce() -> String) -> R<DVec3> {
    let c = v.get_ref().0;
    let p = path();
    let c = finite3(c, v.span(), || p.clone())?;
    if c.min_element() < 0.0 {
        return Err(Invalid::new(
            p,
            format!("{} has a negative component", fmt3(c.to_array())),
        )
        .at(v.span()));
    }
    Ok(c)
}

fn non_negative(v: &Spanned<f64>, path: impl FnOnce() -> String) -> R<f64> {
    let p = path();
    let x = num(v, || p.clone())?;
    if x < 0.0 {
        return Err(Invalid::new(p, format!("{} is negative", fmt_num(x))).at(v.span()));
    }
    Ok(x)
}

/// `[animation]` over the finished `scene` (imports included).
fn animation(a: &Spanned<AnimationDesc>, scene: &Scene) -> R<Animation> {
    let d = a.get_ref();
    let fps = match &d.fps {
        Some(f) => {
            let v = num(f, || "animation.fps".into())?;
            if !(v > 0.0 && v <= 1000.0) {
                return Err(Invalid::new(
                    "animation.fps",
                    format!("{} is not in (0, 1000]", fmt_num(v)),
                )
                .at(f.span()));
            }
            v as f32
        }
        None => 24.0,
    };
    let mut tracks = Vec::with_capacity(d.tracks.len());
    let mut last = 0.0f32;
    for (i, t) in d.tracks.iter().enumerate() {
        let name = format!("animation.tracks[{i}]");
        let p = |f: &str| format!("{name}.{f}");
        let t = t.get_ref();
        let target = target(t.target.get_ref(), scene)
            .map_err(|m| Invalid::new(p("target"), m).at(t.target.span()))?;
        let interpolation = match t
            .interpolation
            .as_ref()
            .map(|s| (s.get_ref().as_str(), s.span()))
        {
            None | Some(("linear", _)) => Interpolation::Linear,
            Some(("smooth", _)) => Interpolation::Smooth,
            Some(("step", _)) => Interpolation::Step,
            Some((other, span)) => {
                return Err(Invalid::new(
                    p("interpolation"),
                    format!("unknown interpolation {other:?} (expected linear, smooth or step)"),
                )
                .at(span));
            }
        };
        let mut times = Vec::with_capacity(t.times.get_ref().len());
        for (k, &x) in t.times.get_ref().iter().enumerate() {
            let x = to_f32(x)
                .map_err(|m| Invalid::new(p(&format!("times[{k}]")), m).at(t.times.span()))?;
            times.push(x);
        }
        let mut values = Vec::with_capacity(t.values.get_ref().len());
        for (k, v) in t.values.get_ref().iter().enumerate() {
            let v = crate::error::to_f32x3(v.0)
                .map_err(|m| Invalid::new(p(&format!("values[{k}]")), m).at(t.values.span()))?;
            let v = Vec3::from_array(v);
            target
                .check(v)
                .map_err(|m| Invalid::new(p(&format!("values[{k}]")), m).at(t.values.span()))?;
            values.push(if target.is_rotation() {
                let r = v * (std::f32::consts::PI / 180.0);
                Value::Rotation(
                    Quat::from_rotation_z(r.z)
                        * Quat::from_rotation_y(r.y)
                        * Quat::from_rotation_x(r.x),
                )
            } else {
                Value::Vec(v)
            });
        }
        if let Some(&x) = times.last() {
            last = last.max(x);
        }
        tracks.push(Track {
            target,
            interpolation,
            times,
            values,
            name,
        });
    }
    let duration = match &d.duration {
        Some(v) => non_negative(v, || "animation.duration".into())? as f32,
        None => last,
    };
    Ok(Animation {
        fps,
        duration,
        tracks,
        nodes: None,
    })
}

/// An animation target named as in the file.
fn target(s: &str, scene: &Scene) -> Result<Target, String> {
    let bad = || {
        format!(
            "unknown target {s:?} (expected camera.position|look_at|hfov, lights[I].position|direction|color|intensity, materials.NAME.albedo|ks|n|kr or objects.NAME.translate|rotate_deg|scale)"
        )
    };
    if let Some(f) = s.strip_prefix("camera.") {
        return match f {
            "position" => Ok(Target::CameraPosition),
            "look_at" => Ok(Target::CameraLookAt),
            "hfov" => Ok(Target::CameraHfov),
            _ => Err(bad()),
        };
    }
    if let Some(rest) = s.strip_prefix("lights[") {
        let (i, f) = rest.split_once("].").ok_or_else(bad)?;
        let i: usize = i.parse().map_err(|_| bad())?;
        if i >= scene.lights.len() {
            return Err(format!(
                "light {i} does not exist (the scene has {})",
                scene.lights.len()
            ));
        }
        return match f {
            "position" => Ok(Target::LightPosition(i)),
            "direction" => Ok(Target::LightDirection(i)),
            "color" => Ok(Target::LightColor(i)),
            "intensity" => Ok(Target::LightIntensity(i)),
            _ => Err(bad()),
        };
    }
    // NAME may hold dots: the field is after the last one.
    let (head, field) = s.rsplit_once('.').ok_or_else(bad)?;
    if let Some(name) = head.strip_prefix("materials.") {
        let i = scene
            .materials
            .iter()
            .position(|m| m.name == name)
            .ok_or_else(|| format!("no material named {name:?}"))?;
        return match field {
            "albedo" => Ok(Target::MaterialAlbedo(i)),
            "ks" => Ok(Target::MaterialKs(i)),
            "n" => Ok(Target::MaterialN(i)),
            "kr" => Ok(Target::MaterialKr(i)),
            _ => Err(bad()),
        };
    }
    if let Some(name) = head.strip_prefix("objects.") {
        let found: Vec<usize> = (0..scene.objects.len())
            .filter(|&i| scene.objects[i].name == name)
            .collect();
        let i = match found[..] {
            [i] => i,
            [] => return Err(format!("no object named {name:?}")),
            _ => {
                return Err(format!(
                    "{} objects are named {name:?}: give the one to animate its own name",
                    found.len()
                ));
            }
        };
        return match field {
            "translate" => Ok(Target::ObjectTranslate(i)),
            "rotate_deg" => Ok(Target::ObjectRotate(i)),
            "scale" => Ok(Target::ObjectScale(i)),
            _ => Err(bad()),
        };
    }
    Err(bad())
}

/// `lights[i]`.
fn light(i: usize, l: &Spanned<LightDesc>) -> R<Light> {
    let span = l.span();
    let l = l.get_ref();
    let p = |f: &str| format!("lights[{i}].{f}");
    let kind = l.kind.as_ref().map_or(LightType::Point, |k| *k.get_ref());
    let name = match kind {
        LightType::Point => "point",
        LightType::Spot => "spot",
        LightType::Directional => "directional",
    };
    let needs = |k: &str| {
        Invalid::new(
            format!("lights[{i}]"),
            format!("a {name} light needs `{k}`"),
        )
        .at(span.clone())
    };
    let refuses = |k: &str, s: Range<usize>| {
        Invalid::new(p(k), format!("is not a key of a {name} light")).at(s)
    };
    let unit = |v: &Spanned<[f64; 3]>| -> R<Vec3> {
        let d = vec3(v, || p("direction"))?;
        if d.length() == 0.0 {
            return Err(Invalid::new(p("direction"), "is zero").at(v.span()));
        }
        Ok(d.normalize().as_vec3())
    };
    let position = match (&l.position, kind) {
        (Some(v), LightType::Directional) => return Err(refuses("position", v.span())),
        (Some(v), _) => vec3(v, || p("position"))?.as_vec3(),
        (None, LightType::Directional) => Vec3::ZERO,
        (None, _) => return Err(needs("position")),
    };
    if kind != LightType::Spot {
        for (k, v) in [
            ("inner_cone_deg", &l.inner_cone_deg),
            ("outer_cone_deg", &l.outer_cone_deg),
        ] {
            if let Some(v) = v {
                return Err(refuses(k, v.span()));
            }
        }
    }
    let kind = match kind {
        LightType::Point => {
            if let Some(d) = &l.direction {
                return Err(refuses("direction", d.span()));
            }
            LightKind::Point
        }
        LightType::Spot => {
            let direction = unit(l.direction.as_ref().ok_or_else(|| needs("direction"))?)?;
            let inner = l
                .inner_cone_deg
                .as_ref()
                .map_or(Ok(0.0), |v| non_negative(v, || p("inner_cone_deg")))?;
            let outer = l
                .outer_cone_deg
                .as_ref()
                .map_or(Ok(45.0), |v| non_negative(v, || p("outer_cone_deg")))?;
            if !(inner < outer && outer <= 90.0) {
                let s = l
                    .outer_cone_deg
                    .as_ref()
                    .or(l.inner_cone_deg.as_ref())
                    .map_or(span.clone(), |v| v.span());
                return Err(Invalid::new(
                    p("outer_cone_deg"),
                    format!(
                        "cones of {} and {} degrees are not 0 <= inner < outer <= 90",
                        fmt_num(inner),
                        fmt_num(outer)
                    ),
                )
                .at(s));
            }
            LightKind::Spot {
                direction,
                inner_cone: (inner as f32).to_radians(),
                outer_cone: (outer as f32).to_radians().min(std::f32::consts::FRAC_PI_2),
            }
        }
        LightType::Directional => LightKind::Directional {
            direction: unit(l.direction.as_ref().ok_or_else(|| needs("direction"))?)?,
        },
    };
    let range = match &l.range {
        Some(r) if kind_is_directional(&kind) => return Err(refuses("range", r.span())),
        Some(r) => {
            let v = num(r, || p("range"))?;
            if v <= 0.0 {
                return Err(Invalid::new(
                    p("range"),
                    format!("{} is not a distance > 0", fmt_num(v)),
                )
                .at(r.span()));
            }
            Some(v as f32)
        }
        None => None,
    };
    let radius = match &l.radius {
        Some(r) if kind_is_directional(&kind) => return Err(refuses("radius", r.span())),
        Some(r) => Some(light_radius(r, || p("radius"))?),
        None => None,
    };
    Ok(Light {
        position,
        color: l
            .color
            .as_ref()
            .map_or(Ok(DVec3::ONE), |c| color(c, || p("color")))?
            .as_vec3(),
        intensity: non_negative(&l.intensity, || p("intensity"))? as f32,
        kind,
        range,
        radius,
    })
}

/// A light's `radius`: finite and >= 0, within `f32`.
fn light_radius(r: &Spanned<f64>, path: impl FnOnce() -> String) -> R<f32> {
    Ok(non_negative(r, path)? as f32)
}

fn kind_is_directional(k: &LightKind) -> bool {
    matches!(k, LightKind::Directional { .. })
}

/// `light_grids[i]`, appended to `lights`.
fn light_grid(i: usize, g: &Spanned<LightGridDesc>, lights: &mut Vec<Light>) -> R<()> {
    let g = g.get_ref();
    let p = |f: &str| format!("light_grids[{i}].{f}");
    let min = vec3(&g.min, || p("min"))?;
    let max = vec3(&g.max, || p("max"))?;
    if min.cmpgt(max).any() {
        return Err(Invalid::new(p("max"), "is below `min` on some axis").at(g.max.span()));
    }
    let count = *g.count.get_ref();
    let total = count.iter().map(|&c| c as u64).product::<u64>();
    if total == 0 || total > MAX_GRID_LIGHTS {
        return Err(Invalid::new(
            p("count"),
            format!("{total} lights is not in 1..={MAX_GRID_LIGHTS}"),
        )
        .at(g.count.span()));
    }
    // The cap is on the scene, not on each grid: many small grids cannot
    // add up to millions of lights.
    if lights.len() as u64 + total > MAX_GRID_LIGHTS {
        return Err(Invalid::new(
            p("count"),
            format!(
                "{total} more lights would make {} in the scene, over the limit of {MAX_GRID_LIGHTS}",
                lights.len() as u64 + total
            ),
        )
        .at(g.count.span()));
    }
    let color = g
        .color
        .as_ref()
        .map_or(Ok(DVec3::ONE), |c| color(c, || p("color")))?
        .as_vec3();
    let intensity = non_negative(&g.intensity, || p("intensity"))? as f32;
    let radius = g
        .radius
        .as_ref()
        .map(|r| light_radius(r, || p("radius")))
        .transpose()?;
    let n = DVec3::new(count[0] as f64, count[1] as f64, count[2] as f64);
    for z in 0..count[2] {
        for y in 0..count[1] {
            for x in 0..count[0] {
                let t = (DVec3::new(x as f64, y as f64, z as f64) + 0.5) / n;
                lights.push(Light {
                    radius,
                    ..Light::point((min + (max - min) * t).as_vec3(), color, intensity)
                });
            }
        }
    }
    Ok(())
}

fn to_affine(m: DAffine3) -> Affine3A {
    Affine3A::from_mat3_translation(m.matrix3.as_mat3(), m.translation.as_vec3())
}

impl TransformDesc {
    /// `world_from_object` of this transform; `path` is the key's path.
    fn to_affine(&self, path: &str, span: Range<usize>) -> R<DAffine3> {
        let p = |f: &str| format!("{path}.{f}");
        let m = if let Some(mat) = &self.matrix {
            let parts = [
                ("translate", self.translate.is_some()),
                ("rotate_x_deg", self.rotate_x_deg.is_some()),
                ("rotate_y_deg", self.rotate_y_deg.is_some()),
                ("rotate_z_deg", self.rotate_z_deg.is_some()),
                ("scale", self.scale.is_some()),
            ];
            if let Some((k, _)) = parts.iter().find(|(_, present)| *present) {
                return Err(Invalid::new(
                    p("matrix"),
                    format!("cannot be combined with `{k}` (give either a matrix or the parts)"),
                )
                .at(mat.span()));
            }
            let rows = mat.get_ref();
            for (i, row) in rows.iter().enumerate() {
                for (j, &x) in row.iter().enumerate() {
                    to_f32(x).map_err(|m| {
                        Invalid::new(p(&format!("matrix[{i}][{j}]")), m).at(mat.span())
                    })?;
                }
            }
            if rows[3] != [0.0, 0.0, 0.0, 1.0] {
                return Err(Invalid::new(
                    p("matrix"),
                    format!(
                        "the last row is [{}, {}, {}, {}], not [0, 0, 0, 1] (projective transforms are not supported)",
                        fmt_num(rows[3][0]),
                        fmt_num(rows[3][1]),
                        fmt_num(rows[3][2]),
                        fmt_num(rows[3][3])
                    ),
                )
                .at(mat.span()));
            }
            DAffine3 {
                matrix3: DMat3::from_cols_array_2d(&[
                    [rows[0][0], rows[1][0], rows[2][0]],
                    [rows[0][1], rows[1][1], rows[2][1]],
                    [rows[0][2], rows[1][2], rows[2][2]],
                ]),
                translation: DVec3::new(rows[0][3], rows[1][3], rows[2][3]),
            }
        } else {
            let scale = match &self.scale {
                Some(s) => finite3(s.get_ref().0, s.span(), || p("scale"))?,
                None => DVec3::ONE,
            };
            let angle = |a: &Option<Spanned<f64>>, k: &str| -> R<f64> {
                a.as_ref()
                    .map_or(Ok(0.0), |a| num(a, || p(k)).map(f64::to_radians))
            };
            let rx = angle(&self.rotate_x_deg, "rotate_x_deg")?;
            let ry = angle(&self.rotate_y_deg, "rotate_y_deg")?;
            let rz = angle(&self.rotate_z_deg, "rotate_z_deg")?;
            let t = match &self.translate {
                Some(t) => vec3(t, || p("translate"))?,
                None => DVec3::ZERO,
            };
            let r = DMat3::from_rotation_z(rz)
                * DMat3::from_rotation_y(ry)
                * DMat3::from_rotation_x(rx);
            DAffine3 {
                matrix3: r * DMat3::from_diagonal(scale),
                translation: t,
            }
        };
        // A zero scale; the relative test below catches nearly parallel axes.
        if m.matrix3.determinant() == 0.0 {
            return Err(Invalid::new(path, "is singular (a zero scale?)").at(span));
        }
        // Entries must survive rounding to f32, and so must the determinant
        // (the renderer inverts the matrix in f32).
        for x in m
            .matrix3
            .to_cols_array()
            .into_iter()
            .chain(m.translation.to_array())
        {
            to_f32(x).map_err(|e| Invalid::new(path, e).at(span.clone()))?;
        }
        // The same relative test as `Scene::validate`: tiny uniform scales are
        // fine, (nearly) parallel axes are not.
        let m32 = m.matrix3.as_mat3();
        let det32 = m32.determinant();
        let lengths = m32.x_axis.length() * m32.y_axis.length() * m32.z_axis.length();
        if !(det32.is_finite() && lengths.is_finite() && m32.inverse().is_finite()) {
            return Err(Invalid::new(
                path,
                "scales by too much or too little to be inverted in single precision",
            )
            .at(span));
        }
        if det32.abs() <= 1e-6 * lengths {
            return Err(Invalid::new(
                path,
                "is singular or nearly so (a zero scale, or axes nearly parallel)",
            )
            .at(span));
        }
        Ok(m)
    }
}

impl SceneFile {
    /// Converts to the runtime scene and validates it. `text` is the text the
    /// file was parsed from (its spans index into it); `file` names it in
    /// errors and, without a `name` key, gives the scene its name.
    pub fn to_scene(&self, text: &str, file: &str) -> Result<Scene, SceneError> {
        self.to_scene_with(text, file, None, &LoadOptions::default())
            .map(|l| l.scene)
    }

    /// [`SceneFile::to_scene`] with `[[imports]]` read from `base` (see
    /// [`parse_toml_with`]).
    pub fn to_scene_with(
        &self,
        text: &str,
        file: &str,
        base: Option<&Path>,
        opts: &LoadOptions,
    ) -> Result<Loaded, SceneError> {
        self.to_scene_in(text, file, base, opts, &Budget::of_bytes(text.len()))
    }

    /// [`SceneFile::to_scene_with`] within `budget` (the scene file's own
    /// bytes already counted).
    fn to_scene_in(
        &self,
        text: &str,
        file: &str,
        base: Option<&Path>,
        opts: &LoadOptions,
        budget: &Budget,
    ) -> Result<Loaded, SceneError> {
        let mut scene = self.native_scene(text, file)?;
        let mut loaded = Loaded {
            scene: scene.clone(),
            warnings: Vec::new(),
            notes: Vec::new(),
            cameras: Vec::new(),
            animation: None,
        };
        let mut cameras = Vec::new();
        // The imports' animations: their node graphs side by side, each
        // under a root holding its import's transform.
        let mut graph: Option<NodeGraph> = None;
        let mut imported_duration = 0.0f32;
        // A file imported several times (by any spelling of its path) is
        // read once, and its meshes are shared (instances of the two-level
        // structure).
        let mut cache = HashMap::new();
        for (i, import) in self.imports.iter().enumerate() {
            let at = |e: Invalid| e.into_error(file, text);
            let mut part = self
                .import(i, import, base, &mut cache, budget, &mut scene)
                .map_err(at)??;
            match part
                .animation
                .take()
                .and_then(|a| Some((a.duration, a.nodes?)))
            {
                Some((duration, g)) => {
                    imported_duration = imported_duration.max(duration);
                    let offset = graph.get_or_insert_default().extend(g);
                    for c in &mut part.cameras {
                        c.node = c.node.map(|n| n + offset);
                    }
                }
                None => {
                    for c in &mut part.cameras {
                        c.node = None;
                    }
                }
            }
            let imported = part.file.clone();
            loaded
                .warnings
                .extend(part.warnings.iter().map(|w| format!("{imported}: {w}")));
            loaded
                .notes
                .extend(part.notes.iter().map(|w| format!("{imported}: {w}")));
            cameras.extend(part.cameras);
        }
        // The node of the chosen camera, if it is an animated import's.
        let mut camera_node = None;
        scene.camera = match (&opts.camera, &self.camera) {
            (Some(want), _) => {
                let c = crate::import::find_camera(&cameras, want, file, "imported camera")?;
                camera_node = c.node;
                c.camera.clone()
            }
            (None, Some(_)) => scene.camera,
            (None, None) => match cameras.first() {
                Some(c) => {
                    loaded
                        .notes
                        .push(format!("camera {:?} of the first import", c.name));
                    camera_node = c.node;
                    c.camera.clone()
                }
                None => {
                    loaded
                        .notes
                        .push("no [camera]: a default camera frames the scene".into());
                    crate::import::default_camera(scene.bounds(), 640, 480)
                }
            },
        };
        scene.validate().map_err(|e| SceneError::Invalid {
            file: file.to_string(),
            location: None,
            path: e.path,
            message: e.message,
        })?;
        if let Some(g) = &mut graph {
            g.camera = camera_node;
        }
        if let Some(a) = &self.animation {
            let mut animation = animation(a, &scene).map_err(|e| e.into_error(file, text))?;
            if let Some(g) = graph {
                // Without a duration the animation lasts until the last
                // key, the imports' included.
                if a.get_ref().duration.is_none() {
                    animation.duration = animation.duration.max(imported_duration);
                }
                animation.nodes = Some(g);
            }
            animation.validate(&scene).map_err(|e| {
                let track = e
                    .path
                    .strip_prefix("animation.tracks[")
                    .and_then(|r| r.split(']').next())
                    .and_then(|i| i.parse::<usize>().ok());
                let span = track
                    .and_then(|i| a.get_ref().tracks.get(i))
                    .map_or(a.span(), |t| t.span());
                Invalid::new(e.path, e.message)
                    .at(span)
                    .into_error(file, text)
            })?;
            loaded.animation = Some(animation);
        } else if let Some(g) = graph {
            // Imported animations play without an [animation] table.
            let animation = Animation {
                fps: crate::import::DEFAULT_FPS,
                duration: imported_duration,
                tracks: Vec::new(),
                nodes: Some(g),
            };
            animation
                .validate(&scene)
                .map_err(|e| SceneError::Invalid {
                    file: file.to_string(),
                    location: None,
                    path: e.path,
                    message: e.message,
                })?;
            loaded.animation = Some(animation);
        }
        loaded.scene = scene;
        loaded.cameras = cameras;
        Ok(loaded)
    }

    /// `imports[i]` read and placed into `scene`. The outer error is this
    /// file's (a bad key), the inner the imported file's.
    fn import(
        &self,
        i: usize,
        import: &Spanned<ImportDesc>,
        base: Option<&Path>,
        cache: &mut HashMap<(std::path::PathBuf, crate::LightUnits), crate::Imported>,
        budget: &Budget,
        scene: &mut Scene,
    ) -> R<Result<crate::import::Placed, SceneError>> {
        let d = import.get_ref();
        let p = |f: &str| format!("imports[{i}].{f}");
        let Some(base) = base else {
            return Err(Invalid::new(
                p("file"),
                "imports are read relative to the scene file's folder; load the scene from a file",
            )
            .at(d.file.span()));
        };
        let mut options = crate::import::ImportOptions::default();
        if let Some(u) = &d.light_units {
            options.light_units = u
                .get_ref()
                .parse()
                .map_err(|e: String| Invalid::new(p("light_units"), e).at(u.span()))?;
        }
        let transform = match &d.transform {
            Some(t) => t.get_ref().to_affine(&p("transform"), t.span())?,
            None => DAffine3::IDENTITY,
        };
        let material_ids: HashMap<&str, u32> = self
            .materials
            .keys()
            .enumerate()
            .map(|(i, k)| (k.as_str(), i as u32))
            .collect();
        let native = |m: &Spanned<String>, f: &str| -> R<u32> {
            material_ids
                .get(m.get_ref().as_str())
                .copied()
                .ok_or_else(|| {
                    Invalid::new(p(f), unknown_material(m.get_ref(), self.materials.keys()))
                        .at(m.span())
                })
        };
        let all = d
            .material
            .as_ref()
            .map(|m| native(m, "material"))
            .transpose()?;
        let mut by_name = HashMap::new();
        for (name, m) in &d.materials {
            by_name.insert(
                name.clone(),
                (native(m, &format!("materials.{}", key(name)))?, m.span()),
            );
        }
        let path = base.join(d.file.get_ref());
        let cache_key = (
            std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone()),
            options.light_units,
        );
        let part = match cache.get(&cache_key) {
            Some(part) => {
                // Warnings and notes were reported with the first placement.
                let mut p = part.clone();
                p.warnings.clear();
                p.notes.clear();
                p
            }
            None => match crate::load_part_in(&path, &options, budget) {
                Ok(part) => {
                    cache.insert(cache_key, part.clone());
                    part
                }
                Err(e) => return Ok(Err(e)),
            },
        };
        if let Some(name) = by_name
            .keys()
            .find(|n| !part.materials.iter().any(|m| &m.name == *n))
        {
            let (_, span) = &by_name[name];
            let names: Vec<&str> = part.materials.iter().map(|m| m.name.as_str()).collect();
            return Err(Invalid::new(
                p(&format!("materials.{}", key(name))),
                format!(
                    "{} has no material named {name:?} (its materials: {})",
                    d.file.get_ref(),
                    names.join(", ")
                ),
            )
            .at(span.clone()));
        }
        let radius = d
            .light_radius
            .as_ref()
            .map(|r| light_radius(r, || p("light_radius")))
            .transpose()?;
        let remap =
            |imported: &Material| all.or_else(|| by_name.get(&imported.name).map(|(id, _)| *id));
        let first_light = scene.lights.len();
        let placed = crate::import::place(
            part,
            &path.display().to_string(),
            to_affine(transform),
            d.lights.unwrap_or(true),
            remap,
            scene,
        );
        if let Some(r) = radius {
            for l in &mut scene.lights[first_light..] {
                if !l.is_directional() {
                    l.radius = Some(r);
                }
            }
        }
        Ok(Ok(placed))
    }

    /// The scene of this file alone (no imports), validated.
    fn native_scene(&self, text: &str, file: &str) -> Result<Scene, SceneError> {
        let scene = self.convert(file).map_err(|e| e.into_error(file, text))?;
        let locate = |s: Section| match s {
            Section::Camera => self.camera.as_ref().map(|c| c.span()),
            Section::Background => self.background.as_ref().map(|b| b.span()),
            Section::MaxDepth => self.max_depth.as_ref().map(|b| b.span()),
            Section::SoftLightRadius => self.soft_light_radius.as_ref().map(|b| b.span()),
            Section::Material(i) => self.materials.values().nth(i).map(|m| m.span()),
            Section::Object(i) => self.objects.get(i).map(|o| o.span()),
            Section::Light(i) => self.lights.get(i).map(|l| l.span()),
            Section::LightMesh(key) => self
                .light_mesh
                .as_ref()
                .map(|m| m.get_ref().span_of(None, key, m.span())),
            Section::Region(i, key) => self
                .light_mesh
                .as_ref()
                .map(|m| m.get_ref().span_of(Some(i), key, m.span())),
            Section::Other => None,
        };
        scene
            .validate()
            .map_err(|e| map_validation(e, &scene, "hfov", locate).into_error(file, text))?;
        Ok(scene)
    }

    fn convert(&self, file: &str) -> R<Scene> {
        let name = self.name.clone().unwrap_or_else(|| {
            std::path::Path::new(file)
                .file_stem()
                .map_or_else(|| "scene".to_string(), |s| s.to_string_lossy().into_owned())
        });
        let camera = match &self.camera {
            Some(c) => self.camera(c)?,
            // Replaced by `with_imports` once the objects are known.
            None => crate::import::default_camera(Aabb::EMPTY, 640, 480),
        };
        let max_depth = match &self.max_depth {
            Some(d) => {
                let v = *d.get_ref();
                if v == 0 || v > MAX_DEPTH {
                    return Err(Invalid::new(
                        "max_depth",
                        format!("{v} is not in 1..={MAX_DEPTH}"),
                    )
                    .at(d.span()));
                }
                v
            }
            None => 5,
        };
        let background = match &self.background {
            Some(b) => color(b, || "background".into())?,
            None => DVec3::ZERO,
        };
        let soft_light_radius = match &self.soft_light_radius {
            Some(r) => Some(non_negative(r, || "soft_light_radius".into())? as f32),
            None => None,
        };
        let mut materials = Vec::with_capacity(self.materials.len());
        for (mname, m) in &self.materials {
            let m = m.get_ref();
            let p = |f: &str| format!("materials.{}.{f}", key(mname));
            let opt = |v: &Option<Spanned<f64>>, f: &str, default: f64| -> R<f32> {
                v.as_ref()
                    .map_or(Ok(default), |v| non_negative(v, || p(f)))
                    .map(|x| x as f32)
            };
            materials.push(Material {
                albedo_texture: None,
                name: mname.clone(),
                albedo: color(&m.albedo, || p("albedo"))?.as_vec3(),
                ks: opt(&m.ks, "ks", 0.0)?,
                n: opt(&m.n, "n", 1.0)?,
                kr: opt(&m.kr, "kr", 0.0)?,
            });
        }
        let material_ids: HashMap<&str, u32> = self
            .materials
            .keys()
            .enumerate()
            .map(|(i, k)| (k.as_str(), i as u32))
            .collect();
        let mut objects: Vec<Object> = Vec::with_capacity(self.objects.len());
        // f64 transforms of the objects so far, for instances.
        let mut transforms: Vec<DAffine3> = Vec::with_capacity(self.objects.len());
        let mut by_name: HashMap<String, Vec<usize>> = HashMap::new();
        for (i, o) in self.objects.iter().enumerate() {
            let (obj, m) = self.object(i, o, &material_ids, &objects, &transforms, &by_name)?;
            by_name.entry(obj.name.clone()).or_default().push(i);
            objects.push(obj);
            transforms.push(m);
        }
        let mut lights = Vec::with_capacity(self.lights.len());
        for (i, l) in self.lights.iter().enumerate() {
            lights.push(light(i, l)?);
        }
        for (i, g) in self.light_grids.iter().enumerate() {
            light_grid(i, g, &mut lights)?;
        }
        let light_mesh = match &self.light_mesh {
            Some(m) => m.get_ref().to_settings()?,
            None => LightMeshSettings::default(),
        };
        Ok(Scene {
            name,
            camera,
            background: background.as_vec3(),
            max_depth,
            materials,
            objects,
            lights,
            soft_light_radius,
            light_mesh,
        })
    }

    fn camera(&self, camera: &Spanned<CameraDesc>) -> R<Camera> {
        let c = camera.get_ref();
        let p = |f: &str| format!("camera.{f}");
        let width = c.width.as_ref().map_or(640, |w| *w.get_ref());
        let height = c.height.as_ref().map_or(480, |h| *h.get_ref());
        if let Err(e) = validate_resolution(width, height) {
            let bad = |v: u32| v == 0 || v > MAX_IMAGE_SIDE;
            let spanned = |v: &Option<Spanned<u32>>| v.as_ref().map(|v| v.span());
            let (path, span) = if bad(width) {
                (p("width"), spanned(&c.width))
            } else if bad(height) {
                (p("height"), spanned(&c.height))
            } else {
                (
                    "camera".to_string(),
                    spanned(&c.width).or(spanned(&c.height)),
                )
            };
            return Err(Invalid::new(path, e.message).at(span.unwrap_or(camera.span())));
        }
        let hfov = match &c.hfov {
            Some(h) => {
                let v = num(h, || p("hfov"))?;
                if !(v > 0.0 && v < 180.0) {
                    return Err(Invalid::new(
                        p("hfov"),
                        format!("{} degrees is not in (0, 180)", fmt_num(v)),
                    )
                    .at(h.span()));
                }
                v
            }
            None => 60.0,
        };
        Ok(Camera {
            position: vec3(&c.position, || p("position"))?.as_vec3(),
            look_at: vec3(&c.look_at, || p("look_at"))?.as_vec3(),
            up: c
                .up
                .as_ref()
                .map_or(Ok(DVec3::Y), |u| vec3(u, || p("up")))?
                .as_vec3(),
            hfov_deg: hfov as f32,
            width,
            height,
        })
    }

    /// Objects[i]: its runtime object and its `world_from_object` in f64.
    fn object(
        &self,
        i: usize,
        o: &Spanned<ObjectDesc>,
        material_ids: &HashMap<&str, u32>,
        earlier: &[Object],
        transforms: &[DAffine3],
        by_name: &HashMap<String, Vec<usize>>,
    ) -> R<(Object, DAffine3)> {
        let span = o.span();
        let o = o.get_ref();
        let kind = *o.kind.get_ref();
        let name = o.name.clone().unwrap_or_else(|| format!("{kind}_{i}"));
        let base = format!("objects[{i}] ({name:?})");
        let p = |f: &str| format!("{base}.{f}");
        // Shape keys of another kind.
        for (k, s) in o.shape_keys() {
            if !kind.keys().contains(&k) {
                return Err(Invalid::new(
                    p(k),
                    format!(
                        "is not a key of {a} {kind} ({a} {kind} takes: {})",
                        kind.keys().join(", "),
                        a = kind.article()
                    ),
                )
                .at(s));
            }
        }
        let a = kind.article();
        let missing = |k: &str| {
            Invalid::new(base.clone(), format!("{a} {kind} needs `{k}`")).at(span.clone())
        };
        let material = match &o.material {
            Some(m) => Some(*material_ids.get(m.get_ref().as_str()).ok_or_else(|| {
                Invalid::new(
                    p("material"),
                    unknown_material(m.get_ref(), self.materials.keys()),
                )
                .at(m.span())
            })?),
            None if kind == ObjectKind::Instance => None,
            None => return Err(missing("material")),
        };
        let own = match &o.transform {
            Some(t) => t.get_ref().to_affine(&p("transform"), t.span())?,
            None => DAffine3::IDENTITY,
        };
        let center = || -> R<DVec3> {
            o.center
                .as_ref()
                .map_or(Ok(DVec3::ZERO), |c| vec3(c, || p("center")))
        };
        let mesh = |m: MeshBuilder| Shape::Mesh(Arc::new(m.build()));
        let (shape, material, world) = match kind {
            ObjectKind::Sphere => {
                let r = o.radius.as_ref().ok_or_else(|| missing("radius"))?;
                let radius = num(r, || p("radius"))?;
                if radius <= 0.0 {
                    return Err(Invalid::new(
                        p("radius"),
                        format!("{} is not a positive radius", fmt_num(radius)),
                    )
                    .at(r.span()));
                }
                let shape = Shape::Sphere(Sphere {
                    center: center()?.as_vec3(),
                    radius: radius as f32,
                });
                (shape, material, own)
            }
            ObjectKind::Box => {
                let h = o
                    .half_extents
                    .as_ref()
                    .ok_or_else(|| missing("half_extents"))?;
                let half = vec3(h, || p("half_extents"))?;
                if half.min_element() <= 0.0 {
                    return Err(Invalid::new(
                        p("half_extents"),
                        format!("{} must be positive", fmt3(half.to_array())),
                    )
                    .at(h.span()));
                }
                let mut b = MeshBuilder::new();
                b.add_box(center()?, half);
                (mesh(b), material, own)
            }
            ObjectKind::Quad => {
                let mut b = MeshBuilder::new();
                match (&o.corners, &o.size) {
                    (Some(c), None) => {
                        for k in ["center", "normal"] {
                            if let Some((_, s)) = o.shape_keys().into_iter().find(|(n, _)| *n == k)
                            {
                                return Err(Invalid::new(
                                    p(k),
                                    "cannot be combined with `corners` (give either corners or center, size and normal)",
                                )
                                .at(s));
                            }
                        }
                        let mut v = [DVec3::ZERO; 4];
                        for (k, corner) in c.get_ref().iter().enumerate() {
                            v[k] = finite3(*corner, c.span(), || p(&format!("corners[{k}]")))?;
                        }
                        b.quad(v);
                    }
                    (None, Some(s)) => {
                        let size = *s.get_ref();
                        for (k, &x) in size.iter().enumerate() {
                            let x = to_f32(x).map_err(|m| {
                                Invalid::new(p(&format!("size[{k}]")), m).at(s.span())
                            })?;
                            if x <= 0.0 {
                                return Err(Invalid::new(
                                    p("size"),
                                    format!(
                                        "[{}, {}] must be positive",
                                        fmt_num(size[0]),
                                        fmt_num(size[1])
                                    ),
                                )
                                .at(s.span()));
                            }
                        }
                        let normal = match &o.normal {
                            Some(n) => {
                                let v = vec3(n, || p("normal"))?;
                                let len = v.length();
                                if !(len > 1e-12 && len.is_finite()) {
                                    return Err(Invalid::new(p("normal"), "is zero").at(n.span()));
                                }
                                v / len
                            }
                            None => DVec3::Y,
                        };
                        b.add_rectangle(center()?, size, normal);
                    }
                    (Some(c), Some(_)) => {
                        return Err(Invalid::new(
                            p("corners"),
                            "cannot be combined with `size` (give either corners or center, size and normal)",
                        )
                        .at(c.span()));
                    }
                    (None, None) => return Err(missing("size` or `corners")),
                }
                (mesh(b), material, own)
            }
            ObjectKind::Mesh => {
                let vs = o.vertices.as_ref().ok_or_else(|| missing("vertices"))?;
                let ts = o.triangles.as_ref().ok_or_else(|| missing("triangles"))?;
                let mut positions = Vec::with_capacity(vs.get_ref().len());
                for (k, v) in vs.get_ref().iter().enumerate() {
                    positions.push(vec3(v, || p(&format!("vertices[{k}]")))?.as_vec3());
                }
                if ts.get_ref().is_empty() {
                    return Err(Invalid::new(
                        p("triangles"),
                        "is empty (a mesh needs at least one triangle)",
                    )
                    .at(ts.span()));
                }
                let nv = positions.len();
                let mut indices = Vec::with_capacity(ts.get_ref().len());
                for (k, t) in ts.get_ref().iter().enumerate() {
                    if let Some(&bad) = t.get_ref().iter().find(|&&x| x as usize >= nv) {
                        return Err(Invalid::new(
                            p(&format!("triangles[{k}]")),
                            format!("vertex index {bad} is out of range (the mesh has {nv} vertices, numbered from 0)"),
                        )
                        .at(t.span()));
                    }
                    indices.push(*t.get_ref());
                }
                let normals = match &o.normals {
                    None => None,
                    Some(ns) => {
                        if ns.get_ref().len() != nv {
                            return Err(Invalid::new(
                                p("normals"),
                                format!("has {} entries for {nv} vertices", ns.get_ref().len()),
                            )
                            .at(ns.span()));
                        }
                        let mut out = Vec::with_capacity(nv);
                        for (k, n) in ns.get_ref().iter().enumerate() {
                            let v = vec3(n, || p(&format!("normals[{k}]")))?;
                            if v.length_squared() == 0.0 {
                                return Err(Invalid::new(p(&format!("normals[{k}]")), "is zero")
                                    .at(n.span()));
                            }
                            out.push(v.normalize().as_vec3());
                        }
                        Some(out)
                    }
                };
                let shape = Shape::Mesh(Arc::new(TriangleMesh {
                    uvs: None,
                    positions,
                    normals,
                    indices,
                }));
                (shape, material, own)
            }
            ObjectKind::Instance => {
                let of = o.of.as_ref().ok_or_else(|| missing("of"))?;
                let target = of.get_ref().as_str();
                let j = match by_name.get(target).map(|v| v.as_slice()) {
                    Some([j]) => *j,
                    Some(js) if js.len() > 1 => {
                        return Err(Invalid::new(
                            p("of"),
                            format!("{target:?} is ambiguous: objects {js:?} are all named so"),
                        )
                        .at(of.span()));
                    }
                    _ => {
                        let later = self.objects[i + 1..]
                            .iter()
                            .any(|o| o.get_ref().name.as_deref() == Some(target));
                        let hint = if later {
                            " (it is defined later; an instance must come after its original)"
                        } else {
                            ""
                        };
                        return Err(Invalid::new(
                            p("of"),
                            format!("no earlier object is named {target:?}{hint}"),
                        )
                        .at(of.span()));
                    }
                };
                let original = &earlier[j];
                (
                    original.shape.clone(),
                    Some(material.unwrap_or(original.material)),
                    transforms[j] * own,
                )
            }
        };
        let material = material.expect("every kind but instance requires a material");
        Ok((
            Object {
                name,
                shape,
                material,
                world_from_object: to_affine(world),
            },
            world,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_of_parse_errors() {
        let text = "name = 1\n[camera]\nposition = [0, 0]\n[[objects]]\ntype = \"x\"\n\
                    [[objects]]\nradiuss = 2\n[objects.transform]\nscale = \"s\"\n\
                    [materials.red]\nks = 1\nvertices = [\n  [0, 0, 0],\n]\n";
        let at = |needle: &str| toml_path_at(text, text.find(needle).unwrap());
        assert_eq!(at("1\n").as_deref(), Some("name"));
        assert_eq!(at("[0, 0]").as_deref(), Some("camera.position"));
        assert_eq!(at("\"x\"").as_deref(), Some("objects[0].type"));
        assert_eq!(at("radiuss").as_deref(), Some("objects[1]"));
        assert_eq!(at("\"s\"").as_deref(), Some("objects[1].transform.scale"));
        assert_eq!(at("[[objects]]\nradiuss").as_deref(), Some("objects[1]"));
        assert_eq!(at("1\nvert").as_deref(), Some("materials.red.ks"));
        assert_eq!(
            toml_path_at("x = [[0, 1], [2, -1]]", 17).as_deref(),
            Some("x")
        );
        // Inside an inline table, and inside a multi-line array.
        assert_eq!(toml_path_at("t = { a = [1] }", 10).as_deref(), Some("t.a"));
        assert_eq!(at("[0, 0, 0]").as_deref(), Some("materials.red.vertices"));
    }

    #[test]
    fn paths_inside_inline_tables_and_nested_arrays_of_tables() {
        let text = "[light_mesh]\nstep = 1 # a { comment = [\nname = \"a { b = [\"\n\
                    bounds = { min = [0, 0], max = [1, 1, 1] }\nk = 'x'\n\
                    [[light_mesh.regions]]\nmin = [0, 0, 0]\n\
                    [[ light_mesh . regions ]]\nstp = 2\n\
                    t = {\n  a = { b = 1 },\n  c = \"z\",\n}\n\
                    u = [{ v = 1 }, { w = 2 }]\n";
        let at = |needle: &str| toml_path_at(text, text.find(needle).unwrap());
        assert_eq!(at("1 #").as_deref(), Some("light_mesh.step"));
        assert_eq!(at("[0, 0]").as_deref(), Some("light_mesh.bounds.min"));
        assert_eq!(at("max =").as_deref(), Some("light_mesh.bounds"));
        assert_eq!(at("[1, 1, 1]").as_deref(), Some("light_mesh.bounds.max"));
        assert_eq!(at("'x'").as_deref(), Some("light_mesh.k"));
        assert_eq!(
            at("[0, 0, 0]").as_deref(),
            Some("light_mesh.regions[0].min")
        );
        assert_eq!(at("stp").as_deref(), Some("light_mesh.regions[1]"));
        assert_eq!(at("2\n").as_deref(), Some("light_mesh.regions[1].stp"));
        assert_eq!(at("1 }").as_deref(), Some("light_mesh.regions[1].t.a.b"));
        assert_eq!(at("\"z\"").as_deref(), Some("light_mesh.regions[1].t.c"));
        assert_eq!(at("w =").as_deref(), Some("light_mesh.regions[1].u"));
        // Inside a string.
        assert_eq!(
            toml_path_at(text, text.find("{ b").unwrap()).as_deref(),
            Some("light_mesh.name")
        );
        // A quoted key: only the table.
        let text = "[light_mesh]\n\"step\" = 1\nk = 2\n";
        assert_eq!(
            toml_path_at(text, text.find('2').unwrap()).as_deref(),
            Some("light_mesh")
        );
    }

    #[test]
    fn headers_are_recognised_strictly() {
        assert_eq!(header("[camera]"), Some(Some(("camera", false))));
        assert_eq!(
            header("  [[objects]]  # a comment"),
            Some(Some(("objects", true)))
        );
        assert_eq!(
            header("[materials.red]"),
            Some(Some(("materials.red", false)))
        );
        assert_eq!(header("[materials.\"my red\"]"), Some(None));
        assert_eq!(header("[0, 1, 2],"), None);
        assert_eq!(header("[]"), None);
        assert_eq!(header("x = [1]"), None);
        // Under a header that cannot be named, nothing is guessed.
        let text = "[camera]\n[materials.\"my red\"]\nks = \"x\"\n";
        assert_eq!(toml_path_at(text, text.find("\"x\"").unwrap()), None);
    }

    #[test]
    fn vec3_or_scalar_reads_both_forms() {
        #[derive(Deserialize)]
        struct T {
            a: Vec3OrScalar,
            b: Vec3OrScalar,
        }
        let t: T = toml::from_str("a = 0.5\nb = [1, 2, 3.5]").unwrap();
        assert_eq!(t.a.0, [0.5; 3]);
        assert_eq!(t.b.0, [1.0, 2.0, 3.5]);
        assert!(toml::from_str::<T>("a = [1, 2]\nb = 1").is_err());
        assert!(toml::from_str::<T>("a = [1, 2, 3, 4]\nb = 1").is_err());
        assert!(toml::from_str::<T>("a = \"red\"\nb = 1").is_err());
    }

    #[test]
    fn transform_order_is_scale_rotate_translate() {
        let t: TransformDesc =
            toml::from_str("scale = 2\nrotate_y_deg = 90\ntranslate = [1, 0, 0]").unwrap();
        let m = t.to_affine("t", 0..0).unwrap();
        // +X scaled to 2, turned to -Z, moved by +X.
        let p = m.transform_point3(DVec3::X);
        assert!((p - DVec3::new(1.0, 0.0, -2.0)).length() < 1e-12, "{p}");
        let t: TransformDesc =
            toml::from_str("matrix = [[0, 0, 1, 5], [0, 1, 0, 6], [-1, 0, 0, 7], [0, 0, 0, 1]]")
                .unwrap();
        let m = t.to_affine("t", 0..0).unwrap();
        let p = m.transform_point3(DVec3::X);
        assert!((p - DVec3::new(5.0, 6.0, 6.0)).length() < 1e-12, "{p}");
        let t: TransformDesc = toml::from_str("scale = [1, 0, 1]").unwrap();
        assert!(
            t.to_affine("t", 0..0)
                .unwrap_err()
                .message
                .contains("singular")
        );
    }
}
