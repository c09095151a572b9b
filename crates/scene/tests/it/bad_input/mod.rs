//! Bad input of every kind is refused with a `SceneError` that names the file,
//! the place and the value, and never panics.

use crate::common;

use lightmesh_scene::{Location, SceneError, load, parse_reference_json, parse_toml, resolve};

mod light_mesh;
mod mutated;

const CAMERA: &str = "[camera]\nposition = [0, 1, 5]\nlook_at = [0, 0, 0]\n";
const MATERIAL: &str = "[materials.red]\nalbedo = [0.8, 0.1, 0.1]\n";

/// A TOML scene with a camera and a material `red` followed by `rest`.
fn toml_with(rest: &str) -> String {
    format!("{CAMERA}{MATERIAL}{rest}")
}

fn toml_err(text: &str) -> SceneError {
    match parse_toml(text, "scenes/bad.toml") {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

fn json_err(text: &str) -> SceneError {
    match parse_reference_json(text, "scenes/bad.json") {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

/// Asserts the message starts with the file and `line:col`, and contains every
/// one of `parts`.
fn check(e: &SceneError, file_line_col: &str, parts: &[&str]) {
    let msg = e.to_string();
    assert!(
        msg.starts_with(file_line_col),
        "{msg:?} does not start with {file_line_col:?}"
    );
    for p in parts {
        assert!(msg.contains(p), "{msg:?} does not mention {p:?}");
    }
}

/// The 1-based line of the first occurrence of `needle` in `text`.
fn line_of(text: &str, needle: &str) -> usize {
    text[..text.find(needle).expect("needle")]
        .matches('\n')
        .count()
        + 1
}

/// A reference JSON scene with one object `objects_json`.
fn json_with(objects_json: &str) -> String {
    format!(
        r#"{{"name": "t", "camera": {{"position": [0, 1, 5], "look_at": [0, 0, 0], "up": [0, 1, 0],
  "hfov_deg": 60, "width": 64, "height": 48}},
  "background": [0, 0, 0], "max_depth": 5,
  "materials": {{"red": {{"albedo": [0.8, 0.1, 0.1], "ks": 0, "n": 1, "kr": 0}}}},
  "objects": [{objects_json}],
  "lights": [{{"position": [0, 5, 0], "color": [1, 1, 1], "intensity": 10}}]}}"#
    )
}

const JSON_SPHERE: &str =
    r#"{"type": "sphere", "name": "ball", "material": "red", "center": [0, 0, 0], "radius": 1}"#;

#[test]
fn the_json_helpers_make_a_valid_scene() {
    parse_reference_json(&json_with(JSON_SPHERE), "ok.json").unwrap();
    parse_toml(&toml_with(""), "ok.toml").unwrap();
}

#[test]
fn malformed_toml_has_file_line_col() {
    let text = format!("{CAMERA}[materials.red\nalbedo = 1\n");
    let e = toml_err(&text);
    assert!(matches!(e, SceneError::Parse { .. }), "{e:?}");
    check(&e, "scenes/bad.toml:4:", &[]);
    let e = toml_err(&toml_with("[[objects]]\ntype = \"sphere\"\nradius = = 1\n"));
    check(&e, "scenes/bad.toml:8:", &[]);
    // A value that is not one.
    let e = toml_err(&toml_with(
        "[[objects]]\ntype = \"sphere\"\nmaterial = red\n",
    ));
    check(&e, "scenes/bad.toml:8:12:", &[]);
    // A table that is a number: said in TOML's terms, not Rust's.
    let e = toml_err("camera = 3\n");
    check(&e, "scenes/bad.toml:1:", &["camera", "expected a table"]);
    assert!(!e.to_string().contains("struct"), "{e}");
}

#[test]
fn malformed_json_has_file_line_col() {
    let text = json_with(JSON_SPHERE);
    let cut = &text[..text.find("\"lights\"").unwrap()];
    let e = json_err(cut);
    assert!(
        matches!(
            e,
            SceneError::Parse {
                location: Some(_),
                ..
            }
        ),
        "{e:?}"
    );
    check(&e, "scenes/bad.json:6:", &["EOF"]);
    let e = json_err("{\"name\": \"x\",\n  \"camera\": [1, 2,, 3]}");
    check(&e, "scenes/bad.json:2:", &[]);
    let e = json_err("");
    check(&e, "scenes/bad.json", &["EOF"]);
}

