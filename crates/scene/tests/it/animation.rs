//! `[animation]` in the native format: targets by name, interpolation,
//! evaluation, and errors with their place in the file.

use lightmesh_core::animation::{Interpolation, Target};
use lightmesh_core::glam::Vec3;
use lightmesh_scene::{LoadOptions, parse_toml_with};

const BASE: &str = r#"
[camera]
position = [0, 1, 5]
look_at = [0, 0, 0]

[materials.white]
albedo = 1

[materials.red]
albedo = [1, 0, 0]

[[objects]]
type = "sphere"
name = "ball"
material = "white"
radius = 1

[[objects]]
type = "box"
name = "crate"
material = "red"
center = [3, 0.5, 0]
half_extents = [0.5, 0.5, 0.5]

[[lights]]
position = [0, 5, 0]
intensity = 10

[[lights]]
type = "spot"
position = [0, 5, 0]
direction = [0, -1, 0]
intensity = 10
"#;

fn load(anim: &str) -> Result<lightmesh_scene::Loaded, lightmesh_scene::SceneError> {
    parse_toml_with(
        &format!("{BASE}\n{anim}"),
        "anim.toml",
        None,
        &LoadOptions::default(),
    )
}

#[test]
fn every_kind_of_target_parses_and_evaluates() {
    let l = load(
        r#"
[animation]
fps = 10

[[animation.tracks]]
target = "camera.position"
times = [0, 2]
values = [[0, 1, 5], [5, 1, 0]]

[[animation.tracks]]
target = "camera.hfov"
times = [0, 2]
values = [60, 30]

[[animation.tracks]]
target = "lights[1].direction"
times = [0, 2]
values = [[0, -1, 0], [1, -1, 0]]

[[animation.tracks]]
target = "lights[0].color"
times = [0, 1]
values = [1, [1, 0.5, 0]]
interpolation = "step"

[[animation.tracks]]
target = "materials.red.kr"
times = [0, 2]
values = [0, 0.5]

[[animation.tracks]]
target = "objects.crate.rotate_deg"
times = [0, 2]
values = [[0, 0, 0], [0, 90, 0]]
interpolation = "smooth"

[[animation.tracks]]
target = "objects.ball.scale"
times = [0, 2]
values = [1, 2]
"#,
    )
    .unwrap();
    let a = l.animation.unwrap();
    assert_eq!(a.duration, 2.0);
    assert_eq!(a.frames(), 21);
    assert_eq!(a.tracks[3].interpolation, Interpolation::Step);
    assert_eq!(a.tracks[5].target, Target::ObjectRotate(1));
    let s = a.scene_at(&l.scene, 1.0);
    assert_eq!(s.camera.position, Vec3::new(2.5, 1.0, 2.5));
    assert_eq!(s.camera.hfov_deg, 45.0);
    assert_eq!(s.lights[0].color, Vec3::new(1.0, 0.5, 0.0));
    let red = s.materials.iter().find(|m| m.name == "red").unwrap();
    assert_eq!(red.kr, 0.25);
    // The crate turns about its own centre: its centre stays put.
    let end = a.scene_at(&l.scene, 2.0);
    let c = end.objects[1]
        .world_from_object
        .transform_point3(Vec3::ZERO);
    let c0 = l.scene.objects[1]
        .world_from_object
        .transform_point3(Vec3::ZERO);
    assert!((c - c0).length() < 1e-5, "{c} vs {c0}");
    let x = end.objects[1].world_from_object.transform_vector3(Vec3::X);
    assert!((x - Vec3::NEG_Z).length() < 1e-5, "{x}");
    // The ball doubled.
    let r = end.objects[0]
        .world_from_object
        .transform_vector3(Vec3::X)
        .length();
    assert!((r - 2.0).abs() < 1e-6);
    end.validate().unwrap();
}

#[test]
fn bad_keyframes_are_refused_with_their_place() {
    let cases = [
        (
            "[animation]\n[[animation.tracks]]\ntarget = \"camera.position\"\ntimes = [1, 0]\nvalues = [0, 1]\n",
            "animation.tracks[0].times[1]: 0 does not come after 1: times must increase",
        ),
        (
            "[animation]\n[[animation.tracks]]\ntarget = \"camera.fov\"\ntimes = [0]\nvalues = [1]\n",
            "animation.tracks[0].target: unknown target \"camera.fov\"",
        ),
        (
            "[animation]\n[[animation.tracks]]\ntarget = \"lights[7].position\"\ntimes = [0]\nvalues = [1]\n",
            "animation.tracks[0].target: light 7 does not exist (the scene has 2)",
        ),
        (
            "[animation]\n[[animation.tracks]]\ntarget = \"lights[0].direction\"\ntimes = [0]\nvalues = [1]\n",
            "light 0 is a point light: it has no direction",
        ),
        (
            "[animation]\n[[animation.tracks]]\ntarget = \"materials.gold.ks\"\ntimes = [0]\nvalues = [1]\n",
            "no material named \"gold\"",
        ),
        (
            "[animation]\n[[animation.tracks]]\ntarget = \"camera.hfov\"\ntimes = [0, nan]\nvalues = [1, 2]\n",
            "animation.tracks[0].times[1]: NaN is not a finite number",
        ),
        (
            "[animation]\n[[animation.tracks]]\ntarget = \"camera.hfov\"\ntimes = [0]\nvalues = [1]\ninterpolation = \"cubic\"\n",
            "unknown interpolation \"cubic\" (expected linear, smooth or step)",
        ),
        (
            "[animation]\nfps = 0\n",
            "animation.fps: 0 is not in (0, 1000]",
        ),
        (
            "[animation]\n[[animation.tracks]]\ntarget = \"camera.hfov\"\ntimes = [0]\nvalues = [1]\nease = 1\n",
            "unknown field `ease`",
        ),
    ];
    // Errors point at the track (or the key) they are about.
    let line_of = |anim: &str, key: &str| {
        let full = format!("{BASE}\n{anim}");
        full.lines().position(|l| l.starts_with(key)).unwrap() + 1
    };
    let e = load(cases[0].0).err().unwrap().to_string();
    let line = line_of(cases[0].0, "[[animation.tracks]]");
    assert!(e.starts_with(&format!("anim.toml:{line}:1: ")), "{e}");
    let e = load(cases[1].0).err().unwrap().to_string();
    let line = line_of(cases[1].0, "target");
    assert!(e.starts_with(&format!("anim.toml:{line}:10: ")), "{e}");
    for (anim, want) in cases {
        let e = load(anim)
            .err()
            .unwrap_or_else(|| panic!("accepted:\n{anim}"))
            .to_string();
        assert!(e.contains(want), "{e:?} lacks {want:?}");
        assert!(e.starts_with("anim.toml:"), "{e}");
    }
}
