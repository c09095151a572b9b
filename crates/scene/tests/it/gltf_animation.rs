//! glTF animations: a small hand-made file whose parent node moves (LINEAR
//! translation), whose child mesh node turns (STEP rotation) and grows
//! (CUBICSPLINE scale), with an animated spot light and camera, checked
//! against transforms worked out by hand; bad animation data; the assimp
//! models with animations; imports of an animated file; two frames of a
//! [`Sequence`].

use std::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};
use std::path::PathBuf;
use std::sync::atomic::AtomicUsize;

use lightmesh_core::animation::{Animation, Sequence};
use lightmesh_core::glam::{Affine3A, Quat, Vec3};
use lightmesh_core::integrator::RenderSettings;
use lightmesh_core::scene::{LightKind, Scene};
use lightmesh_scene::gltf::{load_gltf, parse_gltf};
use lightmesh_scene::{ImportOptions, Imported, LoadOptions, Loaded, SceneError, load_with};
use serde_json::{Value, json};

/// Accessors over one buffer, one buffer view each.
#[derive(Default)]
struct Buffer {
    bytes: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Buffer {
    fn add(&mut self, bytes: &[u8], accessor: Value) -> usize {
        while self.bytes.len() % 4 != 0 {
            self.bytes.push(0);
        }
        self.views.push(json!({
            "buffer": 0, "byteOffset": self.bytes.len(), "byteLength": bytes.len()
        }));
        self.bytes.extend_from_slice(bytes);
        let mut a = accessor;
        a["bufferView"] = json!(self.views.len() - 1);
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    fn floats(&mut self, ty: &str, data: &[f32]) -> usize {
        let n = match ty {
            "SCALAR" => 1,
            "VEC3" => 3,
            _ => 4,
        };
        let bytes: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.add(
            &bytes,
            json!({"componentType": 5126, "count": data.len() / n, "type": ty}),
        )
    }

    fn normalized_shorts(&mut self, data: &[f32]) -> usize {
        let bytes: Vec<u8> = data
            .iter()
            .flat_map(|x| ((x * 32767.0).round() as i16).to_le_bytes())
            .collect();
        self.add(
            &bytes,
            json!({"componentType": 5122, "normalized": true, "count": data.len() / 4, "type": "VEC4"}),
        )
    }
}

/// Accessor indices of [`animated`] that the bad-input tests point at.
struct Spare {
    /// Times 0, 2, 1.
    unsorted: usize,
    /// Three translations.
    three_vec3: usize,
    /// Two zero quaternions.
    zero_quats: usize,
}

/// The test file, as JSON. Nodes:
///
/// 0 "Parent" (children 1, 2): translation (0,0,0) -> (4,0,0) over 0..2 s, LINEAR
/// 1 "Child" at (2,0,0), a mesh of two primitives: rotation about Z by 0,
///   90, 180 degrees at 0, 1, 2 s (STEP); scale by a cubic spline over 0..2 s
///   from 1 (out-tangent (1,0,0)) to 3 (in-tangent (0,1,0))
/// 2 "Lamp" at (0,3,0), a spot light: rotation about X 0 -> 90 degrees over
///   0..2 s (LINEAR, normalized shorts)
/// 3 "Fixed" camera at (0,0,10)
/// 4 "Moving" camera: translation (0,0,10) -> (0,0,20) over 0..2 s
/// 5 "Still" mesh at (-3,0,0)
///
/// Animation 0 "Move" holds those channels and a weights channel; animation
/// 1 "Idle" scales the parent: an alternative clip, not played.
fn animated() -> (Value, Spare) {
    let mut b = Buffer::default();
    let triangle = b.floats("VEC3", &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    let t02 = b.floats("SCALAR", &[0.0, 2.0]);
    let t012 = b.floats("SCALAR", &[0.0, 1.0, 2.0]);
    let parent_t = b.floats("VEC3", &[0.0, 0.0, 0.0, 4.0, 0.0, 0.0]);
    let q = |angle: f32, axis: Vec3| Quat::from_axis_angle(axis, angle).to_array();
    let child_r: Vec<f32> = [0.0, FRAC_PI_2, PI]
        .iter()
        .flat_map(|&a| q(a, Vec3::Z))
        .collect();
    let child_r = b.floats("VEC4", &child_r);
    #[rustfmt::skip]
    let child_s = b.floats("VEC3", &[
        9.0, 9.0, 9.0,  1.0, 1.0, 1.0,  1.0, 0.0, 0.0,
        0.0, 1.0, 0.0,  3.0, 3.0, 3.0,  9.0, 9.0, 9.0,
    ]);
    let lamp_r: Vec<f32> = [0.0, FRAC_PI_2]
        .iter()
        .flat_map(|&a| q(a, Vec3::X))
        .collect();
    let lamp_r = b.normalized_shorts(&lamp_r);
    let camera_t = b.floats("VEC3", &[0.0, 0.0, 10.0, 0.0, 0.0, 20.0]);
    let spare = Spare {
        unsorted: b.floats("SCALAR", &[0.0, 2.0, 1.0]),
        three_vec3: b.floats("VEC3", &[0.0; 9]),
        zero_quats: b.floats("VEC4", &[0.0; 8]),
    };
    use base64::Engine;
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&b.bytes)
    );
    let sampler = |input: usize, output: usize, interpolation: &str| json!({"input": input, "output": output, "interpolation": interpolation});
    let channel = |sampler: usize, node: usize, path: &str| json!({"sampler": sampler, "target": {"node": node, "path": path}});
    let doc = json!({
        "asset": {"version": "2.0", "generator": "lightmesh test"},
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"type": "spot", "intensity": 683, "spot": {"outerConeAngle": 0.6}}]}},
        "scene": 0,
        "scenes": [{"nodes": [0, 3, 4, 5]}],
        "nodes": [
            {"name": "Parent", "children": [1, 2]},
            {"name": "Child", "mesh": 0, "translation": [2, 0, 0]},
            {"name": "Lamp", "translation": [0, 3, 0], "extensions": {"KHR_lights_punctual": {"light": 0}}},
            {"name": "Fixed", "camera": 0, "translation": [0, 0, 10]},
            {"name": "Moving", "camera": 0, "translation": [0, 0, 10]},
            {"name": "Still", "mesh": 1, "translation": [-3, 0, 0]}
        ],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "aspectRatio": 1.5, "znear": 0.1}}],
        "meshes": [
            {"primitives": [{"attributes": {"POSITION": triangle}}, {"attributes": {"POSITION": triangle}}]},
            {"primitives": [{"attributes": {"POSITION": triangle}}]}
        ],
        "animations": [
            {
                "name": "Move",
                "samplers": [
                    sampler(t02, parent_t, "LINEAR"),
                    sampler(t012, child_r, "STEP"),
                    sampler(t02, child_s, "CUBICSPLINE"),
                    sampler(t02, lamp_r, "LINEAR"),
                    sampler(t02, camera_t, "LINEAR"),
                    sampler(t02, t02, "LINEAR")
                ],
                "channels": [
                    channel(0, 0, "translation"),
                    channel(1, 1, "rotation"),
                    channel(2, 1, "scale"),
                    channel(3, 2, "rotation"),
                    channel(4, 4, "translation"),
                    channel(5, 1, "weights")
                ]
            },
            {
                "name": "Idle",
                "samplers": [sampler(t02, parent_t, "LINEAR")],
                "channels": [channel(0, 0, "scale")]
            }
        ],
        "buffers": [{"byteLength": b.bytes.len(), "uri": uri}],
        "bufferViews": b.views,
        "accessors": b.accessors
    });
    (doc, spare)
}