#[test]
fn unknown_fields_are_refused_with_their_place() {
    let text = toml_with("[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradiuss = 1\n");
    let e = toml_err(&text);
    check(
        &e,
        "scenes/bad.toml:9:1: objects[0]: unknown field `radiuss`",
        &["expected"],
    );
    let e = toml_err(&format!("{CAMERA}fov = 60\n"));
    check(
        &e,
        "scenes/bad.toml:4:1: camera: unknown field `fov`",
        &["hfov"],
    );
    let e = toml_err(&format!("colour = 1\n{CAMERA}"));
    check(&e, "scenes/bad.toml:1:1: unknown field `colour`", &[]);
    let e = toml_err(&toml_with(
        "[[lights]]\nposition = [0, 1, 0]\nintensity = 1\ncolour = 1\n",
    ));
    check(
        &e,
        "scenes/bad.toml:9:1: lights[0]: unknown field `colour`",
        &[],
    );
    let e = toml_err(&toml_with(
        "[[objects]]\ntype = \"box\"\nmaterial = \"red\"\nhalf_extents = 1\n",
    ));
    check(
        &e,
        "scenes/bad.toml:9:16: objects[0].half_extents:",
        &["invalid type"],
    );
    let e = toml_err(&toml_with(
        "[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradius = 1\ntransform = { rotate_deg = 3 }\n",
    ));
    check(&e, "scenes/bad.toml:10:", &["unknown field `rotate_deg`"]);
    let e = toml_err(&toml_with("[[objects]]\ntype = \"cylinder\"\n"));
    check(
        &e,
        "scenes/bad.toml:7:8: objects[0].type: unknown variant `cylinder`",
        &["sphere"],
    );
    // JSON.
    let e = json_err(&json_with(
        &JSON_SPHERE.replace("\"radius\"", "\"radiuss\""),
    ));
    check(&e, "scenes/bad.json:", &["unknown field `radiuss`"]);
    let e = json_err(&json_with(JSON_SPHERE).replace("\"max_depth\"", "\"depth\""));
    check(&e, "scenes/bad.json:3:", &["unknown field `depth`"]);
    let e = json_err(&json_with(&JSON_SPHERE.replace("\"sphere\"", "\"cube\"")));
    check(&e, "scenes/bad.json:", &["unknown variant `cube`"]);
}

#[test]
fn shape_keys_of_another_type_are_refused() {
    let text = toml_with(
        "[[objects]]\ntype = \"box\"\nmaterial = \"red\"\nhalf_extents = [1, 1, 1]\nradius = 2\n",
    );
    let e = toml_err(&text);
    check(
        &e,
        "scenes/bad.toml:10:10: objects[0] (\"box_0\").radius: is not a key of a box",
        &["half_extents"],
    );
    let e = toml_err(&toml_with(
        "[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\n",
    ));
    check(
        &e,
        "scenes/bad.toml:6:1: objects[0] (\"sphere_0\"): a sphere needs `radius`",
        &[],
    );
    let e = toml_err(&toml_with("[[objects]]\ntype = \"sphere\"\nradius = 1\n"));
    check(&e, "scenes/bad.toml:6:1:", &["needs `material`"]);
    let e = toml_err(&toml_with(
        "[[objects]]\ntype = \"quad\"\nmaterial = \"red\"\n",
    ));
    check(&e, "scenes/bad.toml:6:1:", &["needs `size` or `corners`"]);
    let e = toml_err(&toml_with(
        "[[objects]]\ntype = \"quad\"\nmaterial = \"red\"\nsize = [1, 1]\ncorners = [[0,0,0],[1,0,0],[1,0,1],[0,0,1]]\n",
    ));
    check(
        &e,
        "scenes/bad.toml:10:",
        &["corners", "cannot be combined"],
    );
    let e = toml_err(&toml_with(
        "[[objects]]\ntype = \"quad\"\nmaterial = \"red\"\nnormal = [0, 1, 0]\ncorners = [[0,0,0],[1,0,0],[1,0,1],[0,0,1]]\n",
    ));
    check(
        &e,
        "scenes/bad.toml:9:",
        &[".normal: cannot be combined with `corners`"],
    );
}

