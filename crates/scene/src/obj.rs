//! Wavefront OBJ with MTL materials, read with [`tobj`].
//!
//! Every group (`g`) and object (`o`), and every run of faces with one
//! material (`usemtl`), becomes an [`Object`] with its own mesh, in the
//! file's coordinates. Polygons are triangulated as fans. Vertex normals
//! (`vn`) give smooth shading where the faces have them; faces without are
//! flat. Texture coordinates (`vt`) are flipped to the core's convention
//! (`v = 0` is the image's last row in OBJ).
//!
//! ## Materials (MTL)
//!
//! | MTL | lightmesh |
//! |---|---|
//! | `Kd` (default 0.8 grey) | `albedo` |
//! | `map_Kd` | albedo texture (sRGB), multiplied by `Kd` |
//! | `Ks` | `ks` = its largest component |
//! | `Ns` | `n` (the Phong exponent; clamped to 1..10000) |
//! | `illum` 3 to 7 (ray-traced reflection) | `kr` = largest component of `Ks` |
//!
//! Faces with no material get a grey default. What has no counterpart is
//! named in a warning: transparency (`d`, `Tr`), emission (`Ke`), texture
//! maps other than `map_Kd`, texture options, points and lines, vertex
//! colours.
//!
//! ## Safety
//!
//! `mtllib` and `map_Kd` paths must stay inside the OBJ file's folder
//! ([`resolve_inside`]). Parse errors carry the line; a missing MTL or
//! texture file is an error naming it; non-finite numbers are refused with
//! their line.

use std::collections::HashMap;
use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use lightmesh_core::glam::{Affine3A, Vec2, Vec3};
use lightmesh_core::scene::{Filter, MAX_MESH_ELEMENTS, Material, Object, Shape, Wrap};
use lightmesh_core::shape::TriangleMesh;

use crate::error::Location;
use crate::import::{ImportOptions, Imported, resolve_inside};
use crate::input::Budget;
use crate::texture::read_texture;
use crate::{SceneError, read_in};

/// Loads an OBJ file and the MTL files it names.
pub fn load_obj(path: &Path, opts: &ImportOptions) -> Result<Imported, SceneError> {
    load_obj_in(path, opts, &Budget::default())
}

/// [`load_obj`] within the budget of the scene it is part of.
pub(crate) fn load_obj_in(
    path: &Path,
    opts: &ImportOptions,
    budget: &Budget,
) -> Result<Imported, SceneError> {
    let bytes = read_in(budget, path)?;
    let base = path.parent().unwrap_or(Path::new("."));
    parse_obj_in(
        &bytes,
        &path.display().to_string(),
        Some(base),
        opts,
        budget,
    )
}

/// Counts the lines a reader hands out, so that an error can say where it
/// stopped.
struct LineCounter<'a> {
    inner: &'a [u8],
    newlines: usize,
}

impl Read for LineCounter<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.newlines += buf[..n].iter().filter(|&&b| b == b'\n').count();
        Ok(n)
    }
}

impl BufRead for LineCounter<'_> {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        Ok(self.inner)
    }

    fn consume(&mut self, amt: usize) {
        self.newlines += self.inner[..amt].iter().filter(|&&b| b == b'\n').count();
        self.inner = &self.inner[amt..];
    }
}

fn parse_error(file: &str, line: usize, message: String) -> SceneError {
    SceneError::Parse {
        file: file.to_string(),
        location: Some(Location { line, column: 1 }),
        message,
    }
}

fn invalid(file: &str, path: impl Into<String>, message: impl Into<String>) -> SceneError {
    SceneError::Invalid {
        file: file.to_string(),
        location: None,
        path: path.into(),
        message: message.into(),
    }
}

