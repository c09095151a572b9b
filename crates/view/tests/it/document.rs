//! The document: opening every kind of input, checked edits, and the save /
//! load round trip through the scene crate's own loader.

use std::path::{Path, PathBuf};

use lightmesh_core::glam::Vec3;
use lightmesh_view::{Document, ViewError};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

/// A fresh folder under the system's temporary folder.
fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lightmesh-view-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn base_toml_round_trip_moves_the_light_and_nothing_else() {
    let src = repo("scenes/base.toml");
    let mut doc = Document::open_file(&src).unwrap();
    let moved = Vec3::new(1.5, 4.25, -2.0);
    doc.set_light_position(1, moved).unwrap();
    let dir = temp_dir("round-trip");
    let saved = dir.join("edited.toml");
    doc.save(&saved).unwrap();
    assert_eq!(doc.path(), Some(saved.as_path()));
    // Only the file itself is left: the temporary was renamed.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("edited.toml")]);

    let after = lightmesh_scene::load(&saved).unwrap();
    let mut expected = lightmesh_scene::load(&src).unwrap();
    assert_ne!(expected.lights[1].position, moved);
    expected.lights[1].position = moved;
    assert_eq!(after, expected);
    assert_eq!(format!("{after:?}"), format!("{expected:?}"));
    // What the window renders is what `lightmesh render edited.toml` renders.
    assert_eq!(doc.scene().unwrap(), after);
    // And the saved file opens to the same description.
    let again = Document::open_file(&saved).unwrap();
    assert_eq!(again.description(), doc.description());
    // The file is the one written by hand, comments and all, with one line
    // changed: the moved light's position.
    let (before, after) = (
        std::fs::read_to_string(&src).unwrap(),
        std::fs::read_to_string(&saved).unwrap(),
    );
    let changed: Vec<(&str, &str)> = before
        .lines()
        .zip(after.lines())
        .filter(|(a, b)| a != b)
        .collect();
    assert_eq!(before.lines().count(), after.lines().count(), "{after}");
    assert_eq!(changed.len(), 1, "{changed:?}");
    assert!(
        changed[0].0.starts_with("position") && changed[0].1 == "position = [1.5, 4.25, -2.0]",
        "{changed:?}"
    );
}

/// A second save over a file the window saved keeps what the first kept:
/// comments survive edits of lights, the camera and the mesh, added and
/// deleted lights, and a recorded keyframe.
#[test]
fn saving_keeps_the_files_comments_through_many_edits() {
    let dir = temp_dir("comments");
    let path = dir.join("notes.toml");
    std::fs::write(
        &path,
        "# Notes on this scene.\n\
         name = \"notes\"  # shown in titles\n\n\
         [camera]\n\
         position = [0, 4, 8]  # the usual spot\n\
         look_at = [0, 0.5, 0]\n\
         width = 64\n\
         height = 48\n\n\
         [materials.white]\n\
         albedo = 0.7  # chalk\n\n\
         [[objects]]\n\
         type = \"quad\"\n\
         material = \"white\"\n\
         size = [8, 8]\n\n\
         # The key light: keep it warm.\n\
         [[lights]]\n\
         position = [2, 5, 2]\n\
         intensity = 40  # W/sr\n",
    )
    .unwrap();
    let mut doc = Document::open_file(&path).unwrap();
    doc.set_light_intensity(0, 55.0).unwrap();
    doc.save(&path).unwrap();
    let first = std::fs::read_to_string(&path).unwrap();
    assert!(first.contains("intensity = 55.0  # W/sr"), "{first}");
    doc.add_light(Vec3::new(-2.0, 3.0, 1.0)).unwrap();
    doc.save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    for kept in [
        "# Notes on this scene.",
        "name = \"notes\"  # shown in titles",
        "position = [0, 4, 8]  # the usual spot",
        "albedo = 0.7  # chalk",
        "# The key light: keep it warm.",
        "intensity = 55.0  # W/sr",
    ] {
        assert!(text.contains(kept), "{kept:?} lost:\n{text}");
    }
    assert_eq!(text.matches("[[lights]]").count(), 2, "{text}");
    // What the file renders is what the window renders.
    assert_eq!(lightmesh_scene::load(&path).unwrap(), doc.scene().unwrap());
    doc.delete_light(1).unwrap();
    doc.save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(text.matches("[[lights]]").count(), 1, "{text}");
    assert!(text.contains("# The key light: keep it warm."), "{text}");
    assert_eq!(lightmesh_scene::load(&path).unwrap(), doc.scene().unwrap());
}