#[test]
fn overflow_to_infinity_is_refused_naming_the_field() {
    // TOML: the parser refuses the literal.
    let text = toml_with("[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradius = 1e999\n");
    let e = toml_err(&text);
    check(&e, "scenes/bad.toml:9:10: objects[0].radius:", &[]);
    // JSON: likewise.
    let e = json_err(&json_with(
        &JSON_SPHERE.replace("\"radius\": 1", "\"radius\": 1e999"),
    ));
    check(&e, "scenes/bad.json:5:", &["number out of range"]);
    // Finite in f64 but not in the scene's f32.
    let e = toml_err(&toml_with(
        "[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradius = 1e300\n",
    ));
    check(
        &e,
        "scenes/bad.toml:9:10: objects[0] (\"sphere_0\").radius: 1e300 is out of range",
        &[],
    );
    let e = json_err(&json_with(
        &JSON_SPHERE.replace("\"radius\": 1", "\"radius\": 1e300"),
    ));
    check(
        &e,
        "scenes/bad.json: objects[0] (\"ball\").radius: 1e300 is out of range",
        &[],
    );
    let e = json_err(&json_with(
        &JSON_SPHERE.replace("[0, 0, 0]", "[0, -4e38, 0]"),
    ));
    check(
        &e,
        "scenes/bad.json: objects[0] (\"ball\").center:",
        &["out of range"],
    );
}

#[test]
fn inf_and_nan_are_refused_naming_the_field() {
    let cases: &[(&str, &str)] = &[
        (
            "[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradius = inf\n",
            "objects[0] (\"sphere_0\").radius: inf is not a finite number",
        ),
        (
            "[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradius = nan\n",
            "objects[0] (\"sphere_0\").radius: NaN is not a finite number",
        ),
        (
            "[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradius = 1\ncenter = [0, -inf, 0]\n",
            "objects[0] (\"sphere_0\").center: [0, -inf, 0] is not finite",
        ),
        (
            "[[objects]]\ntype = \"box\"\nmaterial = \"red\"\nhalf_extents = [1, nan, 1]\n",
            ".half_extents: [1, NaN, 1] is not finite",
        ),
        (
            "[[objects]]\ntype = \"mesh\"\nmaterial = \"red\"\nvertices = [[0, 0, 0], [1, 0, 0], [0, +inf, 0]]\ntriangles = [[0, 1, 2]]\n",
            ".vertices[2]: [0, inf, 0] is not finite",
        ),
        (
            "[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradius = 1\ntransform = { translate = [inf, 0, 0] }\n",
            ".transform.translate: [inf, 0, 0] is not finite",
        ),
        (
            "[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradius = 1\ntransform = { rotate_y_deg = nan }\n",
            ".transform.rotate_y_deg: NaN is not a finite number",
        ),
        (
            "[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradius = 1\ntransform = { scale = inf }\n",
            ".transform.scale: [inf, inf, inf] is not finite",
        ),
        (
            "[[lights]]\nposition = [0, 1, 0]\nintensity = inf\n",
            "lights[0].intensity: inf is not a finite number",
        ),
        (
            "[[lights]]\nposition = [0, nan, 0]\nintensity = 1\n",
            "lights[0].position: [0, NaN, 0] is not finite",
        ),
        (
            "[materials.blue]\nalbedo = [0, 0, inf]\n",
            "materials.blue.albedo: [0, 0, inf] is not finite",
        ),
        (
            "[materials.blue]\nalbedo = 1\nks = nan\n",
            "materials.blue.ks: NaN is not a finite number",
        ),
        (
            "soft_light_radius = inf\n",
            "soft_light_radius: inf is not a finite number",
        ),
    ];
    for (rest, expect) in cases {
        // Top-level keys must precede the tables.
        let text = if rest.starts_with("soft") {
            format!("{rest}{CAMERA}")
        } else {
            toml_with(rest)
        };
        let e = toml_err(&text);
        assert!(
            matches!(
                e,
                SceneError::Invalid {
                    location: Some(_),
                    ..
                }
            ),
            "{e:?}"
        );
        check(&e, "scenes/bad.toml:", &[expect]);
    }
    // The camera.
    for (key, expect) in [
        ("position", "camera.position:"),
        ("look_at", "camera.look_at:"),
    ] {
        let text = CAMERA.replace(&format!("{key} = ["), &format!("{key} = [nan, "));
        let text = text
            .replace("[nan, 0, 1, 5]", "[nan, 1, 5]")
            .replace("[nan, 0, 0, 0]", "[nan, 0, 0]");
        let e = toml_err(&text);
        check(&e, "scenes/bad.toml:", &[expect, "not finite"]);
    }
    let e = toml_err(&format!("{CAMERA}hfov = inf\n"));
    check(
        &e,
        "scenes/bad.toml:4:8: camera.hfov: inf is not a finite number",
        &[],
    );
}