/// OBJ and MTL text as tobj reads it best: UTF-16 refused (with a clear
/// message), other bytes that are not UTF-8 (Latin-1 comments, say)
/// replaced, each line trimmed with runs of spaces and tabs made one space,
/// and an unnamed `newmtl` named. Lines are kept one for one, so line
/// numbers stay those of the file.
fn normalize(bytes: &[u8], file: &str) -> Result<String, SceneError> {
    if bytes.starts_with(&[0xFE, 0xFF]) || bytes.starts_with(&[0xFF, 0xFE]) {
        return Err(parse_error(
            file,
            1,
            "the file is UTF-16 text; OBJ and MTL files are ASCII or UTF-8".into(),
        ));
    }
    let text = String::from_utf8_lossy(bytes);
    let mut out = String::with_capacity(text.len());
    for line in text.split('\n') {
        let mut words = line.split_whitespace();
        if let Some(first) = words.next() {
            out.push_str(first);
            let mut any = false;
            for w in words {
                out.push(' ');
                out.push_str(w);
                any = true;
            }
            if first == "newmtl" && !any {
                out.push_str(" unnamed");
            }
        }
        out.push('\n');
    }
    Ok(out)
}

/// What a first pass over the lines finds: numbers that are not finite
/// (an error, with their line), and points and lines (warned about).
fn prescan(text: &str, file: &str, out: &mut Imported) -> Result<(), SceneError> {
    let (mut points, mut lines) = (0usize, 0usize);
    // Faces of fewer than 3 vertices: how many, and the first one's line.
    let (mut short, mut first_short) = (0usize, 0usize);
    let total = text.lines().filter(|l| l.starts_with("v ")).count() as i64;
    let mut so_far = 0i64;
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        let first = words.next();
        if first == Some("v") {
            so_far += 1;
        }
        if first == Some("f") && words.clone().count() < 3 {
            short += 1;
            if short == 1 {
                first_short = i + 1;
            }
        }
        if first == Some("f") {
            // Vertex references: `i`, `i/t`, `i//n`, `i/t/n`; negative ones
            // count back from the vertices so far.
            for w in words.clone() {
                let Ok(k) = w.split('/').next().unwrap_or("").parse::<i64>() else {
                    continue;
                };
                let bad = match k {
                    0 => Some("is not an index (they count from 1)".to_string()),
                    k if k > total => Some(format!("is beyond the {total} vertices")),
                    k if k < 0 && -k > so_far => {
                        Some(format!("is beyond the {so_far} vertices before it"))
                    }
                    _ => None,
                };
                if let Some(why) = bad {
                    return Err(parse_error(file, i + 1, format!("`f`: vertex {k} {why}")));
                }
            }
        }
        match first {
            Some(kind @ ("v" | "vn" | "vt")) => {
                for w in words.take(if kind == "v" { 6 } else { 3 }) {
                    if let Ok(x) = w.parse::<f64>() {
                        if !x.is_finite() || x.abs() > f32::MAX as f64 {
                            return Err(parse_error(
                                file,
                                i + 1,
                                format!("`{kind}`: {w} is not a finite number"),
                            ));
                        }
                    }
                }
            }
            Some("p") => points += 1,
            Some("l") => lines += 1,
            _ => {}
        }
    }
    if points + lines > 0 {
        out.warn(format!(
            "points and lines: {points} `p` and {lines} `l` elements ignored (only faces are rendered)"
        ));
    }
    if short > 0 {
        let others = match short {
            1 => String::new(),
            n => format!(" and {} more", n - 1),
        };
        out.warn(format!(
            "faces of fewer than 3 vertices (line {first_short}{others}): dropped"
        ));
    }
    Ok(())
}

/// A path as an OBJ or MTL file writes it, Windows separators included.
fn portable(name: &str) -> String {
    name.replace('\\', "/")
}

/// Parses OBJ text; `base` is the folder MTL and texture paths are resolved
/// in (`None` refuses them all, for fuzzing).
pub fn parse_obj(
    bytes: &[u8],
    file: &str,
    base: Option<&Path>,
    opts: &ImportOptions,
) -> Result<Imported, SceneError> {
    parse_obj_in(bytes, file, base, opts, &Budget::of_bytes(bytes.len()))
}

