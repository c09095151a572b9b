//! OBJ/MTL import: the shared bunny, Debian's assimp test models (valid and
//! broken), bad input made from real files, a mutation test that no input
//! panics, and native scenes that import OBJ files.

use crate::common;

use std::path::{Path, PathBuf};

use lightmesh_core::scene::Shape;
use lightmesh_scene::obj::{load_obj, parse_obj};
use lightmesh_scene::{ImportOptions, LoadOptions, SceneError, load_with};

/// A fresh folder for one test.
fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lightmesh-obj-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Debian's `assimp-testmodels` OBJ folder; `None` (with a message) when it
/// is not installed, unless `LIGHTMESH_REQUIRE_ASSIMP=1` makes that a failure.
fn assimp_obj() -> Option<PathBuf> {
    let dir = PathBuf::from("/usr/share/assimp/models/OBJ");
    if dir.is_dir() {
        return Some(dir);
    }
    assert!(
        std::env::var_os("LIGHTMESH_REQUIRE_ASSIMP").is_none(),
        "LIGHTMESH_REQUIRE_ASSIMP is set but {} is missing (apt-get install assimp-testmodels)",
        dir.display()
    );
    eprintln!(
        "skipped: {} is missing (apt-get install assimp-testmodels)",
        dir.display()
    );
    None
}

fn opts() -> ImportOptions {
    ImportOptions::default()
}

fn triangles(part: &lightmesh_scene::Imported) -> usize {
    part.objects
        .iter()
        .map(|o| match &o.shape {
            Shape::Mesh(m) => m.indices.len(),
            Shape::Sphere(_) => 0,
        })
        .sum()
}

#[test]
fn the_shared_bunny_loads_whole() {
    let path = common::reference_model("bunny.obj");
    let part = load_obj(&path, &opts()).unwrap();
    assert_eq!(part.objects.len(), 1);
    let Shape::Mesh(m) = &part.objects[0].shape else {
        panic!("not a mesh")
    };
    // The asset's README: 1839 vertices, 3674 triangles, positions only.
    assert_eq!((m.positions.len(), m.indices.len()), (1839, 3674));
    assert!(m.normals.is_none() && m.uvs.is_none());
    assert!(part.warnings.is_empty(), "{:?}", part.warnings);
    // As a whole scene: a default camera and a default light, both noted.
    let loaded = load_with(&path, &LoadOptions::default()).unwrap();
    assert_eq!(loaded.scene.lights.len(), 1);
    assert!(loaded.notes.iter().any(|n| n.contains("no camera")));
    assert!(loaded.notes.iter().any(|n| n.contains("no lights")));
}

#[test]
fn assimp_models_load_with_their_materials_textures_and_warnings() {
    let Some(dir) = assimp_obj() else { return };
    let load = |name: &str| load_obj(&dir.join(name), &opts());
    // A textured model with Windows paths in its MTL (`.\wal67ar_small.jpg`).
    let spider = load("spider.obj").unwrap();
    assert_eq!(triangles(&spider), 1368);
    let textured: Vec<_> = spider
        .materials
        .iter()
        .filter_map(|m| m.albedo_texture.as_ref())
        .collect();
    assert!(textured.len() >= 5, "{}", textured.len());
    assert_eq!((textured[0].width, textured[0].height), (250, 250));
    assert!(spider.objects.iter().all(|o| match &o.shape {
        Shape::Mesh(m) => m.uvs.is_some(),
        _ => false,
    }));
    // Materials per usemtl.
    let cube = load("cube_usemtl.obj").unwrap();
    assert_eq!(triangles(&cube), 12);
    // Its two MTL materials, and the default for faces before the first `usemtl`.
    assert_eq!(cube.materials.len(), 3);
    assert_eq!(cube.objects.len(), 4);
    // Double spaces and names with spaces.
    assert_eq!(triangles(&load("box_mat_with_spaces.obj").unwrap()), 12);
    assert_eq!(triangles(&load("space_in_material_name.obj").unwrap()), 64);
    assert_eq!(triangles(&load("box_without_lineending.obj").unwrap()), 12);
    // A Latin-1 comment does not stop the file.
    assert!(triangles(&load("regr01.obj").unwrap()) > 0);
    // Unsupported parts are named, once.
    let colours = load("cube_with_vertexcolors.obj").unwrap();
    assert_eq!(colours.warnings.len(), 1);
    assert!(colours.warnings[0].contains("vertex colours"));
    let mixed = load("testmixed.obj").unwrap();
    assert!(
        mixed.warnings[0].contains("6 `p` and 6 `l`"),
        "{:?}",
        mixed.warnings
    );
    assert_eq!(triangles(&mixed), 24);
}