#[test]
fn negative_radius() {
    let text = toml_with(
        "[[objects]]\ntype = \"sphere\"\nname = \"red_sphere\"\nmaterial = \"red\"\nradius = -1\n",
    );
    let e = toml_err(&text);
    let line = line_of(&text, "radius = -1");
    assert_eq!(
        e.to_string(),
        format!(
            "scenes/bad.toml:{line}:10: objects[0] (\"red_sphere\").radius: -1 is not a positive radius"
        )
    );
    assert_eq!(e.location(), Some(Location { line, column: 10 }));
    assert_eq!(e.file(), "scenes/bad.toml");
    let e = json_err(&json_with(
        &JSON_SPHERE.replace("\"radius\": 1", "\"radius\": -1"),
    ));
    assert_eq!(
        e.to_string(),
        "scenes/bad.json: objects[0] (\"ball\").radius: -1 is not a positive radius"
    );
    let e = toml_err(&toml_with(
        "[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradius = 0\n",
    ));
    check(&e, "scenes/bad.toml:9:10:", &["0 is not a positive radius"]);
}

#[test]
fn vertex_index_out_of_range() {
    let text = toml_with(
        "[[objects]]\ntype = \"mesh\"\nname = \"tri\"\nmaterial = \"red\"\nvertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\ntriangles = [[0, 1, 2], [0, 2, 3]]\n",
    );
    let e = toml_err(&text);
    let line = line_of(&text, "triangles");
    check(
        &e,
        &format!(
            "scenes/bad.toml:{line}:25: objects[0] (\"tri\").triangles[1]: vertex index 3 is out of range"
        ),
        &["3 vertices"],
    );
    let e = toml_err(&toml_with(
        "[[objects]]\ntype = \"mesh\"\nmaterial = \"red\"\nvertices = [[0, 0, 0]]\ntriangles = [[0, 0, -1]]\n",
    ));
    check(&e, "scenes/bad.toml:10:", &["objects[0].triangles", "-1"]);
    let mesh = r#"{"type": "mesh", "name": "tri", "material": "red", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "triangles": [[0, 1, 7]]}"#;
    let e = json_err(&json_with(mesh));
    assert_eq!(
        e.to_string(),
        "scenes/bad.json: objects[0] (\"tri\").triangles[0]: vertex index 7 is out of range (the mesh has 3 vertices)"
    );
    let e = json_err(&json_with(&mesh.replace("[[0, 1, 7]]", "[]")));
    check(
        &e,
        "scenes/bad.json: objects[0] (\"tri\").triangles: is empty",
        &[],
    );
    let e = json_err(&json_with(
        &mesh
            .replace("\"triangles\"", "\"normals\": [[0, 0, 1]], \"triangles\"")
            .replace("7", "2"),
    ));
    check(
        &e,
        "scenes/bad.json: objects[0] (\"tri\").normals: has 1 entries for 3 vertices",
        &[],
    );
}

#[test]
fn mesh_checks() {
    let mesh = |extra: &str| {
        toml_with(&format!(
            "[[objects]]\ntype = \"mesh\"\nmaterial = \"red\"\nvertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\ntriangles = [[0, 1, 2]]\n{extra}"
        ))
    };
    parse_toml(&mesh(""), "ok.toml").unwrap();
    let e = toml_err(&mesh("normals = [[0, 0, 1]]\n"));
    check(
        &e,
        "scenes/bad.toml:11:11: objects[0] (\"mesh_0\").normals: has 1 entries for 3 vertices",
        &[],
    );
    let e = toml_err(&mesh("normals = [[0, 0, 1], [0, 0, 0], [0, 0, 1]]\n"));
    check(&e, "scenes/bad.toml:11:", &["normals[1]: is zero"]);
    let e = toml_err(&toml_with(
        "[[objects]]\ntype = \"mesh\"\nmaterial = \"red\"\nvertices = []\ntriangles = []\n",
    ));
    check(&e, "scenes/bad.toml:10:13:", &["triangles: is empty"]);
}