#[test]
fn builtins_open_as_equivalent_native_files() {
    let base = Document::open("base").unwrap();
    assert_eq!(
        base.scene().unwrap(),
        lightmesh_scene::load(repo("scenes/base.toml")).unwrap()
    );
    for name in ["many", "leaves"] {
        let doc = Document::open(name).unwrap();
        let scene = doc.scene().unwrap();
        assert_eq!(scene, lightmesh_scene::builtin(name).unwrap(), "{name}");
    }
    assert!(matches!(
        Document::open("no-such-scene"),
        Err(ViewError::Scene(
            lightmesh_scene::SceneError::UnknownBuiltin { .. }
        ))
    ));
}

#[test]
fn imported_files_become_imports_with_lights_and_camera_spelt_out() {
    for rel in [
        "assets/reference/models/base-blender.glb",
        "assets/reference/models/bunny.obj",
    ] {
        let src = repo(rel);
        let direct = lightmesh_scene::load(&src).unwrap();
        let mut doc = Document::open_file(&src).unwrap();
        let d = doc.description();
        assert_eq!(d.imports.len(), 1, "{rel}");
        assert_eq!(d.imports[0].get_ref().lights, Some(false));
        assert_eq!(d.lights.len(), direct.lights.len());
        let scene = doc.scene().unwrap();
        assert_eq!(scene.lights, direct.lights, "{rel}");
        assert_eq!(scene.camera, direct.camera, "{rel}");
        assert_eq!(scene.objects.len(), direct.objects.len());
        assert_eq!(scene.triangle_count(), direct.triangle_count());
        // Saved elsewhere, the import still resolves.
        let dir = temp_dir(&format!(
            "import-{}",
            src.extension().unwrap().to_string_lossy()
        ));
        let saved = dir.join("lit.toml");
        doc.add_light(Vec3::new(0.0, 5.0, 0.0)).unwrap();
        doc.save(&saved).unwrap();
        let after = lightmesh_scene::load(&saved).unwrap();
        assert_eq!(after.lights.len(), direct.lights.len() + 1);
        assert_eq!(after.triangle_count(), direct.triangle_count());
    }
}

#[test]
fn light_edits_are_checked_and_never_panic() {
    let mut doc = Document::open("base").unwrap();
    let before = doc.clone();
    assert!(doc.set_light_intensity(0, f32::NAN).is_err());
    assert!(doc.set_light_intensity(0, -1.0).is_err());
    assert!(doc.set_light_intensity(0, f32::INFINITY).is_err());
    assert!(doc.set_light_colour(0, Vec3::new(1.0, -0.1, 0.0)).is_err());
    assert!(
        doc.set_light_position(0, Vec3::new(f32::NAN, 0.0, 0.0))
            .is_err()
    );
    assert!(doc.set_light_radius(0, Some(-0.5)).is_err());
    assert!(matches!(
        doc.set_light_position(3, Vec3::ZERO),
        Err(ViewError::NoSuchLight { index: 3, count: 3 })
    ));
    assert!(doc.delete_light(99).is_err());
    assert!(doc.duplicate_light(99).is_err());
    assert_eq!(doc, before, "refused edits change nothing");

    doc.set_light_colour(2, Vec3::new(0.2, 0.4, 1.0)).unwrap();
    doc.set_light_intensity(2, 33.0).unwrap();
    doc.set_light_radius(2, Some(0.0)).unwrap();
    let j = doc.duplicate_light(2).unwrap();
    assert_eq!(j, 3);
    let k = doc.add_light(Vec3::new(0.0, 9.0, 0.0)).unwrap();
    doc.delete_light(0).unwrap();
    let s = doc.scene().unwrap();
    assert_eq!(s.lights.len(), 4);
    assert_eq!(s.lights[1].color, Vec3::new(0.2, 0.4, 1.0));
    assert_eq!(s.lights[2], s.lights[1]);
    assert_eq!(s.lights[k - 1].position, Vec3::new(0.0, 9.0, 0.0));
    assert_eq!(s.lights[k - 1].intensity, 33.0);
    assert_eq!(s.lights[1].radius, Some(0.0));
    assert_eq!(doc.lights()[1].intensity, 33.0);
}

