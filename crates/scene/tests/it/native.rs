//! The native format: the example scenes, the built-in `base` written as
//! `scenes/base.toml`, and the snippets of `docs/SCENE_FORMAT.md`.

use crate::common;

use std::sync::Arc;

use common::{assert_same_scene, workspace_dir};
use lightmesh_core::geometry::Aabb;
use lightmesh_core::glam::Vec3;
use lightmesh_core::lightmesh::{LightMesh, LightMeshSettings, MeshRegion};
use lightmesh_core::scene::Shape;
use lightmesh_scene::{builtin, load, parse_toml, resolve};

#[test]
fn base_toml_equals_the_builtin_base() {
    let s = load(workspace_dir().join("scenes/base.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert_same_scene(&s, &builtin("base").unwrap(), 1e-6);
}

#[test]
fn every_example_scene_loads_and_is_listed_in_the_readme() {
    let dir = workspace_dir().join("scenes");
    let readme = std::fs::read_to_string(dir.join("README.md")).expect("scenes/README.md");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name == "README.md" {
            continue;
        }
        assert!(
            readme.contains(&format!("`{name}`")),
            "scenes/README.md does not list {name}"
        );
        if matches!(
            path.extension().and_then(|e| e.to_str()),
            Some("toml" | "json")
        ) {
            let s = load(&path).unwrap_or_else(|e| panic!("{e}"));
            s.validate().unwrap();
            // The light mesh resolves (its point counts are within bounds).
            LightMesh::new(&s.light_mesh, s.bounds(), &s.lights)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            n += 1;
        }
    }
    assert!(n >= 2, "expected example scenes in {}", dir.display());
}

#[test]
fn resolve_prefers_files_then_builtins() {
    let s = resolve("street").unwrap();
    assert_eq!(s.name, "street");
    let s = resolve(
        &workspace_dir()
            .join("scenes/base.toml")
            .display()
            .to_string(),
    )
    .unwrap();
    assert_eq!(s.name, "base");
    // A file named like a built-in wins over the built-in.
    let dir = std::env::temp_dir().join(format!("lightmesh-scene-resolve-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cwd_file = dir.join("many");
    std::fs::write(&cwd_file, "not a scene").unwrap();
    let err = resolve(&cwd_file.display().to_string()).unwrap_err();
    assert!(
        matches!(
            err,
            lightmesh_scene::SceneError::UnsupportedExtension { .. }
        ),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every ```toml block of the user's guide parses; blocks without a
/// `[camera]` are snippets and get a camera and a material `white` put before them.
#[test]
fn scene_format_guide_snippets_parse() {
    let path = workspace_dir().join("docs/SCENE_FORMAT.md");
    let text = std::fs::read_to_string(&path).expect("docs/SCENE_FORMAT.md");
    let mut blocks = Vec::new();
    let mut current: Option<(usize, String)> = None;
    for (i, line) in text.lines().enumerate() {
        match &mut current {
            None if line.trim() == "```toml" => current = Some((i + 1, String::new())),
            Some((start, body)) if line.trim() == "```" => {
                blocks.push((*start, std::mem::take(body)));
                current = None;
            }
            Some((_, body)) => {
                body.push_str(line);
                body.push('\n');
            }
            None => {}
        }
    }
    assert!(
        blocks.len() >= 5,
        "expected TOML examples in {}",
        path.display()
    );
    let prelude =
        "[camera]\nposition = [0, 1, 5]\nlook_at = [0, 0, 0]\n[materials.white]\nalbedo = 1\n";
    for (line, body) in blocks {
        let full = if body.contains("[camera]") {
            body.clone()
        } else {
            // Top-level keys must come before any table.
            let (top, rest): (Vec<&str>, Vec<&str>) = {
                let first_table = body.lines().position(|l| l.trim_start().starts_with('['));
                let lines: Vec<&str> = body.lines().collect();
                match first_table {
                    Some(k) => (lines[..k].to_vec(), lines[k..].to_vec()),
                    None => (lines, Vec::new()),
                }
            };
            let defines_white = body.contains("[materials.white]");
            let prelude = if defines_white {
                "[camera]\nposition = [0, 1, 5]\nlook_at = [0, 0, 0]\n"
            } else {
                prelude
            };
            format!("{}\n{prelude}{}\n", top.join("\n"), rest.join("\n"))
        };
        if body.contains("[[imports]]") {
            // Imports read files: the block runs in a folder holding the
            // shared assets it names.
            let dir =
                std::env::temp_dir().join(format!("lightmesh-guide-{}-{line}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            for a in ["bunny.obj", "base-blender.glb"] {
                std::fs::copy(common::reference_model(a), dir.join(a)).unwrap();
            }
            let scene = dir.join("guide.toml");
            std::fs::write(&scene, &full).unwrap();
            if let Err(e) = lightmesh_scene::load_with(&scene, &Default::default()) {
                panic!("docs/SCENE_FORMAT.md, the block at line {line} does not load: {e}\n{full}");
            }
            let _ = std::fs::remove_dir_all(&dir);
            continue;
        }
        if let Err(e) = parse_toml(&full, "SCENE_FORMAT.md") {
            panic!("docs/SCENE_FORMAT.md, the block at line {line} does not parse: {e}\n{full}");
        }
    }
}

#[test]
fn instances_share_meshes_and_compose_transforms_in_the_originals_frame() {
    let s = parse_toml(
        r#"
[camera]
position = [0, 1, 5]
look_at = [0, 0, 0]
[materials.a]
albedo = 0.5
[materials.b]
albedo = 0.25
[[objects]]
type = "box"
name = "crate"
material = "a"
half_extents = [0.5, 0.5, 0.5]
transform = { translate = [1, 0, 0] }
[[objects]]
type = "instance"
of = "crate"
transform = { translate = [0, 2, 0] }
[[objects]]
type = "instance"
of = "instance_1"
material = "b"
transform = { scale = 2 }
[[objects]]
type = "sphere"
name = "ball"
material = "a"
radius = 1
transform = { rotate_y_deg = 90, translate = [5, 0, 0] }
[[objects]]
type = "instance"
of = "ball"
transform = { translate = [0, 0, -3] }
"#,
        "inst.toml",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let mesh = |i: usize| match &s.objects[i].shape {
        Shape::Mesh(m) => m.clone(),
        _ => panic!(),
    };
    assert!(Arc::ptr_eq(&mesh(0), &mesh(1)) && Arc::ptr_eq(&mesh(0), &mesh(2)));
    assert_eq!(s.objects[1].material, 0);
    assert_eq!(s.objects[2].material, 1);
    let t = |i: usize| s.objects[i].world_from_object.translation;
    assert_eq!(t(1).to_array(), [1.0, 2.0, 0.0]);
    // The instance's transform acts in the original's frame.
    assert_eq!(t(2).to_array(), [1.0, 2.0, 0.0]);
    assert_eq!(s.objects[2].world_from_object.matrix3.x_axis.x, 2.0);
    assert!(matches!(s.objects[4].shape, Shape::Sphere(_)));
    // -3 along the ball's own z, which its 90 degree turn points along -x.
    assert!(
        (t(4) - lightmesh_core::glam::Vec3A::new(2.0, 0.0, 0.0)).length() < 1e-6,
        "{}",
        t(4)
    );
    assert_eq!(s.triangle_count(), 36);
}

#[test]
fn defaults() {
    let s = parse_toml(
        "[camera]\nposition = [0, 1, 5]\nlook_at = [0, 0, 0]\n",
        "dir/plain.toml",
    )
    .unwrap();
    assert_eq!(s.name, "plain");
    assert_eq!(s.max_depth, 5);
    assert_eq!(
        (s.camera.width, s.camera.height, s.camera.hfov_deg),
        (640, 480, 60.0)
    );
    assert_eq!(s.camera.up.to_array(), [0.0, 1.0, 0.0]);
    assert_eq!(s.background.to_array(), [0.0; 3]);
    assert_eq!(s.soft_light_radius, None);
    assert_eq!(s.light_mesh, LightMeshSettings::default());
    assert!(s.objects.is_empty() && s.lights.is_empty() && s.materials.is_empty());
    let s = parse_toml(
        "[camera]\nposition = [0, 1, 5]\nlook_at = [0, 0, 0]\n[materials.m]\nalbedo = 0.5\n\
         [[lights]]\nposition = [0, 1, 0]\nintensity = 3\n",
        "x.toml",
    )
    .unwrap();
    let m = &s.materials[0];
    assert_eq!(
        (m.albedo.to_array(), m.ks, m.n, m.kr),
        ([0.5; 3], 0.0, 1.0, 0.0)
    );
    assert_eq!(s.lights[0].color.to_array(), [1.0; 3]);
}

#[test]
fn light_mesh_settings_are_read_as_written() {
    let s = parse_toml(
        r#"
[camera]
position = [0, 1, 5]
look_at = [0, 0, 0]

[light_mesh]
step = 0.05
k = 2.5
bounds = { min = [-10, 0, -10], max = [10, 5, 10] }

[[light_mesh.regions]]
name = "table"
min = [-1, 0, -1]
max = [1, 1.5, 1]
step = 0.02

[[light_mesh.regions]]
min = [2, 0.5, 2]
max = [3, 1, 3.25]
penumbra = 0.1
k = 3
"#,
        "mesh.toml",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        s.light_mesh,
        LightMeshSettings {
            step: Some(0.05),
            k: Some(2.5),
            penumbra: None,
            bounds: Some(Aabb::new(
                Vec3::new(-10.0, 0.0, -10.0),
                Vec3::new(10.0, 5.0, 10.0)
            )),
            regions: vec![
                MeshRegion {
                    name: "table".into(),
                    bounds: Aabb::new(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 1.5, 1.0)),
                    step: Some(0.02),
                    k: None,
                    penumbra: None,
                },
                MeshRegion {
                    name: "region_1".into(),
                    bounds: Aabb::new(Vec3::new(2.0, 0.5, 2.0), Vec3::new(3.0, 1.0, 3.25)),
                    step: None,
                    k: Some(3.0),
                    penumbra: Some(0.1),
                },
            ],
            ..Default::default()
        }
    );
}

#[test]
fn light_mesh_alternative_layouts() {
    let camera = "[camera]\nposition = [0, 1, 5]\nlook_at = [0, 0, 0]\n";
    let mesh = |rest: &str| {
        parse_toml(&format!("{camera}{rest}"), "mesh.toml")
            .unwrap_or_else(|e| panic!("{e}"))
            .light_mesh
    };
    // A penumbra alone; an empty section is the default.
    let m = mesh("[light_mesh]\npenumbra = 0.2\n");
    assert_eq!((m.step, m.k, m.penumbra), (None, None, Some(0.2)));
    assert_eq!(mesh("[light_mesh]\n"), LightMeshSettings::default());
    // `bounds` as a table of its own, or an inline table over several lines
    // (TOML 1.1); a degenerate (flat) box is not empty.
    let flat = Aabb::new(Vec3::new(0.0, 1.0, 0.0), Vec3::new(1.0, 1.0, 2.0));
    let m = mesh("[light_mesh.bounds]\nmin = [0, 1, 0]\nmax = [1, 1, 2]\n");
    assert_eq!(m.bounds, Some(flat));
    let m = mesh("[light_mesh]\nbounds = {\n  min = [0, 1, 0],\n  max = [1, 1, 2],\n}\n");
    assert_eq!(m.bounds, Some(flat));
    // Regions without a `[light_mesh]` header, and as an inline array.
    let m = mesh("[[light_mesh.regions]]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n");
    assert_eq!(m.regions.len(), 1);
    assert_eq!((m.regions[0].step, m.regions[0].k), (None, None));
    let m = mesh(
        "[light_mesh]\nregions = [{ name = \"a\", min = [0, 0, 0], max = [1, 1, 1], k = 4 }]\n",
    );
    assert_eq!(
        (m.regions[0].name.as_str(), m.regions[0].k),
        ("a", Some(4.0))
    );
}

#[test]
fn showcase_has_a_light_mesh_with_a_region() {
    let s = load(workspace_dir().join("scenes/showcase.toml")).unwrap_or_else(|e| panic!("{e}"));
    let m = &s.light_mesh;
    assert_eq!((m.penumbra, m.k, m.step), (Some(0.2), Some(2.0), None));
    assert_eq!(m.regions.len(), 1);
    assert_eq!(
        (m.regions[0].name.as_str(), m.regions[0].step),
        ("pillars", Some(0.02))
    );
    let mesh = LightMesh::new(m, s.bounds(), &s.lights).unwrap();
    let outer = mesh.outer().unwrap();
    assert!((outer.step - 0.05).abs() < 1e-7, "{outer:?}");
    assert_eq!(mesh.levels()[0].name, "pillars");
    assert_eq!(mesh.levels()[0].params.k, 2.0);
}

#[test]
fn light_mesh_reads_the_adaptive_keys() {
    let s = parse_toml(
        r#"
[camera]
position = [0, 1, 5]
look_at = [0, 0, 0]

[light_mesh]
adaptive = false
levels = 3
weights = "box"
"#,
        "mesh.toml",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.light_mesh.adaptive, Some(false));
    assert_eq!(s.light_mesh.levels, Some(3));
    assert_eq!(
        s.light_mesh.weights,
        Some(lightmesh_core::lightmesh::MeshWeights::Box)
    );
    let plain = parse_toml(
        "[camera]\nposition = [0, 1, 5]\nlook_at = [0, 0, 0]\n",
        "p.toml",
    )
    .unwrap();
    assert_eq!(
        plain.light_mesh.adaptive, None,
        "adaptive unless said otherwise"
    );
}