#[test]
fn unknown_material() {
    let text = toml_with(
        "[[objects]]\ntype = \"sphere\"\nname = \"ball\"\nmaterial = \"gold\"\nradius = 1\n",
    );
    let e = toml_err(&text);
    let line = line_of(&text, "\"gold\"");
    assert_eq!(
        e.to_string(),
        format!(
            "scenes/bad.toml:{line}:12: objects[0] (\"ball\").material: unknown material \"gold\" (defined: red)"
        )
    );
    let e = toml_err(&format!(
        "{CAMERA}[[objects]]\ntype = \"sphere\"\nmaterial = \"gold\"\nradius = 1\n"
    ));
    check(
        &e,
        "scenes/bad.toml:6:12:",
        &["the file defines no materials"],
    );
    let e = json_err(&json_with(
        &JSON_SPHERE.replace("\"material\": \"red\"", "\"material\": \"gold\""),
    ));
    assert_eq!(
        e.to_string(),
        "scenes/bad.json: objects[0] (\"ball\").material: unknown material \"gold\" (defined: red)"
    );
    // An instance's own material too.
    let e = toml_err(&toml_with(
        "[[objects]]\ntype = \"sphere\"\nname = \"a\"\nmaterial = \"red\"\nradius = 1\n[[objects]]\ntype = \"instance\"\nof = \"a\"\nmaterial = \"x\"\n",
    ));
    check(
        &e,
        "scenes/bad.toml:14:12: objects[1] (\"instance_1\").material: unknown material \"x\"",
        &[],
    );
}

#[test]
fn instances_must_name_an_earlier_object() {
    let sphere = |name: &str| {
        format!(
            "[[objects]]\ntype = \"sphere\"\nname = \"{name}\"\nmaterial = \"red\"\nradius = 1\n"
        )
    };
    let inst = "[[objects]]\ntype = \"instance\"\nof = \"a\"\n";
    let e = toml_err(&toml_with(&format!("{inst}{}", sphere("a"))));
    check(
        &e,
        "scenes/bad.toml:8:6: objects[0] (\"instance_0\").of: no earlier object is named \"a\"",
        &["defined later"],
    );
    let e = toml_err(&toml_with(&format!("{}{}{inst}", sphere("a"), sphere("a"))));
    check(&e, "scenes/bad.toml:", &["\"a\" is ambiguous"]);
    let e = toml_err(&toml_with("[[objects]]\ntype = \"instance\"\n"));
    check(&e, "scenes/bad.toml:6:1:", &["an instance needs `of`"]);
    let e = toml_err(&toml_with(&format!("{}{inst}radius = 2\n", sphere("a"))));
    check(
        &e,
        "scenes/bad.toml:",
        &["radius: is not a key of an instance"],
    );
}

#[test]
fn bad_transforms() {
    let obj = |t: &str| {
        toml_with(&format!(
            "[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradius = 1\ntransform = {t}\n"
        ))
    };
    let e = toml_err(&obj("{ scale = [1, 0, 1] }"));
    check(
        &e,
        "scenes/bad.toml:10:13: objects[0] (\"sphere_0\").transform: is singular",
        &[],
    );
    let e = toml_err(&obj(
        "{ matrix = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]] }",
    ));
    check(
        &e,
        "scenes/bad.toml:",
        &[
            "transform.matrix: the last row is [0, 0, 1, 1]",
            "projective",
        ],
    );
    let e = toml_err(&obj(
        "{ matrix = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], translate = [1, 2, 3] }",
    ));
    check(
        &e,
        "scenes/bad.toml:",
        &["transform.matrix: cannot be combined with `translate`"],
    );
    let e = toml_err(&obj(
        "{ matrix = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]] }",
    ));
    check(&e, "scenes/bad.toml:10:", &["invalid length 3"]);
    let e = toml_err(&obj(
        "{ matrix = [[1, 0, 0, 0], [0, 1, 0, nan], [0, 0, 1, 0], [0, 0, 0, 1]] }",
    ));
    check(
        &e,
        "scenes/bad.toml:",
        &["transform.matrix[1][3]: NaN is not a finite number"],
    );
    let e = toml_err(&obj("{ scale = 1e30 }"));
    check(
        &e,
        "scenes/bad.toml:10:13: objects[0] (\"sphere_0\").transform: scales by too much",
        &[],
    );
    // A tiny uniform scale is not singular.
    lightmesh_scene::parse_toml(&obj("{ scale = 1e-5 }"), "scenes/ok.toml").unwrap();
    // Nearly parallel axes are.
    let e = toml_err(&obj(
        "{ matrix = [[1, 1, 0, 0], [0, 1e-9, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]] }",
    ));
    check(&e, "scenes/bad.toml:10:13:", &["transform: is singular"]);
}