#[test]
fn camera_edits_are_checked() {
    let mut doc = Document::open("base").unwrap();
    let mut c = doc.scene().unwrap().camera;
    c.position = Vec3::new(3.0, 2.0, 1.0);
    c.width = 320;
    c.height = 200;
    doc.set_camera(&c).unwrap();
    assert_eq!(doc.scene().unwrap().camera, c);
    for bad in [
        lightmesh_core::camera::Camera {
            hfov_deg: 0.0,
            ..c.clone()
        },
        lightmesh_core::camera::Camera {
            width: 0,
            ..c.clone()
        },
        lightmesh_core::camera::Camera {
            look_at: c.position,
            ..c.clone()
        },
        lightmesh_core::camera::Camera {
            up: c.look_at - c.position,
            ..c.clone()
        },
        lightmesh_core::camera::Camera {
            position: Vec3::splat(f32::NAN),
            ..c.clone()
        },
    ] {
        assert!(doc.set_camera(&bad).is_err(), "{bad:?}");
    }
    assert_eq!(doc.scene().unwrap().camera, c);
}

#[test]
fn light_mesh_edits_follow_the_formats_rules() {
    let mut doc = Document::open("base").unwrap();
    doc.set_mesh_step(Some(0.05)).unwrap();
    doc.set_mesh_k(Some(3.0)).unwrap();
    let m = doc.scene().unwrap().light_mesh;
    assert_eq!((m.step, m.k, m.penumbra), (Some(0.05), Some(3.0), None));
    // A penumbra replaces the step (the format takes one of the two).
    doc.set_mesh_penumbra(Some(0.4)).unwrap();
    let m = doc.scene().unwrap().light_mesh;
    assert_eq!((m.step, m.penumbra), (None, Some(0.4)));
    let before = doc.clone();
    for bad in [Some(-1.0), Some(0.0), Some(f64::NAN), Some(f64::INFINITY)] {
        assert!(doc.set_mesh_step(bad).is_err(), "{bad:?}");
        assert!(doc.set_mesh_penumbra(bad).is_err(), "{bad:?}");
    }
    assert!(doc.set_mesh_k(Some(17.0)).is_err());
    assert_eq!(doc, before);

    let r = doc
        .add_region(
            Some("table".into()),
            Vec3::new(-1.0, 0.0, -1.0),
            Vec3::new(1.0, 1.5, 1.0),
        )
        .unwrap();
    doc.set_region_step(r, Some(0.02)).unwrap();
    let r2 = doc.add_region(None, Vec3::ZERO, Vec3::ONE).unwrap();
    doc.set_region_k(r2, Some(4.0)).unwrap();
    let err = doc.set_region_bounds(r, Vec3::ONE, Vec3::ZERO).unwrap_err();
    assert!(err.to_string().contains("light_mesh.regions[0]"), "{err}");
    assert!(doc.set_region_penumbra(5, Some(0.1)).is_err());
    doc.set_region_bounds(r, Vec3::splat(-2.0), Vec3::splat(2.0))
        .unwrap();
    let m = doc.scene().unwrap().light_mesh;
    assert_eq!(m.regions.len(), 2);
    assert_eq!(m.regions[0].name, "table");
    assert_eq!(m.regions[0].step, Some(0.02));
    assert_eq!(m.regions[0].bounds.max, Vec3::splat(2.0));
    assert_eq!(m.regions[1].k, Some(4.0));
    doc.remove_region(0).unwrap();
    assert!(doc.remove_region(1).is_err());
    let m = doc.scene().unwrap().light_mesh;
    assert_eq!(m.regions.len(), 1);
    assert_eq!(m.regions[0].name, "region_0");
}