#[test]
fn broken_assimp_models_get_clear_errors() {
    let Some(dir) = assimp_obj() else { return };
    let err = |name: &str| load_obj(&dir.join(name), &opts()).unwrap_err().to_string();
    let e = err("box_UTF16BE.obj");
    assert!(
        e.ends_with(
            "box_UTF16BE.obj:1:1: the file is UTF-16 text; OBJ and MTL files are ASCII or UTF-8"
        ),
        "{e}"
    );
    // `+3.1+e2` is not a number: the line is named.
    let e = err("number_formats.obj");
    assert!(
        e.contains("number_formats.obj:11:1: position parse error"),
        "{e}"
    );
    // The file names `cube_mtllib_after_g.mat`, which is not there.
    let e = err("cube_mtllib_after_g.obj");
    assert!(
        e.contains("mtllib cube_mtllib_after_g.mat") && e.contains("file not found"),
        "{e}"
    );
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const QUAD: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n";

#[test]
fn bad_obj_input_names_the_file_the_place_and_the_problem() {
    let dir = temp("bad");
    let cases: &[(&str, &str)] = &[
        (
            "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n",
            "bad.obj:2:1: `v`: nan is not a finite number",
        ),
        (
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1e39 0 0\nf 1 2 3\n",
            "bad.obj:4:1: `v`: 1e39 is not a finite number",
        ),
        (
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
            "bad.obj:4:1: `f`: vertex 9 is beyond the 3 vertices",
        ),
        (
            "v 0 0 0\nv 1 0 0\nf 1 2 -3\n",
            "bad.obj:3:1: `f`: vertex -3 is beyond the 2 vertices before it",
        ),
        (
            "v 0 0 0\nv 1 0 0\nf 1 2 0\n",
            "bad.obj:3:1: `f`: vertex 0 is not an index (they count from 1)",
        ),
        ("v 0 0 0\nv 1 x 0\n", "bad.obj:2:1: position parse error"),
        (
            "mtllib ../outside.mtl\nv 0 0 0\n",
            "mtllib ../outside.mtl: \"../outside.mtl\" leaves the scene's folder",
        ),
        (
            "mtllib /etc/passwd\nv 0 0 0\n",
            "is not a relative path inside the scene's folder",
        ),
        (
            "mtllib missing.mtl\nv 0 0 0\n",
            "missing.mtl: file not found",
        ),
    ];
    for (text, want) in cases {
        let p = write(&dir, "bad.obj", text);
        let e = load_obj(&p, &opts()).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(want), "{msg:?} lacks {want:?}");
        assert!(msg.starts_with(&p.display().to_string()), "{msg}");
    }
    // A texture that is missing, or not an image.
    write(&dir, "t.mtl", "newmtl m\nKd 1 1 1\nmap_Kd nothere.png\n");
    let p = write(
        &dir,
        "tex.obj",
        &format!("mtllib t.mtl\n{QUAD}usemtl m\nf 1/1 2/2 3/3 4/4\n"),
    );
    let msg = load_obj(&p, &opts()).unwrap_err().to_string();
    assert!(
        msg.contains("materials (m).map_Kd") && msg.contains("nothere.png: file not found"),
        "{msg}"
    );
    write(&dir, "nothere.png", "not a png");
    let msg = load_obj(&p, &opts()).unwrap_err().to_string();
    assert!(
        msg.contains("materials (m).map_Kd") && msg.contains("neither PNG nor JPEG"),
        "{msg}"
    );
    // A negative colour.
    write(&dir, "t.mtl", "newmtl m\nKd 1 -1 1\n");
    let msg = load_obj(&p, &opts()).unwrap_err().to_string();
    assert!(
        msg.contains("materials (m).Kd") && msg.contains("not a finite colour >= 0"),
        "{msg}"
    );
    // Without a folder (fuzzing), external files are refused.
    let e = parse_obj(b"mtllib a.mtl\n", "mem.obj", None, &opts()).unwrap_err();
    assert!(
        e.to_string().contains("external files are not read here"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn textures_and_texture_coordinates_reach_the_material() {
    let dir = temp("tex");
    let img = image::RgbImage::from_fn(2, 2, |x, y| {
        image::Rgb(if (x + y) % 2 == 0 {
            [255, 255, 255]
        } else {
            [0, 0, 0]
        })
    });
    img.save(dir.join("check.png")).unwrap();
    write(
        &dir,
        "t.mtl",
        "newmtl m\nKd 0.5 0.5 0.5\nKs 0.2 0.3 0.1\nNs 40\nillum 3\nmap_Kd check.png\n",
    );
    let p = write(
        &dir,
        "tex.obj",
        &format!("mtllib t.mtl\n{QUAD}usemtl m\nf 1/1 2/2 3/3 4/4\n"),
    );
    let part = load_obj(&p, &opts()).unwrap();
    let m = &part.materials[0];
    assert_eq!((m.ks, m.n, m.kr), (0.3, 40.0, 0.3));
    let t = m.albedo_texture.as_ref().unwrap();
    assert_eq!((t.width, t.height), (2, 2));
    let Shape::Mesh(mesh) = &part.objects[0].shape else {
        panic!()
    };
    // OBJ's v = 0 is the image's bottom row: the core's v = 1.
    assert_eq!(mesh.uvs.as_ref().unwrap()[0].to_array(), [0.0, 1.0]);
    // Kd multiplies the texture: the texel at the top-left is white.
    let a = m.albedo_at(lightmesh_core::glam::Vec2::new(0.25, 0.25));
    assert!((a.x - 0.5).abs() < 1e-6, "{a}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A small LCG, so that the mutations are the same on every run.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
}

/// `vn 0 0 0` is no direction: said in a warning.
#[test]
fn zero_length_normals_are_warned_about() {
    let text = format!("{QUAD}vn 0 0 0\nf 1//1 2//1 3//1 4//1\n");
    let imported = parse_obj(text.as_bytes(), "z.obj", None, &opts()).unwrap();
    assert!(
        imported
            .warnings
            .iter()
            .any(|w| w.contains("zero-length normals (vn 0 0 0)")),
        "{:?}",
        imported.warnings
    );
}

#[test]
fn mutated_obj_files_never_panic() {
    let base = std::fs::read(common::reference_model("bunny.obj")).unwrap();
    let seeds: Vec<Vec<u8>> = vec![
        base[..base.len().min(4000)].to_vec(),
        format!("{QUAD}vn 0 0 1\nf 1/1/1 2/2/1 3/3/1 4/4/1\nf -1 -2 -3\n").into_bytes(),
    ];
    let tokens: [&[u8]; 10] = [
        b" ",
        b"\n",
        b"/",
        b"-",
        b"f ",
        b"v ",
        b"1e30",
        b"999999999",
        b"nan",
        b"\xff",
    ];
    let mut rng = Lcg(11);
    let mut runs = 0;
    for seed in &seeds {
        for _ in 0..300 {
            let mut s = seed.clone();
            for _ in 0..1 + rng.next() % 4 {
                let at = rng.next() as usize % s.len().max(1);
                let t = tokens[rng.next() as usize % tokens.len()];
                match rng.next() % 3 {
                    0 => s.truncate(at),
                    1 => {
                        let at = at.min(s.len());
                        let end = (at + t.len()).min(s.len());
                        s.splice(at..end, t.iter().copied());
                    }
                    _ => {
                        let at = at.min(s.len());
                        s.splice(at..at, t.iter().copied());
                    }
                }
            }
            let r = std::panic::catch_unwind(|| parse_obj(&s, "fuzz.obj", None, &opts()));
            assert!(
                r.is_ok(),
                "parse_obj panicked on {:?}",
                String::from_utf8_lossy(&s)
            );
            if let Ok(Ok(part)) = &r {
                // Whatever it accepts is a valid scene part.
                part.check("fuzz.obj").unwrap();
            }
            runs += 1;
        }
    }
    assert_eq!(runs, 600);
}

#[test]
fn native_scenes_import_obj_files_with_transforms_overrides_and_many_lights() {
    let dir = temp("native");
    std::fs::copy(common::reference_model("bunny.obj"), dir.join("bunny.obj")).unwrap();
    let scene = write(
        &dir,
        "lit.toml",
        r#"
[materials.gold]
albedo = [0.8, 0.6, 0.2]
ks = 0.5
n = 60

[[imports]]
file = "bunny.obj"
transform = { scale = 0.1, translate = [0, 1, 0] }
material = "gold"

[[imports]]
file = "bunny.obj"
transform = { scale = 0.1, translate = [2, 1, 0] }

[[light_grids]]
min = [-5, 5, -5]
max = [5, 5, 5]
count = [20, 1, 10]
intensity = 1
"#,
    );
    let loaded = load_with(&scene, &LoadOptions::default()).unwrap();
    let s = &loaded.scene;
    assert_eq!(s.lights.len(), 200);
    assert_eq!(s.objects.len(), 2);
    // The first import's material replaced by `gold`, the second's kept.
    assert_eq!(s.materials[s.objects[0].material as usize].name, "gold");
    assert_eq!(s.materials[s.objects[1].material as usize].name, "default");
    let b = s.objects[1].world_from_object.translation;
    assert_eq!(b.to_array(), [2.0, 1.0, 0.0]);
    // No camera anywhere: a default one frames the two bunnies.
    assert!(
        loaded.notes.iter().any(|n| n.contains("default camera")),
        "{:?}",
        loaded.notes
    );
    // Bad keys in an import are this file's errors, with their place.
    let bad = write(
        &dir,
        "bad.toml",
        "[[imports]]\nfile = \"bunny.obj\"\nmaterial = \"nope\"\n",
    );
    let e = load_with(&bad, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad.toml:3:12: imports[0].material: unknown material \"nope\""),
        "{e}"
    );
    let bad = write(&dir, "bad.toml", "[[imports]]\nfile = \"nothere.obj\"\n");
    let e = load_with(&bad, &LoadOptions::default()).unwrap_err();
    assert!(matches!(e, SceneError::NotFound { .. }), "{e}");
    let bad = write(
        &dir,
        "bad.toml",
        "[[imports]]\nfile = \"bunny.obj\"\nlight_units = \"lumen\"\n",
    );
    let e = load_with(&bad, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad.toml:3:15: imports[0].light_units: unknown light units"),
        "{e}"
    );
    let bad = write(
        &dir,
        "bad.toml",
        "[[light_grids]]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\ncount = [1000, 1000, 1]\nintensity = 1\n",
    );
    let e = load_with(&bad, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad.toml:4:9: light_grids[0].count: 1000000 lights is not in 1..=65536"),
        "{e}"
    );
    // --camera on a file with no imported cameras.
    let opts = LoadOptions {
        camera: Some("main".into()),
        ..Default::default()
    };
    let e = load_with(&scene, &opts).unwrap_err().to_string();
    assert!(e.contains("no imported camera named \"main\""), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn lights_take_radii_from_their_own_key_their_grid_their_import_or_the_scene() {
    let dir = temp("radii");
    std::fs::copy(
        common::reference_model("base-blender.glb"),
        dir.join("base.glb"),
    )
    .unwrap();
    let scene = write(
        &dir,
        "radii.toml",
        r#"
soft_light_radius = 0.25

[[lights]]
position = [0, 5, 0]
intensity = 10
radius = 0.3

[[lights]]
position = [1, 5, 0]
intensity = 10

[[lights]]
position = [2, 5, 0]
intensity = 10
radius = 0

[[light_grids]]
min = [-1, 6, -1]
max = [1, 6, 1]
count = [2, 1, 1]
intensity = 1
radius = 0.1

[[imports]]
file = "base.glb"
light_radius = 0.2
"#,
    );
    let s = load_with(&scene, &LoadOptions::default()).unwrap().scene;
    assert!(s.lights.len() > 5, "the export's lights are imported");
    let radii = s.light_radii();
    assert_eq!(&radii[..5], &[0.3, 0.25, 0.0, 0.1, 0.1]);
    assert!(radii[5..].iter().all(|&r| r == 0.2), "{radii:?}");
    // The import without `light_radius`: the scene's default.
    let text = std::fs::read_to_string(&scene)
        .unwrap()
        .replace("light_radius = 0.2\n", "");
    let scene = write(&dir, "default.toml", &text);
    let s = load_with(&scene, &LoadOptions::default()).unwrap().scene;
    assert!(s.light_radii()[5..].iter().all(|&r| r == 0.25));
}