fn parse(doc: &Value) -> Result<Imported, SceneError> {
    parse_gltf(
        &serde_json::to_vec(doc).unwrap(),
        "anim.gltf",
        None,
        &ImportOptions::default(),
    )
}

/// The file written to a folder of its own, for the loaders that take paths.
fn written(name: &str, extra: &[(&str, &str)]) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("lightmesh-gltf-anim-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("anim.gltf"),
        serde_json::to_vec(&animated().0).unwrap(),
    )
    .unwrap();
    for (file, text) in extra {
        std::fs::write(dir.join(file), text).unwrap();
    }
    dir
}

/// The scene of a whole file, with `camera`.
fn loaded(camera: Option<&str>) -> Loaded {
    parse(&animated().0)
        .unwrap()
        .into_scene("anim.gltf", "anim", camera)
        .unwrap()
}

fn close(a: &Affine3A, b: &Affine3A) -> bool {
    (a.matrix3 - b.matrix3)
        .abs()
        .to_cols_array()
        .iter()
        .all(|d| *d < 1e-5)
        && (a.translation - b.translation).abs().max_element() < 1e-5
}

fn near(a: Vec3, b: Vec3) -> bool {
    (a - b).abs().max_element() < 1e-5
}

/// The child's world transform worked out by hand: the parent at
/// `(x, 0, 0)`, the child 2 along X, turned `turns` quarter turns about Z,
/// scaled by `s`.
fn child(x: f32, turns: f32, s: Vec3) -> Affine3A {
    Affine3A::from_translation(Vec3::new(x + 2.0, 0.0, 0.0))
        * Affine3A::from_quat(Quat::from_rotation_z(turns * FRAC_PI_2))
        * Affine3A::from_scale(s)
}