#[test]
fn saving_where_it_cannot_is_an_error() {
    let mut doc = Document::open("base").unwrap();
    let dir = temp_dir("unwritable");
    let err = doc.save(&dir.join("missing-folder/x.toml")).unwrap_err();
    assert!(matches!(err, ViewError::Io { .. }), "{err}");
    assert_eq!(doc.path(), None);
}

#[test]
fn spot_and_directional_lights_are_aimed_and_coned_as_the_format_takes_them() {
    let dir = temp_dir("aimed");
    let file = dir.join("lights.toml");
    std::fs::write(
        &file,
        r#"
[camera]
position = [0, 2, 6]
look_at = [0, 0, 0]

[materials.ground]
albedo = 0.7

[[objects]]
type = "quad"
material = "ground"
size = [10, 10]

[[lights]]
position = [0, 4, 0]
intensity = 10

[[lights]]
type = "spot"
position = [1, 4, 0]
direction = [0, -1, 0]
intensity = 20

[[lights]]
type = "directional"
direction = [0, -1, 0.2]
intensity = 2
"#,
    )
    .unwrap();
    let mut doc = Document::open_file(&file).unwrap();
    let lights = doc.lights();
    assert_eq!(
        lights[1].cones_deg,
        Some((0.0, 45.0)),
        "the format's defaults"
    );
    assert_eq!(lights[0].cones_deg, None);
    doc.set_light_direction(1, Vec3::new(0.0, -2.0, 2.0))
        .unwrap();
    doc.set_light_cones(1, 10.0, 30.0).unwrap();
    doc.set_light_direction(2, Vec3::new(1.0, -1.0, 0.0))
        .unwrap();
    let scene = doc.scene().unwrap();
    match scene.lights[1].kind {
        lightmesh_core::scene::LightKind::Spot {
            direction,
            inner_cone,
            outer_cone,
        } => {
            assert!((direction - Vec3::new(0.0, -1.0, 1.0).normalize()).length() < 1e-6);
            assert!((inner_cone - 10f32.to_radians()).abs() < 1e-6);
            assert!((outer_cone - 30f32.to_radians()).abs() < 1e-6);
        }
        k => panic!("not a spot light: {k:?}"),
    }
    match scene.lights[2].kind {
        lightmesh_core::scene::LightKind::Directional { direction } => {
            assert!((direction - Vec3::new(1.0, -1.0, 0.0).normalize()).length() < 1e-6)
        }
        k => panic!("not a directional light: {k:?}"),
    }
    // Refused, naming the field, and the document left as it was.
    let before = doc.description().clone();
    let refusals = [
        doc.set_light_direction(0, Vec3::Y).unwrap_err(),
        doc.set_light_direction(1, Vec3::ZERO).unwrap_err(),
        doc.set_light_direction(1, Vec3::new(f32::NAN, 0.0, 0.0))
            .unwrap_err(),
        doc.set_light_cones(1, 30.0, 10.0).unwrap_err(),
        doc.set_light_cones(1, 10.0, 95.0).unwrap_err(),
        doc.set_light_cones(1, -1.0, 10.0).unwrap_err(),
        doc.set_light_cones(2, 10.0, 30.0).unwrap_err(),
        doc.set_light_cones(7, 10.0, 30.0).unwrap_err(),
    ];
    for (k, e) in refusals.iter().enumerate() {
        let text = e.to_string();
        assert!(
            text.contains("lights[") || matches!(e, ViewError::NoSuchLight { .. }),
            "refusal {k}: {text}"
        );
    }
    assert_eq!(doc.description(), &before);
    // The saved file reads back with the aim and the cones.
    let saved = dir.join("saved.toml");
    doc.save(&saved).unwrap();
    let mut back = lightmesh_scene::load(&saved).unwrap();
    assert_eq!(back.name, "saved", "a scene is named by its file");
    back.name = scene.name.clone();
    assert_eq!(back, scene);
}
