//! Values outside what a format or the renderer allows, that the importers
//! and the native loader once took silently (issue 21, item 8): each is
//! refused where the native format refuses its static twin, or warned about
//! naming the element. Nothing is dropped or clamped without a word.

use lightmesh_scene::gltf::parse_gltf;
use lightmesh_scene::obj::parse_obj;
use lightmesh_scene::{ImportOptions, parse_reference_json, parse_toml};

/// A keyframe the static value could not be is refused with its place.
#[test]
fn keys_that_a_static_value_could_not_be_are_refused() {
    let scene = |target: &str, values: &str| {
        format!(
            "[camera]\nposition = [0, 1, 5]\nlook_at = [0, 0, 0]\n\
             [materials.red]\nalbedo = [0.8, 0.1, 0.1]\n\
             [[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradius = 1\n\
             [[lights]]\nposition = [0, 4, 0]\nintensity = 20\n\
             [animation]\n[[animation.tracks]]\ntarget = \"{target}\"\ntimes = [0, 1]\nvalues = {values}\n"
        )
    };
    for (target, values, message) in [
        (
            "lights[0].intensity",
            "[20, -10]",
            "-10 is negative, which a light's intensity",
        ),
        (
            "lights[0].color",
            "[[1, 1, 1], [1, -1, 1]]",
            "[1, -1, 1] is negative, which a light's colour",
        ),
        (
            "materials.red.albedo",
            "[[1, 1, 1], [-0.5, 0, 0]]",
            "an albedo",
        ),
        ("materials.red.kr", "[0, -1]", "a material's ks, kr or n"),
        ("camera.hfov", "[60, 180]", "180 degrees is not in (0, 180)"),
    ] {
        let text = scene(target, values);
        let e = parse_toml(&text, "anim.toml").unwrap_err().to_string();
        assert!(
            e.starts_with("anim.toml:")
                && e.contains("animation.tracks[0].values[1]")
                && e.contains(message),
            "{target}: {e}"
        );
    }
    // The same tracks with values the static twin allows load.
    parse_toml(&scene("lights[0].intensity", "[20, 0]"), "anim.toml").unwrap();
}

/// The JSON layout's materials are a map: a name given twice is refused
/// (serde would keep the later silently).
#[test]
fn a_material_named_twice_in_the_json_layout_is_refused() {
    let text = r#"{"name": "dup", "camera": {"position": [0, 1, 5], "look_at": [0, 0, 0],
        "up": [0, 1, 0], "hfov_deg": 60, "width": 64, "height": 48},
        "background": [0, 0, 0], "max_depth": 5,
        "materials": {"m": {"albedo": [1, 1, 1], "ks": 0, "n": 1, "kr": 0},
                      "m": {"albedo": [1, 0, 0], "ks": 0, "n": 1, "kr": 0}},
        "objects": [], "lights": []}"#;
    let e = parse_reference_json(text, "dup.json")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("dup.json:5:") && e.contains("\"m\" is given twice"),
        "{e}"
    );
    parse_reference_json(
        &text.replacen(
            "\"m\": {\"albedo\": [1, 0, 0]",
            "\"n\": {\"albedo\": [1, 0, 0]",
            1,
        ),
        "ok.json",
    )
    .unwrap();
}

/// OBJ faces of one or two vertices are dropped with a warning that says
/// where the first one is.
#[test]
fn obj_faces_of_fewer_than_three_vertices_are_warned_about() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2\nf 3\n";
    let part = parse_obj(
        text.as_bytes(),
        "short.obj",
        None,
        &ImportOptions::default(),
    )
    .unwrap();
    assert!(
        part.warnings
            .iter()
            .any(|w| w.contains("faces of fewer than 3 vertices (line 5 and 1 more): dropped")),
        "{:?}",
        part.warnings
    );
    let whole = parse_obj(
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
        "ok.obj",
        None,
        &ImportOptions::default(),
    )
    .unwrap();
    assert!(whole.warnings.is_empty(), "{:?}", whole.warnings);
}

/// A glTF camera whose aspect ratio no image could have (a 960-pixel-wide
/// image under a pixel or over 32768 high) gets 4:3 and a warning naming it.
#[test]
fn an_absurd_gltf_aspect_ratio_is_warned_about() {
    let file = |aspect: &str| {
        format!(
            r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0]}}],
            "nodes": [{{"camera": 0, "translation": [0, 0, 5]}}],
            "cameras": [{{"type": "perspective", "perspective": {{"yfov": 0.8, "aspectRatio": {aspect}, "znear": 0.1}}}}]}}"#
        )
    };
    for aspect in ["1e-30", "0.01", "1e6"] {
        let part = parse_gltf(
            file(aspect).as_bytes(),
            "cam.gltf",
            None,
            &ImportOptions::default(),
        )
        .unwrap();
        assert!(
            part.warnings
                .iter()
                .any(|w| w.contains("cameras[0].perspective.aspectRatio") && w.contains("4:3 used")),
            "{aspect}: {:?}",
            part.warnings
        );
        let c = &part.cameras[0].camera;
        assert_eq!((c.width, c.height), (960, 720), "{aspect}");
    }
    let part = parse_gltf(
        file("1.5").as_bytes(),
        "cam.gltf",
        None,
        &ImportOptions::default(),
    )
    .unwrap();
    assert!(part.warnings.is_empty(), "{:?}", part.warnings);
    assert_eq!(part.cameras[0].camera.height, 640);
}

/// glTF forbids a key given twice in one object (serde would keep the last:
/// here the second POSITION); the error names the place, in a `.gltf` file
/// and in a GLB's JSON chunk.
#[test]
fn a_gltf_key_given_twice_is_refused_with_its_place() {
    let json = "{\"asset\": {\"version\": \"2.0\"},\n\"meshes\": [{\"primitives\": [{\"attributes\":\n{\"POSITION\": 0, \"POSITION\": 1}}]}]}";
    let opts = ImportOptions::default();
    let e = parse_gltf(json.as_bytes(), "dup.gltf", None, &opts)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.starts_with("dup.gltf:3:") && e.contains("\"POSITION\" is given twice"),
        "{e}"
    );
    let mut chunk = json.as_bytes().to_vec();
    chunk.resize(chunk.len().div_ceil(4) * 4, b' ');
    let mut glb = b"glTF".to_vec();
    glb.extend(2u32.to_le_bytes());
    glb.extend((20 + chunk.len() as u32).to_le_bytes());
    glb.extend((chunk.len() as u32).to_le_bytes());
    glb.extend(b"JSON");
    glb.extend(&chunk);
    let e = parse_gltf(&glb, "dup.glb", None, &opts)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("JSON chunk, line 3") && e.contains("\"POSITION\" is given twice"),
        "{e}"
    );
    // Once the second key is another attribute the file passes this check
    // (and fails later only for its missing accessors).
    let fixed = json.replacen("\"POSITION\": 1", "\"NORMAL\": 1", 1);
    let e = parse_gltf(fixed.as_bytes(), "ok.gltf", None, &opts)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(!e.contains("given twice"), "{e}");
}