fn at(l: &Loaded, t: f32) -> Scene {
    l.animation.as_ref().unwrap().scene_at(&l.scene, t)
}

#[test]
fn nodes_move_as_worked_out_by_hand() {
    let l = loaded(None);
    let a = l.animation.as_ref().expect("the file is animated");
    assert_eq!((a.fps, a.duration), (24.0, 2.0));
    // Frames 0..=48: the last at t = 2 s, Blender's frame 48.
    assert_eq!(a.frames(), 49);
    assert_eq!(a.time(48), 2.0);
    assert!(a.tracks.is_empty());
    // Two primitives on the child (objects 0 and 1), one on the still node.
    assert_eq!(l.scene.objects.len(), 3);
    assert_eq!(a.moving_objects(), [0, 1]);

    // The cubic spline's scale (keys at 0 and 2 s, td = 2) at u = t / 2:
    // h00 v0 + td h10 b0 + h01 v1 + td h11 a1 with v0 = 1, b0 = (1,0,0),
    // v1 = 3, a1 = (0,1,0).
    let spline = |u: f32| {
        let (u2, u3) = (u * u, u * u * u);
        let (h00, h10, h01, h11) = (
            2.0 * u3 - 3.0 * u2 + 1.0,
            u3 - 2.0 * u2 + u,
            -2.0 * u3 + 3.0 * u2,
            u3 - u2,
        );
        Vec3::ONE * h00 + Vec3::X * (2.0 * h10) + Vec3::splat(3.0) * h01 + Vec3::Y * (2.0 * h11)
    };
    // The same numbers as fractions: u = 1/4 gives the basis (27/32,
    // 9/64, 5/32, -3/64).
    assert!(near(spline(0.25), Vec3::new(1.59375, 1.21875, 1.3125)));
    assert!(near(spline(0.5), Vec3::new(2.25, 1.75, 2.0)));

    for (t, x, turns, s) in [
        (0.0, 0.0, 0.0, Vec3::ONE),
        (0.5, 1.0, 0.0, spline(0.25)),
        // The rotation steps to its second key at 1 s exactly.
        (0.999, 1.998, 0.0, spline(0.4995)),
        (1.0, 2.0, 1.0, spline(0.5)),
        (1.5, 3.0, 1.0, spline(0.75)),
        // After the last key: the last values.
        (2.0, 4.0, 2.0, Vec3::splat(3.0)),
        (7.0, 4.0, 2.0, Vec3::splat(3.0)),
    ] {
        let s_t = at(&l, t);
        let want = child(x, turns, s);
        for o in 0..2 {
            let got = s_t.objects[o].world_from_object;
            assert!(
                close(&got, &want),
                "t = {t}: object {o}: {got:?}, expected {want:?}"
            );
        }
        // The still node's object does not move.
        assert_eq!(
            s_t.objects[2].world_from_object,
            l.scene.objects[2].world_from_object
        );
        s_t.validate().unwrap();
    }
    // One point by hand: at 1.5 s the child's local (1, 0, 0) is scaled to
    // (2.78125, 0, 0), turned to (0, 2.78125, 0) and carried to x = 5.
    let p = at(&l, 1.5).objects[0]
        .world_from_object
        .transform_point3(Vec3::X);
    assert!(near(p, Vec3::new(5.0, 2.78125, 0.0)), "{p}");
    // The base scene is the rest pose, which is also the pose at 0.
    assert!(close(
        &l.scene.objects[0].world_from_object,
        &child(0.0, 0.0, Vec3::ONE)
    ));
}

#[test]
fn the_light_rides_its_parent_and_turns() {
    let l = loaded(None);
    assert_eq!(l.scene.lights.len(), 1);
    for (t, x, angle) in [
        (0.0, 0.0, 0.0),
        (1.0, 2.0, FRAC_PI_4),
        (3.0, 4.0, FRAC_PI_2),
    ] {
        let s = at(&l, t);
        let light = &s.lights[0];
        assert!(
            near(light.position, Vec3::new(x, 3.0, 0.0)),
            "t = {t}: {}",
            light.position
        );
        // -Z turned about X by `angle`: (0, sin, -cos).
        let LightKind::Spot { direction, .. } = light.kind else {
            panic!("a spot light")
        };
        let want = Vec3::new(0.0, angle.sin(), -angle.cos());
        // The keys are normalized shorts: 1/32767 of rounding.
        assert!((direction - want).length() < 1e-4, "t = {t}: {direction}");
    }
}