fn parse_obj_in(
    bytes: &[u8],
    file: &str,
    base: Option<&Path>,
    _opts: &ImportOptions,
    budget: &Budget,
) -> Result<Imported, SceneError> {
    let mut out = Imported::default();
    let text = normalize(bytes, file)?;
    prescan(&text, file, &mut out)?;
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    // MTL files, read as tobj asks for them; errors are kept with the name.
    let mtl_error: std::cell::RefCell<Option<SceneError>> = Default::default();
    let mtl_files: std::cell::RefCell<Vec<PathBuf>> = Default::default();
    let mut reader = LineCounter {
        inner: text.as_bytes(),
        newlines: 0,
    };
    let loaded = tobj::load_obj_buf(&mut reader, &options, |name| {
        let fail = |message: String| {
            mtl_error.borrow_mut().get_or_insert(invalid(
                file,
                format!("mtllib {}", name.display()),
                message,
            ));
            Err(tobj::LoadError::OpenFileFailed)
        };
        let Some(base) = base else {
            return fail("external files are not read here".into());
        };
        let path = match resolve_inside(base, &portable(&name.to_string_lossy())) {
            Ok(p) => p,
            Err(e) => return fail(e),
        };
        let bytes = match read_in(budget, &path) {
            Ok(b) => b,
            Err(e) => return fail(e.to_string()),
        };
        mtl_files.borrow_mut().push(path.clone());
        let text = match normalize(&bytes, &path.display().to_string()) {
            Ok(t) => t,
            Err(e) => return fail(e.to_string()),
        };
        let mut r = LineCounter {
            inner: text.as_bytes(),
            newlines: 0,
        };
        match tobj::load_mtl_buf(&mut r) {
            Ok(m) => Ok(m),
            Err(e) => fail(format!("line {}: {e}", r.newlines + 1)),
        }
    });
    let line = reader.newlines.max(1);
    let (models, materials) = match loaded {
        Ok(m) => m,
        Err(e) => {
            if let Some(err) = mtl_error.into_inner() {
                return Err(err);
            }
            return Err(parse_error(file, line, e.to_string()));
        }
    };
    if let Some(err) = mtl_error.into_inner() {
        return Err(err);
    }
    let materials = materials.unwrap_or_default();
    let texture_base = mtl_files
        .borrow()
        .first()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .or_else(|| base.map(Path::to_path_buf));
    let mut ids: HashMap<usize, u32> = HashMap::new();
    for (mi, m) in materials.iter().enumerate() {
        let material = convert_material(m, file, texture_base.as_deref(), budget, &mut out)?;
        ids.insert(mi, out.materials.len() as u32);
        out.materials.push(material);
    }
    let mut default_material = None;
    for (k, model) in models.iter().enumerate() {
        let m = &model.mesh;
        if m.indices.is_empty() {
            continue;
        }
        let name = if model.name.is_empty() || model.name == "unnamed_object" {
            format!("object {k}")
        } else {
            model.name.clone()
        };
        let element = format!("objects[{k}] ({name})");
        if m.positions.len() / 3 > MAX_MESH_ELEMENTS || m.indices.len() / 3 > MAX_MESH_ELEMENTS {
            return Err(invalid(
                file,
                element,
                format!("more than {MAX_MESH_ELEMENTS} vertices or triangles"),
            ));
        }
        let positions: Vec<Vec3> = m
            .positions
            .chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect();
        let nv = positions.len();
        let normals: Option<Vec<Vec3>> = (m.normals.len() == m.positions.len()).then(|| {
            m.normals
                .chunks_exact(3)
                .map(|c| Vec3::new(c[0], c[1], c[2]).normalize_or_zero())
                .collect()
        });
        if normals.as_ref().is_some_and(|n| n.contains(&Vec3::ZERO)) {
            out.warn("zero-length normals (vn 0 0 0): where they make the interpolated normal vanish, the triangle's own normal shades");
        }
        let uvs = (m.texcoords.len() / 2 == nv && nv > 0).then(|| {
            m.texcoords
                .chunks_exact(2)
                .map(|c| Vec2::new(c[0], 1.0 - c[1]))
                .collect()
        });
        if !m.vertex_color.is_empty() {
            out.warn("vertex colours: ignored (materials give the colour)");
        }
        let mut indices = Vec::with_capacity(m.indices.len() / 3);
        for (t, c) in m.indices.chunks_exact(3).enumerate() {
            if let Some(&bad) = c.iter().find(|&&i| i as usize >= nv) {
                return Err(invalid(
                    file,
                    format!("{element}.faces[{t}]"),
                    format!("vertex index {bad} is beyond the {nv} vertices"),
                ));
            }
            indices.push([c[0], c[1], c[2]]);
        }
        let material = match m.material_id {
            Some(id) if ids.contains_key(&id) => ids[&id],
            _ => *default_material.get_or_insert_with(|| {
                out.materials
                    .push(Material::diffuse("default", Vec3::splat(0.8)));
                out.materials.len() as u32 - 1
            }),
        };
        let mesh = TriangleMesh {
            positions,
            normals,
            indices,
            uvs,
        };
        budget
            .charge_mesh(&mesh)
            .map_err(|e| invalid(file, &element, e))?;
        out.objects.push(Object {
            name,
            shape: Shape::Mesh(Arc::new(mesh)),
            material,
            world_from_object: Affine3A::IDENTITY,
        });
    }
    Ok(out)
}

