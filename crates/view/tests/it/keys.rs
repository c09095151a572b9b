//! Keyframes: recorded into `[animation]`, saved, reloaded by the scene
//! crate, and evaluated by the core's animation code.

use std::path::{Path, PathBuf};

use lightmesh_core::glam::Vec3;
use lightmesh_view::Document;

/// `scenes/base.toml`, which has no `[animation]`.
fn base_file() -> Document {
    Document::open_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/base.toml"))
        .unwrap()
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lightmesh-view-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn camera_keys_at_0_and_2_put_the_camera_halfway_at_1() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/base.toml");
    let mut doc = Document::open_file(&src).unwrap();
    let mut c = doc.scene().unwrap().camera;
    let (a, b) = (Vec3::new(0.0, 3.2, 9.5), Vec3::new(6.0, 1.2, 5.5));
    c.position = a;
    doc.set_camera(&c).unwrap();
    doc.record_camera(0.0).unwrap();
    c.position = b;
    doc.set_camera(&c).unwrap();
    doc.record_camera(2.0).unwrap();
    assert_eq!(doc.times(), vec![0.0, 2.0]);

    let saved = temp_dir("keys").join("animated.toml");
    doc.save(&saved).unwrap();
    let loaded = lightmesh_scene::load_with(&saved, &Default::default()).unwrap();
    let anim = loaded.animation.expect("the saved file is animated");
    let at1 = anim.scene_at(&loaded.scene, 1.0);
    assert!(
        (at1.camera.position - (a + b) * 0.5).length() < 1e-5,
        "{}",
        at1.camera.position
    );
    assert_eq!(anim.frames(), 49, "2 s at 24 fps");
    // Scrubbing in the view gives the same.
    let reopened = Document::open_file(&saved).unwrap();
    assert_eq!(reopened.scene_at(1.0).unwrap().camera, at1.camera);
    assert_eq!(reopened.scene_at(5.0).unwrap().camera.position, b);
}

#[test]
fn recording_again_replaces_the_key_and_keys_stay_in_order() {
    let mut doc = base_file();
    doc.record_light(0, 2.0).unwrap();
    doc.set_light_intensity(0, 10.0).unwrap();
    doc.record_light(0, 0.5).unwrap();
    doc.set_light_intensity(0, 20.0).unwrap();
    doc.record_light(0, 2.0).unwrap();
    assert_eq!(doc.times(), vec![0.5, 2.0]);
    assert_eq!(doc.scene_at(0.0).unwrap().lights[0].intensity, 10.0);
    assert_eq!(doc.scene_at(2.0).unwrap().lights[0].intensity, 20.0);
    assert_eq!(doc.scene_at(1.25).unwrap().lights[0].intensity, 15.0);
    assert!(doc.record_light(7, 0.0).is_err());
    assert!(doc.record_camera(-1.0).is_err());
    assert!(doc.record_camera(f64::NAN).is_err());
    assert!(doc.scene_at(f32::NAN).is_err());
    doc.delete_keys_at(0.5);
    assert_eq!(doc.times(), vec![2.0]);
    doc.delete_keys_at(2.0);
    assert!(doc.description().animation.is_none());
}

#[test]
fn deleting_a_light_renumbers_the_tracks_of_later_lights() {
    let mut doc = base_file();
    doc.set_light_position(2, Vec3::new(1.0, 2.0, 3.0)).unwrap();
    doc.record_light(2, 0.0).unwrap();
    doc.set_light_position(2, Vec3::new(3.0, 2.0, 1.0)).unwrap();
    doc.record_light(2, 1.0).unwrap();
    doc.record_light(0, 0.0).unwrap();
    doc.delete_light(0).unwrap();
    let text = doc.to_toml().unwrap();
    assert!(!text.contains("lights[2]"), "{text}");
    let s = doc.scene_at(0.5).unwrap();
    assert!((s.lights[1].position - Vec3::new(2.0, 2.0, 2.0)).length() < 1e-6);
    // A light added later does not disturb them.
    doc.add_light(Vec3::ZERO).unwrap();
    let s = doc.scene_at(1.0).unwrap();
    assert_eq!(s.lights[1].position, Vec3::new(3.0, 2.0, 1.0));
}

#[test]
fn the_builtin_base_animation_comes_along() {
    let doc = Document::open("base").unwrap();
    let scene = lightmesh_scene::builtin("base").unwrap();
    let anim = lightmesh_scene::animations::builtin_animation("base", &scene).unwrap();
    let loaded = doc.loaded().unwrap();
    let mine = loaded.animation.as_ref().unwrap();
    assert_eq!(
        (mine.fps, mine.duration, mine.frames()),
        (anim.fps, anim.duration, anim.frames())
    );
    for t in [0.0, 1.3, 2.5, 4.0, 7.9] {
        let (a, b) = (doc.scene_at(t).unwrap(), anim.scene_at(&scene, t));
        assert!(
            (a.camera.position - b.camera.position).length() < 1e-4,
            "{t}"
        );
        assert!(
            (a.lights[0].color - b.lights[0].color).length() < 1e-5,
            "{t}"
        );
    }
    assert_eq!(doc.times().first(), Some(&0.0));
    assert_eq!(doc.times().last(), Some(&8.0));
}