#[test]
fn the_chosen_camera_follows_its_node() {
    // The first camera is still, whatever the animation does.
    let l = loaded(None);
    assert_eq!(l.scene.camera.position, Vec3::new(0.0, 0.0, 10.0));
    assert_eq!(at(&l, 1.0).camera, l.scene.camera);
    // "Moving" rides its translation channel, looking along -Z, +Y up.
    let l = loaded(Some("Moving"));
    for (t, z) in [(0.0, 10.0), (1.0, 15.0), (2.0, 20.0), (5.0, 20.0)] {
        let c = at(&l, t).camera;
        assert!(
            near(c.position, Vec3::new(0.0, 0.0, z)),
            "t = {t}: {}",
            c.position
        );
        assert!(near((c.look_at - c.position).normalize(), Vec3::NEG_Z));
        assert!(near(c.up, Vec3::Y));
        // The field of view and resolution stay the file's.
        assert_eq!(
            (c.hfov_deg, c.width, c.height),
            (
                l.scene.camera.hfov_deg,
                l.scene.camera.width,
                l.scene.camera.height
            )
        );
    }
}

#[test]
fn warnings_and_notes_say_what_is_played() {
    let l = loaded(None);
    let has = |list: &[String], part: &str| list.iter().any(|w| w.contains(part));
    assert!(
        has(
            &l.warnings,
            "morph target animation (weights channels): ignored"
        ),
        "{:?}",
        l.warnings
    );
    assert!(!has(&l.warnings, "animations: "), "{:?}", l.warnings);
    assert!(
        has(
            &l.notes,
            "animations not played: \"Idle\" (animations[1]) (each animates a node that \"Move\" (animations[0]) animates: alternative clips play one at a time)"
        ),
        "{:?}",
        l.notes
    );
    assert!(!has(&l.notes, "played together"), "{:?}", l.notes);
    assert!(
        has(
            &l.notes,
            "animation: 2 s, 5 channels, at 24 frames per second"
        ),
        "{:?}",
        l.notes
    );
}

#[test]
fn clips_on_other_nodes_play_together() {
    // Blender writes an action per object as a clip of its own; in Blender
    // they play together. A weights-only clip in front (not played, not in
    // the way), "Move", "Idle" (the parent again: left out) and "Spin",
    // which turns the still node: played with "Move".
    let (mut doc, _) = animated();
    let anims = doc["animations"].as_array_mut().unwrap();
    let morph = json!({"name": "Morph", "samplers": [{"input": 1, "output": 1}],
                       "channels": [{"sampler": 0, "target": {"node": 1, "path": "weights"}}]});
    anims.insert(0, morph);
    // The child's rotation keys (0, 90, 180 degrees about Z at 0, 1, 2 s).
    let spin = json!({"name": "Spin", "samplers": [{"input": 2, "output": 4, "interpolation": "LINEAR"}],
                      "channels": [{"sampler": 0, "target": {"node": 5, "path": "rotation"}}]});
    anims.push(spin);
    let l = parse(&doc)
        .unwrap()
        .into_scene("anim.gltf", "anim", None)
        .unwrap();
    let has = |part: &str| l.notes.iter().any(|n| n.contains(part));
    assert!(
        has(
            "animations played together (they animate different nodes): \"Move\" (animations[1]), \"Spin\" (animations[3])"
        ),
        "{:?}",
        l.notes
    );
    assert!(
        has(
            "animations not played: \"Idle\" (animations[2]) (each animates a node that an animation played before it animates"
        ),
        "{:?}",
        l.notes
    );
    let a = l.animation.as_ref().unwrap();
    assert_eq!(a.moving_objects(), [0, 1, 2]);
    assert_eq!(a.nodes.as_ref().unwrap().channels.len(), 6);
    // Both clips run on one clock: at 1.5 s the still node has turned by
    // 135 degrees and the child is where "Move" alone puts it.
    let s = at(&l, 1.5);
    let want = Affine3A::from_translation(Vec3::new(-3.0, 0.0, 0.0))
        * Affine3A::from_quat(Quat::from_rotation_z(1.5 * FRAC_PI_2));
    assert!(close(&s.objects[2].world_from_object, &want));
    assert!(close(
        &s.objects[0].world_from_object,
        &at(&loaded(None), 1.5).objects[0].world_from_object
    ));

    // Only weights anywhere: nothing to play.
    let anims = doc["animations"].as_array_mut().unwrap();
    anims.truncate(1);
    let i = parse(&doc).unwrap();
    assert!(i.animation.is_none());
    assert!(
        i.warnings.iter().any(|w| w.contains("nothing is played")),
        "{:?}",
        i.warnings
    );
}