fn max3(v: Option<[f32; 3]>) -> f32 {
    v.map_or(0.0, |c| c[0].max(c[1]).max(c[2]))
}

fn convert_material(
    m: &tobj::Material,
    file: &str,
    base: Option<&Path>,
    budget: &Budget,
    out: &mut Imported,
) -> Result<Material, SceneError> {
    let path = format!("materials ({})", m.name);
    let color = |c: Option<[f32; 3]>, default: f32, what: &str| -> Result<Vec3, SceneError> {
        let v = c.map_or(Vec3::splat(default), Vec3::from_array);
        if !v.is_finite() || v.min_element() < 0.0 {
            return Err(invalid(
                file,
                format!("{path}.{what}"),
                format!("{v} is not a finite colour >= 0"),
            ));
        }
        Ok(v)
    };
    let albedo = color(m.diffuse, 0.8, "Kd")?;
    let ks_color = color(m.specular, 0.0, "Ks")?;
    let ks = max3(Some(ks_color.to_array())).min(1.0);
    let n = m.shininess.unwrap_or(1.0);
    if !n.is_finite() {
        return Err(invalid(
            file,
            format!("{path}.Ns"),
            format!("{n} is not finite"),
        ));
    }
    let kr = match m.illumination_model {
        Some(3..=7) => ks,
        _ => 0.0,
    };
    if m.dissolve.is_some_and(|d| d < 1.0) {
        out.warn("MTL transparency (d, Tr): ignored, surfaces are opaque");
    }
    if m.emissive.is_some_and(|e| e.iter().any(|&c| c > 0.0)) {
        out.warn("MTL emission (Ke): ignored (only lights emit)");
    }
    for (key, t) in [
        ("map_Ka", &m.ambient_texture),
        ("map_Ks", &m.specular_texture),
        ("map_Bump/norm", &m.normal_texture),
        ("map_Ns", &m.shininess_texture),
        ("map_d", &m.dissolve_texture),
    ] {
        if t.is_some() {
            out.warn(format!("MTL {key} textures: ignored (only map_Kd is used)"));
        }
    }
    let albedo_texture = match &m.diffuse_texture {
        None => None,
        Some(spec) => {
            // `map_Kd -s 1 1 1 file.png`: options before the file name.
            let name = if spec.trim_start().starts_with('-') {
                out.warn("MTL texture options (-s, -o, -bm, ...): ignored");
                spec.split_whitespace().last().unwrap_or("")
            } else {
                spec.trim()
            };
            let element = format!("{path}.map_Kd");
            let Some(base) = base else {
                return Err(invalid(file, element, "external files are not read here"));
            };
            let p =
                resolve_inside(base, &portable(name)).map_err(|e| invalid(file, &element, e))?;
            let tex = read_texture(budget, &p, name, [Wrap::Repeat; 2], Filter::Linear)
                .map_err(|e| invalid(file, &element, e))?;
            Some(Arc::new(tex))
        }
    };
    Ok(Material {
        name: m.name.clone(),
        albedo,
        ks,
        n: n.clamp(1.0, 10_000.0),
        kr,
        albedo_texture,
    })
}