#[test]
fn absurd_resolution_is_refused() {
    let e = toml_err(&format!("{CAMERA}width = 1000000\n"));
    check(
        &e,
        "scenes/bad.toml:4:9: camera.width: resolution 1000000x480 exceeds the largest side",
        &[],
    );
    let e = toml_err(&format!("{CAMERA}width = 30000\nheight = 30000\n"));
    check(
        &e,
        "scenes/bad.toml:4:9: camera: resolution 30000x30000 exceeds the limit",
        &[],
    );
    let e = toml_err(&format!("{CAMERA}height = 0\n"));
    check(
        &e,
        "scenes/bad.toml:4:10: camera.height: resolution 640x0 is empty",
        &[],
    );
    let e = toml_err(&format!("{CAMERA}width = 5000000000\n"));
    check(&e, "scenes/bad.toml:4:9: camera.width:", &[]);
    let e = toml_err(&format!("{CAMERA}width = -640\n"));
    check(&e, "scenes/bad.toml:4:9: camera.width:", &[]);
    let e = json_err(&json_with(JSON_SPHERE).replace("\"width\": 64", "\"width\": 1000000"));
    check(
        &e,
        "scenes/bad.json: camera: resolution 1000000x48 exceeds",
        &[],
    );
}

#[test]
fn other_semantic_errors() {
    let cases: &[(String, &str)] = &[
        (
            format!("{CAMERA}hfov = 180\n"),
            "scenes/bad.toml:4:8: camera.hfov: 180 degrees is not in (0, 180)",
        ),
        (format!("{CAMERA}hfov = 0\n"), "camera.hfov: 0 degrees"),
        (
            format!("{CAMERA}up = [0, 0.2, 1]\n"),
            "scenes/bad.toml:1:1: camera.up: is zero or parallel to the view direction",
        ),
        (
            "[camera]\nposition = [1, 1, 1]\nlook_at = [1, 1, 1]\n".to_string(),
            "camera.look_at: equals camera.position",
        ),
        (
            format!("max_depth = 0\n{CAMERA}"),
            "scenes/bad.toml:1:13: max_depth: 0 is not in 1..=64",
        ),
        (
            format!("max_depth = 65\n{CAMERA}"),
            "max_depth: 65 is not in 1..=64",
        ),
        (
            format!("max_depth = -1\n{CAMERA}"),
            "scenes/bad.toml:1:13: max_depth:",
        ),
        (
            format!("background = [0, -1, 0]\n{CAMERA}"),
            "background: [0, -1, 0] has a negative component",
        ),
        (
            format!("soft_light_radius = -0.5\n{CAMERA}"),
            "soft_light_radius: -0.5 is negative",
        ),
        (
            toml_with("[[lights]]\nposition = [0, 1, 0]\nintensity = -3\n"),
            "lights[0].intensity: -3 is negative",
        ),
        (
            toml_with("[[lights]]\nposition = [0, 1, 0]\nintensity = 3\nradius = -0.1\n"),
            "scenes/bad.toml:9:10: lights[0].radius: -0.1 is negative",
        ),
        (
            toml_with("[[lights]]\nposition = [0, 1, 0]\nintensity = 3\nradius = nan\n"),
            "scenes/bad.toml:9:10: lights[0].radius: NaN is not a finite number",
        ),
        (
            toml_with(
                "[[lights]]\ntype = \"directional\"\ndirection = [0, -1, 0]\nintensity = 3\nradius = 0.1\n",
            ),
            "lights[0].radius",
        ),
        (
            toml_with(
                "[[light_grids]]\nmin = [0, 5, 0]\nmax = [1, 5, 1]\ncount = [2, 1, 2]\nintensity = 1\nradius = -1\n",
            ),
            "light_grids[0].radius: -1 is negative",
        ),
        (
            // Grids under the cap each, over it together.
            toml_with(
                &"[[light_grids]]\nmin = [0, 5, 0]\nmax = [1, 5, 1]\ncount = [200, 1, 200]\nintensity = 1\n"
                    .repeat(2),
            ),
            "light_grids[1].count: 40000 more lights would make 80000 in the scene, over the limit of 65536",
        ),
        (
            format!("{CAMERA}[light_mesh]\nlevels = 0\n"),
            "scenes/bad.toml:5:10: light_mesh.levels: 0 lattices per level is not in 1..=8",
        ),
        (
            format!("{CAMERA}[light_mesh]\nweights = \"gaussian\"\n"),
            "light_mesh.weights: unknown mesh weights 'gaussian' (smooth or box)",
        ),
        (
            format!("{CAMERA}[light_mesh]\nadaptive = 1\n"),
            "light_mesh.adaptive",
        ),
        (
            toml_with("[[lights]]\nposition = [0, 1, 0]\ncolor = [1, -1, 1]\nintensity = 3\n"),
            "lights[0].color: [1, -1, 1] has a negative component",
        ),
        (
            toml_with("[[lights]]\nposition = [0, 1, 0]\n"),
            "scenes/bad.toml:6:1: lights[0]: missing field `intensity`",
        ),
        (
            toml_with("[materials.x]\nalbedo = [-0.1, 0, 0]\n"),
            "materials.x.albedo: [-0.1, 0, 0] has a negative component",
        ),
        (
            toml_with("[materials.x]\nalbedo = 1\nn = -2\n"),
            "scenes/bad.toml:8:5: materials.x.n: -2 is negative",
        ),
        (
            toml_with("[materials.x]\nks = 1\n"),
            "materials.x: missing field `albedo`",
        ),
        (
            toml_with("[materials.x]\nalbedo = [1, 1]\n"),
            "materials.x.albedo: invalid length 2, expected a number or an array of 3 numbers",
        ),
        (
            toml_with(
                "[[objects]]\ntype = \"box\"\nmaterial = \"red\"\nhalf_extents = [1, 0, 1]\n",
            ),
            "half_extents: [1, 0, 1] must be positive",
        ),
        (
            toml_with("[[objects]]\ntype = \"quad\"\nmaterial = \"red\"\nsize = [1, -1]\n"),
            "size: [1, -1] must be positive",
        ),
        (
            toml_with(
                "[[objects]]\ntype = \"quad\"\nmaterial = \"red\"\nsize = [1, 1]\nnormal = [0, 0, 0]\n",
            ),
            "normal: is zero",
        ),
        (
            toml_with("[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradius = \"big\"\n"),
            "scenes/bad.toml:9:10: objects[0].radius: invalid type: string \"big\", expected f64",
        ),
        (
            toml_with(
                "[[objects]]\ntype = \"sphere\"\nmaterial = \"red\"\nradius = 1\ncenter = [0, 0]\n",
            ),
            "scenes/bad.toml:10:10: objects[0].center: invalid length 2",
        ),
        (
            CAMERA.replace("look_at = [0, 0, 0]\n", ""),
            "scenes/bad.toml:1:1: camera: missing field `look_at`",
        ),
        // Without [camera] a scene is fine (a default camera frames it);
        // a camera without its position is not.
        (
            "[camera]\nlook_at = [0, 0, 0]\n".to_string(),
            "scenes/bad.toml:1:1: camera: missing field `position`",
        ),
    ];
    for (text, expect) in cases {
        let e = toml_err(text);
        let msg = e.to_string();
        assert!(msg.contains(expect), "{msg:?} does not contain {expect:?}");
        assert!(msg.starts_with("scenes/bad.toml:"), "{msg:?}");
    }
    // JSON semantics mapped to the reference layout's names.
    let e = json_err(&json_with(JSON_SPHERE).replace("\"hfov_deg\": 60", "\"hfov_deg\": 200"));
    assert_eq!(
        e.to_string(),
        "scenes/bad.json: camera.hfov_deg: 200 degrees is not in (0, 180)"
    );
    let e = json_err(&json_with(JSON_SPHERE).replace("\"ks\": 0", "\"ks\": -1"));
    assert_eq!(
        e.to_string(),
        "scenes/bad.json: materials.red.ks: -1 is not a finite number >= 0"
    );
    let e = json_err(&json_with(JSON_SPHERE).replace("\"intensity\": 10", "\"intensity\": -10"));
    assert_eq!(
        e.to_string(),
        "scenes/bad.json: lights[0].intensity: -10 is not a finite intensity >= 0"
    );
    let e = json_err(&json_with(JSON_SPHERE).replace("\"max_depth\": 5", "\"max_depth\": 0"));
    assert_eq!(
        e.to_string(),
        "scenes/bad.json: max_depth: 0 is not in 1..=64"
    );
    let e = json_err(&json_with(JSON_SPHERE).replace("\"name\": \"t\", ", ""));
    check(&e, "scenes/bad.json:", &["missing field `name`"]);
}