#[test]
fn an_animated_matrix_node_is_decomposed() {
    let (mut doc, _) = animated();
    doc["nodes"][1] = json!({"name": "Child", "mesh": 0,
        "matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 2,0,0,1]});
    let l = parse(&doc)
        .unwrap()
        .into_scene("anim.gltf", "anim", None)
        .unwrap();
    assert!(
        l.warnings.iter().any(|w| w.contains("decomposed")),
        "{:?}",
        l.warnings
    );
    let got = at(&l, 1.5).objects[0].world_from_object;
    let s = l.animation.as_ref().unwrap().nodes.as_ref().unwrap();
    assert_eq!(s.nodes.len(), 6);
    // A mirroring matrix decomposes too (the sign goes to the scale).
    let (mut doc, _) = animated();
    doc["nodes"][5] = json!({"name": "Still", "mesh": 1,
        "matrix": [-1,0,0,0, 0,1,0,0, 0,0,1,0, -3,0,0,1]});
    doc["animations"][0]["channels"][4]["target"]["node"] = json!(5);
    let l = parse(&doc)
        .unwrap()
        .into_scene("anim.gltf", "anim", None)
        .unwrap();
    let m = at(&l, 1.0).objects[2].world_from_object;
    let want = Affine3A::from_translation(Vec3::new(0.0, 0.0, 15.0))
        * Affine3A::from_scale(Vec3::new(-1.0, 1.0, 1.0));
    assert!(close(&m, &want), "{m:?}");
    assert!(close(
        &got,
        &at(&loaded(None), 1.5).objects[0].world_from_object
    ));
}

#[test]
fn zero_scale_keys_shrink_objects_to_specks() {
    // Blender hides objects by keying their scale to 0: the object is still
    // imported (at its rest scale of zero) and every frame validates.
    let (mut doc, _) = animated();
    doc["nodes"][1]["scale"] = json!([0, 0, 0]);
    doc["animations"][0]["channels"][2] =
        json!({"sampler": 0, "target": {"node": 1, "path": "scale"}});
    // Sampler 0 takes the scale from (0,0,0) to (4,0,0): y and z stay 0.
    let l = parse(&doc)
        .unwrap()
        .into_scene("anim.gltf", "anim", None)
        .unwrap();
    assert_eq!(l.scene.objects.len(), 3);
    let a = l.animation.as_ref().unwrap();
    for f in 0..a.frames() {
        a.scene_at(&l.scene, a.time(f)).validate().unwrap();
    }
    let m = at(&l, 1.0).objects[0].world_from_object;
    assert!((m.matrix3.x_axis.length() - 2.0).abs() < 1e-5);
    assert!((m.matrix3.y_axis.length() - 1e-4).abs() < 1e-9);
}

#[test]
fn bad_animation_data_is_refused_with_its_place() {
    let (doc, spare) = animated();
    let n = doc["accessors"].as_array().unwrap().len();
    type Edit = Box<dyn Fn(&mut Value)>;
    let cases: Vec<(Edit, String)> = vec![
        (
            Box::new(move |d| d["animations"][0]["samplers"][0]["input"] = json!(spare.unsorted)),
            format!(
                "anim.gltf: animations[0].samplers[0]: input (accessors[{}]): [2] = 1 does not come after [1] = 2 (key times must increase)",
                spare.unsorted
            ),
        ),
        (
            Box::new(move |d| d["animations"][0]["samplers"][0]["output"] = json!(spare.three_vec3)),
            format!(
                "anim.gltf: animations[0].samplers[0]: output (accessors[{}]): 3 values for the 2 keys of input (accessors[1]) (LINEAR needs 1 per key)",
                spare.three_vec3
            ),
        ),
        (
            Box::new(|d| d["animations"][0]["samplers"][2]["output"] = json!(3)),
            "anim.gltf: animations[0].samplers[2]: output (accessors[3]): 2 values for the 2 keys of input (accessors[1]) (CUBICSPLINE needs 3 per key)".into(),
        ),
        (
            Box::new(|d| d["animations"][0]["samplers"][1]["output"] = json!(3)),
            "anim.gltf: animations[0].samplers[1]: output (accessors[3]): is VEC3 of floats, expected VEC4 of floats or of normalized bytes or shorts (rotation quaternions)".into(),
        ),
        (
            Box::new(|d| d["animations"][0]["samplers"][0]["input"] = json!(3)),
            "anim.gltf: animations[0].samplers[0]: input (accessors[3]): is VEC3 of floats, expected SCALAR of floats (key times in seconds)".into(),
        ),
        (
            Box::new(|d| d["animations"][0]["samplers"][0]["output"] = json!(1)),
            "anim.gltf: animations[0].samplers[0]: output (accessors[1]): is SCALAR of floats, expected VEC3 of floats".into(),
        ),
        (
            Box::new(move |d| d["animations"][0]["samplers"][1]["output"] = json!(spare.zero_quats)),
            format!(
                "anim.gltf: animations[0].samplers[1]: output (accessors[{}]): [0] = [0, 0, 0, 0] is not a rotation",
                spare.zero_quats
            ),
        ),
        (
            Box::new(|d| d["animations"][0]["channels"][0]["target"]["node"] = json!(99)),
            "anim.gltf: animations[0].channels[0].target.node: nodes[99] does not exist (the file has 6 nodes)".into(),
        ),
        (
            Box::new(|d| d["animations"][0]["channels"][0]["sampler"] = json!(9)),
            "anim.gltf: animations[0].channels[0].sampler: samplers[9] does not exist (animations[0] has 6 samplers)".into(),
        ),
        (
            Box::new(move |d| d["animations"][0]["samplers"][0]["input"] = json!(n + 5)),
            format!(
                "anim.gltf: animations[0].samplers[0]: input: accessors[{}] does not exist (the file has {n} accessors)",
                n + 5
            ),
        ),
        (
            Box::new(|d| d["animations"][0]["samplers"][0]["interpolation"] = json!("BEZIER")),
            "anim.gltf: animations[0].samplers[0].interpolation: is not LINEAR, STEP or CUBICSPLINE".into(),
        ),
        (
            Box::new(|d| d["animations"][0]["channels"][4]["target"] = json!({"node": 0, "path": "translation"})),
            "anim.gltf: animations[0].channels[4].target: nodes[0].translation is already animated by channels[0] of the same animation".into(),
        ),
        (
            Box::new(|d| {
                d["nodes"][1]["matrix"] = json!([0,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]);
                d["nodes"][1].as_object_mut().unwrap().remove("translation");
            }),
            "anim.gltf: nodes[1].matrix: is singular".into(),
        ),
    ];
    for (edit, want) in cases {
        let mut d = doc.clone();
        edit(&mut d);
        let result = std::panic::catch_unwind(|| parse(&d));
        let e = match result {
            Ok(Err(e)) => e,
            Ok(Ok(_)) => panic!("accepted; expected {want:?}"),
            Err(_) => panic!("panicked; expected {want:?}"),
        };
        assert!(matches!(e, SceneError::Invalid { .. }), "{e}");
        assert!(e.to_string().starts_with(&want), "{e}\nexpected {want}");
    }
}

#[test]
fn unknown_paths_are_warned_about() {
    // KHR_animation_pointer's "pointer" path with a node; a channel without
    // one does not parse (the gltf crate requires `node`), with a hint.
    let (mut doc, _) = animated();
    doc["animations"][0]["channels"][5]["target"]["path"] = json!("pointer");
    let i = parse(&doc).unwrap();
    assert!(
        i.warnings
            .iter()
            .any(|w| w == "animation channels of an unknown path: ignored"),
        "{:?}",
        i.warnings
    );
    assert!(i.animation.is_some());
    doc["animations"][0]["channels"][5]["target"] = json!({"path": "pointer"});
    let e = parse(&doc).unwrap_err();
    assert!(matches!(e, SceneError::Parse { .. }), "{e}");
    assert!(e.to_string().contains("missing field `node` (an animation channel's target has no node: channels of KHR_animation_pointer are not supported)"), "{e}");
}

#[test]
fn channels_outside_the_scene_are_noted() {
    let (mut doc, _) = animated();
    // Node 5 left out of the scene: the "Idle" clip is not played anyway;
    // move the camera channel onto it.
    doc["scenes"][0]["nodes"] = json!([0, 3, 4]);
    doc["animations"][0]["channels"][4]["target"]["node"] = json!(5);
    let i = parse(&doc).unwrap();
    assert!(
        i.notes
            .iter()
            .any(|n| n.contains("1 of its 5 channels animate nodes outside the scene")),
        "{:?}",
        i.notes
    );
    let g = i.animation.unwrap().nodes.unwrap();
    assert_eq!(g.channels.len(), 4);
    assert_eq!(g.nodes.len(), 5);
}

#[test]
fn files_without_animations_have_none() {
    let (mut doc, _) = animated();
    doc.as_object_mut().unwrap().remove("animations");
    let i = parse(&doc).unwrap();
    assert!(i.animation.is_none());
    assert!(i.cameras.iter().all(|c| c.node.is_none()));
}

const ASSIMP: &str = "/usr/share/assimp/models/glTF2";

#[test]
fn assimp_models_with_animations() {
    let dir = PathBuf::from(ASSIMP);
    if !dir.is_dir() {
        assert!(
            std::env::var_os("LIGHTMESH_REQUIRE_ASSIMP").is_none_or(|v| v == "0"),
            "LIGHTMESH_REQUIRE_ASSIMP is set but {ASSIMP} is missing"
        );
        eprintln!("skipped: {ASSIMP} is missing (the Debian package assimp-testmodels)");
        return;
    }
    let load = |f: &str| load_gltf(&dir.join(f), &ImportOptions::default()).unwrap();
    let has = |i: &Imported, part: &str| i.warnings.iter().any(|w| w.contains(part));

    // A skin whose joint turns: the rotation is played, but nothing drawn
    // hangs from the joint (skins are not applied).
    let i = load("simple_skin/simple_skin.gltf");
    assert!(has(&i, "skins: 1 ignored"), "{:?}", i.warnings);
    assert!(
        has(&i, "animated skin joints: no effect"),
        "{:?}",
        i.warnings
    );
    let l = i.into_scene("simple_skin", "simple_skin", None).unwrap();
    let a = l.animation.as_ref().unwrap();
    assert!(a.moving_objects().is_empty());
    assert_eq!(a.nodes.as_ref().unwrap().channels.len(), 1);
    assert!(a.duration > 0.0);
    assert_eq!(at(&l, a.duration * 0.5).objects, l.scene.objects);

    // Morph target weights only: warned about, nothing to play.
    let i = load("glTF-Sample-Models/AnimatedMorphCube-glTF/AnimatedMorphCube.gltf");
    assert!(has(&i, "morph targets: ignored"), "{:?}", i.warnings);
    assert!(
        has(&i, "morph target animation (weights channels): ignored"),
        "{:?}",
        i.warnings
    );
    assert!(i.animation.is_none());
}

#[test]
fn whole_files_and_imports_play() {
    let dir = written(
        "import",
        &[
            (
                "scene.toml",
                "[[imports]]\nfile = \"anim.gltf\"\ntransform = { translate = [0, 0, -5] }\n\n\
                 [[imports]]\nfile = \"anim.gltf\"\ntransform = { translate = [0, 10, 0] }\nlights = false\n",
            ),
            (
                "tracks.toml",
                "[camera]\nposition = [0, 0, 30]\nlook_at = [0, 0, 0]\n\n\
                 [[imports]]\nfile = \"anim.gltf\"\n\n\
                 [animation]\nfps = 10\n\n\
                 [[animation.tracks]]\ntarget = \"objects.Child.0.translate\"\ntimes = [0]\nvalues = [[0, 0, 1]]\n",
            ),
        ],
    );
    // The whole file, through the path loader.
    let opts = LoadOptions {
        camera: Some("Moving".into()),
        ..Default::default()
    };
    let l = load_with(dir.join("anim.gltf"), &opts).unwrap();
    assert!(near(at(&l, 1.0).camera.position, Vec3::new(0.0, 0.0, 15.0)));

    // Imported twice: each copy plays under its own transform; the first
    // import's first camera ("Fixed") is still; the second copy's light is
    // left out, and so is its binding.
    let l = load_with(dir.join("scene.toml"), &LoadOptions::default()).unwrap();
    let a = l.animation.as_ref().expect("imports play");
    assert_eq!((a.fps, a.duration), (24.0, 2.0));
    assert_eq!(l.scene.objects.len(), 6);
    assert_eq!(l.scene.lights.len(), 1);
    assert_eq!(a.moving_objects(), [0, 1, 3, 4]);
    let s = at(&l, 1.5);
    let first = Affine3A::from_translation(Vec3::new(0.0, 0.0, -5.0));
    let second = Affine3A::from_translation(Vec3::new(0.0, 10.0, 0.0));
    let spline = Vec3::new(2.78125, 2.40625, 2.6875);
    assert!(close(
        &s.objects[0].world_from_object,
        &(first * child(3.0, 1.0, spline))
    ));
    assert!(close(
        &s.objects[4].world_from_object,
        &(second * child(3.0, 1.0, spline))
    ));
    assert!(near(s.lights[0].position, Vec3::new(3.0, 3.0, -5.0)));
    assert_eq!(s.camera, l.scene.camera);
    // The moving camera of the second import.
    let opts = LoadOptions {
        camera: Some("Moving".into()),
        ..Default::default()
    };
    let l = load_with(dir.join("scene.toml"), &opts).unwrap();
    assert!(near(at(&l, 1.0).camera.position, Vec3::new(0.0, 0.0, 10.0)));

    // Tracks of the native file on top of an import's nodes; the native
    // camera does not follow any node.
    let l = load_with(dir.join("tracks.toml"), &LoadOptions::default()).unwrap();
    let a = l.animation.as_ref().unwrap();
    assert_eq!((a.fps, a.duration), (10.0, 2.0));
    let s = at(&l, 1.5);
    assert!(close(
        &s.objects[0].world_from_object,
        &(Affine3A::from_translation(Vec3::Z) * child(3.0, 1.0, spline))
    ));
    assert_eq!(s.camera.position, Vec3::new(0.0, 0.0, 30.0));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_sequence_renders_the_motion() {
    let mut l = loaded(None);
    let (w, h) = (48, 32);
    l.scene.camera.width = w;
    l.scene.camera.height = h;
    // The spot light lies in the triangles' plane: a point light in front
    // shows them.
    l.scene.lights.push(lightmesh_core::scene::Light::point(
        Vec3::new(0.0, 0.0, 8.0),
        Vec3::ONE,
        50.0,
    ));
    let animation = Animation {
        fps: 1.0,
        ..l.animation.clone().unwrap()
    };
    let settings = RenderSettings::default();
    let rows = AtomicUsize::new(0);
    let mut seq = Sequence::new(&l.scene, &animation, settings.clone(), false).unwrap();
    let (f0, s0) = seq.render(0, &rows).unwrap();
    let (f1, s1) = seq.render(1, &rows).unwrap();
    assert_eq!(s0.objects_moved, 0);
    assert_eq!(s1.objects_moved, 2);
    // The still triangle (x from -3 to -2) is in the left half, the moving
    // ones (x from 2 to 4 and beyond) in the right half.
    let pixels = |x0: u32, x1: u32| (0..h).flat_map(move |y| (x0..x1).map(move |x| (x, y)));
    assert!(
        pixels(0, w / 2).any(|(x, y)| f0.get(x, y).max_element() > 0.0),
        "the still triangle is lit"
    );
    assert!(
        pixels(0, w / 2).all(|(x, y)| f0.get(x, y) == f1.get(x, y)),
        "the still half of the frames is the same"
    );
    let moved = pixels(w / 2, w)
        .filter(|&(x, y)| f0.get(x, y) != f1.get(x, y))
        .count();
    assert!(
        moved > 4,
        "the moving half of the frames changes: {moved} pixels"
    );
    // Frame 1 alone is frame 1 of the sequence.
    let mut alone = Sequence::new(&l.scene, &animation, settings, false).unwrap();
    let (g1, _) = alone.render(1, &rows).unwrap();
    assert!((0..h).all(|y| (0..w).all(|x| g1.get(x, y) == f1.get(x, y))));
}

/// Hundreds of mutations of the file's animation JSON and of its buffer
/// (times and values), fixed seed: loading and playing never panics.
#[test]
fn mutated_animations_never_panic() {
    use base64::Engine;
    let engine = &base64::engine::general_purpose::STANDARD;
    let (doc, _) = animated();
    let uri = doc["buffers"][0]["uri"].as_str().unwrap().to_string();
    let (head, data) = uri.split_once(',').unwrap();
    let bytes = engine.decode(data).unwrap();
    let animations = serde_json::to_vec(&doc["animations"]).unwrap();
    // xorshift64*
    let mut state = 0x5eed_a4e5_u64;
    let mut next = move || {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        state.wrapping_mul(0x2545_f491_4f6c_dd1d)
    };
    const JSONISH: &[u8] = b"0123456789-.e[]{},:\"";
    let (mut accepted, mut played) = (0, 0);
    for m in 0..600 {
        let mut d = doc.clone();
        if m % 2 == 0 {
            // A byte of the buffer: a bit flipped or a random byte.
            let mut b = bytes.clone();
            let k = next() as usize % b.len();
            b[k] = if m % 4 == 0 {
                b[k] ^ (1 << (next() % 8))
            } else {
                next() as u8
            };
            d["buffers"][0]["uri"] = json!(format!("{head},{}", engine.encode(&b)));
        } else {
            // A character of the animations' JSON.
            let mut a = animations.clone();
            let k = next() as usize % a.len();
            a[k] = JSONISH[next() as usize % JSONISH.len()];
            match serde_json::from_slice::<Value>(&a) {
                Ok(v) => d["animations"] = v,
                Err(_) => continue,
            }
        }
        let result = std::panic::catch_unwind(|| {
            let Ok(i) = parse(&d) else {
                return (false, false);
            };
            let Ok(l) = i.into_scene("anim.gltf", "anim", Some("Moving")) else {
                return (true, false);
            };
            if let Some(a) = &l.animation {
                for t in [0.0, 0.7, 1.0, 1.9, 5.0] {
                    let _ = a.scene_at(&l.scene, t).validate();
                }
                let _ = a.bounds(&l.scene);
            }
            (true, l.animation.is_some())
        });
        let (a, p) = result.unwrap_or_else(|_| panic!("mutation {m} panicked"));
        accepted += a as usize;
        played += p as usize;
    }
    println!("{accepted} of 600 mutated files accepted, {played} played");
    assert!(played > 100, "only {played} mutated files played");
}