#[test]
fn files_that_are_missing_unreadable_or_of_another_kind() {
    let e = load("no/such/scene.toml").unwrap_err();
    assert!(matches!(e, SceneError::NotFound { .. }));
    assert_eq!(e.to_string(), "no/such/scene.toml: file not found");
    let e = load("no/such/scene.json").unwrap_err();
    assert_eq!(e.to_string(), "no/such/scene.json: file not found");
    let e = load("scene.fbx").unwrap_err();
    assert!(matches!(e, SceneError::UnsupportedExtension { .. }));
    assert!(
        e.to_string()
            .starts_with("scene.fbx: unsupported file extension"),
        "{e}"
    );
    let e = load("scene").unwrap_err();
    assert!(matches!(e, SceneError::UnsupportedExtension { .. }));
    let e = resolve("bsae").unwrap_err();
    assert_eq!(
        e.to_string(),
        "bsae: no such file, and not a built-in scene (built-ins: base, many, leaves, street)"
    );
    let e = resolve("missing.toml").unwrap_err();
    assert!(matches!(e, SceneError::NotFound { .. }));
    // Not text, and a directory.
    let dir = std::env::temp_dir().join(format!("lightmesh-scene-bad-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("folder.toml")).unwrap();
    std::fs::write(dir.join("binary.toml"), [0xff, 0xfe, 0x00, 0x80]).unwrap();
    for name in ["folder.toml", "binary.toml"] {
        let e = load(dir.join(name)).unwrap_err();
        assert!(matches!(e, SceneError::Read { .. }), "{e:?}");
        assert!(e.to_string().contains(name), "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Mangles valid files at every position; the loaders must answer, not panic.
#[test]
fn mangled_files_never_panic() {
    let mut toml_text =
        std::fs::read_to_string(common::workspace_dir().join("scenes/base.toml")).unwrap();
    // A light mesh, with an inline table over several lines, strings and
    // comments, for the reader of error paths.
    toml_text.push_str(
        "[light_mesh]\npenumbra = 0.2 # r = 0.1\nbounds = {\n  min = [-9, -1, -9],\n  max = [9, 6, 9],\n}\n\
         [[light_mesh.regions]]\nname = \"a \\\" { b\"\nmin = [0, 0, 0]\nmax = [1, 1, 1]\nk = 3\n",
    );
    parse_toml(&toml_text, "m.toml").unwrap_or_else(|e| panic!("{e}"));
    let json_text = std::fs::read_to_string(common::reference_scene("base.json")).unwrap();
    let replacements = [
        '0', '-', '"', '[', ']', '=', '\n', 'x', '9', ',', '{', '}', '.', 'e',
    ];
    let mut runs = 0;
    for (text, is_toml) in [(&toml_text, true), (&json_text, false)] {
        let chars: Vec<char> = text.chars().collect();
        for i in 0..chars.len() {
            let cut: String = chars[..i].iter().collect();
            let mut variants = vec![cut];
            for (k, r) in replacements.iter().enumerate() {
                if (i + k) % 3 == 0 {
                    let mut c = chars.clone();
                    c[i] = *r;
                    variants.push(c.into_iter().collect());
                }
            }
            let mut dropped = chars.clone();
            dropped.remove(i);
            variants.push(dropped.into_iter().collect());
            for v in variants {
                let _ = if is_toml {
                    parse_toml(&v, "m.toml").map(|_| ())
                } else {
                    parse_reference_json(&v, "m.json").map(|_| ())
                };
                runs += 1;
            }
        }
    }
    assert!(runs > 10_000);
}

#[test]
fn deeply_nested_input_is_refused_without_overflowing_the_stack() {
    for depth in [200, 100_000] {
        let open = "[".repeat(depth);
        let e = toml_err(&format!("{CAMERA}up = {open}\n"));
        assert!(e.to_string().starts_with("scenes/bad.toml:4:"), "{e}");
        let e = json_err(&format!("{{\"name\": {open}"));
        assert!(e.to_string().starts_with("scenes/bad.json:1:"), "{e}");
        let closed = format!("{}{}", "[".repeat(depth), "]".repeat(depth));
        let e = toml_err(&format!("{CAMERA}up = {closed}\n"));
        assert!(e.to_string().starts_with("scenes/bad.toml:4:"), "{e}");
    }
}
