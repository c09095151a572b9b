//! Debian's assimp test models, valid and broken.

use super::*;

const ASSIMP: &str = "/usr/share/assimp/models/glTF2";

/// The assimp test models' folder, or `None` (with a message) where the
/// Debian package `assimp-testmodels` is not installed; CI installs it and
/// sets `LIGHTMESH_REQUIRE_ASSIMP=1`, which turns the skip into a failure.
fn assimp() -> Option<PathBuf> {
    let dir = PathBuf::from(ASSIMP);
    if dir.is_dir() {
        return Some(dir);
    }
    assert!(
        std::env::var_os("LIGHTMESH_REQUIRE_ASSIMP").is_none_or(|v| v == "0"),
        "LIGHTMESH_REQUIRE_ASSIMP is set but {ASSIMP} is missing (install assimp-testmodels)"
    );
    eprintln!("skipped: {ASSIMP} is missing (the Debian package assimp-testmodels)");
    None
}

#[test]
fn assimp_textured_boxes() {
    let Some(dir) = assimp() else { return };
    let mut texels = Vec::new();
    for (f, wrap) in [
        (
            "BoxTextured-glTF/BoxTextured.gltf",
            (Wrap::MirroredRepeat, Wrap::ClampToEdge),
        ),
        (
            "BoxTextured-glTF-Binary/BoxTextured.glb",
            (Wrap::Repeat, Wrap::Repeat),
        ),
        (
            "BoxTextured-glTF-Embedded/BoxTextured.gltf",
            (Wrap::Repeat, Wrap::Repeat),
        ),
    ] {
        let i = load(&dir.join(f));
        assert_eq!((i.objects.len(), triangles(&i)), (1, 12), "{f}");
        assert!(i.warnings.is_empty(), "{f}: {:?}", i.warnings);
        let Shape::Mesh(mesh) = &i.objects[0].shape else {
            unreachable!()
        };
        assert!(mesh.uvs.is_some() && mesh.normals.is_some(), "{f}");
        let t = i.materials[0].albedo_texture.clone().expect(f);
        assert_eq!(
            (t.width, t.height, t.filter),
            (211, 211, Filter::Linear),
            "{f}"
        );
        assert_eq!((t.wrap_u, t.wrap_v), wrap, "{f}");
        texels.push(t.texels.clone());
    }
    // The same image through a file, the BIN chunk and a data URI.
    assert!(texels.windows(2).all(|w| w[0] == w[1]));

    let i = load(&dir.join("BoxTexcoords-glTF/boxTexcoords.gltf"));
    assert_eq!(triangles(&i), 12);
    assert!(i.materials[0].albedo_texture.is_some());
    assert!(has_warning(&i, "TEXCOORD_1"), "{:?}", i.warnings);
    assert!(
        has_warning(&i, "metallic-roughness textures"),
        "{:?}",
        i.warnings
    );

    let i = load(&dir.join("BoxTextured-glTF-pbrSpecularGlossiness/BoxTextured.gltf"));
    assert!(
        has_warning(&i, "KHR_materials_pbrSpecularGlossiness"),
        "{:?}",
        i.warnings
    );
    // Zero normals load; the renderer falls back to face normals there.
    let i = load(&dir.join("BoxBadNormals-glTF-Binary/BoxBadNormals.glb"));
    assert_eq!(triangles(&i), 12);
}

#[test]
fn assimp_engine_keeps_its_instances() {
    let Some(dir) = assimp() else { return };
    let i = load(&dir.join("2CylinderEngine-glTF-Binary/2CylinderEngine.glb"));
    assert_eq!(i.objects.len(), 115);
    assert_eq!(triangles(&i), 121_496);
    assert_eq!(i.materials.len(), 34);
    assert_eq!(i.cameras.len(), 1);
    let meshes: std::collections::HashSet<*const _> = i
        .objects
        .iter()
        .map(|o| match &o.shape {
            Shape::Mesh(m) => std::sync::Arc::as_ptr(m),
            Shape::Sphere(_) => unreachable!(),
        })
        .collect();
    assert!(meshes.len() < 80, "{} meshes for 115 objects", meshes.len());
    let scene = i.into_scene("engine", "engine", None).unwrap().scene;
    scene.validate().unwrap();
}

#[test]
fn assimp_cameras_skins_and_transforms() {
    let Some(dir) = assimp() else { return };
    let i = load(&dir.join("cameras/Cameras.gltf"));
    assert_eq!(i.cameras.len(), 1);
    let c = &i.cameras[0];
    assert_eq!(c.name, "camera 0");
    assert_eq!((c.camera.width, c.camera.height), (960, 960));
    assert!((c.camera.hfov_deg - 0.7f32.to_degrees()).abs() < 1e-3);
    assert!((c.camera.position - Vec3::new(0.5, 0.5, 3.0)).length() < 1e-6);
    assert!(
        has_warning(&i, "orthographic cameras: 1 skipped"),
        "{:?}",
        i.warnings
    );

    let i = load(&dir.join("simple_skin/simple_skin.gltf"));
    assert_eq!(triangles(&i), 8);
    assert!(has_warning(&i, "skins: 1 ignored"), "{:?}", i.warnings);
    // Its animation turns a joint: played, but with no visible effect.
    assert!(has_warning(&i, "animated skin joints"), "{:?}", i.warnings);

    let i = load(&dir.join("glTF-Sample-Models/AnimatedMorphCube-glTF/AnimatedMorphCube.gltf"));
    assert_eq!(triangles(&i), 12);
    assert!(has_warning(&i, "morph targets"), "{:?}", i.warnings);

    let i = load(&dir.join("textureTransform/TextureTransformTest.gltf"));
    assert_eq!(i.objects.len(), 12);
    assert!(has_warning(&i, "KHR_texture_transform"), "{:?}", i.warnings);
    let t = i.materials[0].albedo_texture.clone().unwrap();
    assert_eq!((t.wrap_u, t.wrap_v), (Wrap::ClampToEdge, Wrap::ClampToEdge));

    let i = load(&dir.join("ClearCoat-glTF/ClearCoatTest.gltf"));
    assert!(
        has_warning(&i, "KHR_materials_clearcoat"),
        "{:?}",
        i.warnings
    );
    assert!(has_warning(&i, "normal textures"), "{:?}", i.warnings);

    // A texture on TEXCOORD_1 only, beside textured meshes (assimp issue 3269).
    let i = load(&dir.join("issue_3269/texcoord_crash.gltf"));
    assert_eq!(i.objects.len(), 5);
    assert!(has_warning(&i, "TEXCOORD_1"), "{:?}", i.warnings);

    // A KHR_texture_transform that is not an object: the extension is
    // ignored, so its schema error is too.
    let i = load(&dir.join("wrongTypes/badExtension.gltf"));
    assert!(has_warning(&i, "KHR_texture_transform"), "{:?}", i.warnings);
}

/// glTF-Asset-Generator's primitive modes: the triangle modes (lists,
/// strips, fans, with and without indices of each size) all give the same
/// square of two triangles facing the same way; points and lines give
/// nothing, with a warning.
#[test]
fn assimp_primitive_modes() {
    let Some(dir) = assimp() else { return };
    let dir = dir.join("glTF-Asset-Generator/Mesh_PrimitiveMode");
    let mut reference: Option<(f32, Vec3)> = None;
    for k in 0..16 {
        let i = load(&dir.join(format!("Mesh_PrimitiveMode_{k:02}.gltf")));
        if matches!(k, 0..=3 | 7..=10) {
            assert!(i.objects.is_empty(), "{k}");
            assert!(
                has_warning(&i, "points and lines: 1 primitives skipped"),
                "{k}: {:?}",
                i.warnings
            );
            continue;
        }
        assert_eq!(triangles(&i), 2, "{k}");
        let o = &i.objects[0];
        let Shape::Mesh(m) = &o.shape else {
            unreachable!()
        };
        let mut area = 0.0;
        let mut normal = Vec3::ZERO;
        for t in 0..2 {
            let [a, b, c] = m
                .triangle(t)
                .map(|p| o.world_from_object.transform_point3(p));
            let n = (b - a).cross(c - a);
            area += n.length() / 2.0;
            normal += n.normalize();
        }
        let got = (area, normal.normalize());
        let (a, n) = *reference.get_or_insert(got);
        assert!(
            (got.0 - a).abs() < 1e-5 && got.1.dot(n) > 0.9999,
            "{k}: {got:?} vs {a} {n}"
        );
    }
}

#[test]
fn assimp_incomplete_arrays_are_drawn_as_far_as_they_go() {
    let Some(dir) = assimp() else { return };
    // Unused buffer views beyond the buffer are not read; triangle lists of
    // 35 vertices or indices lose their incomplete last triangle; lines are
    // skipped.
    let i = load(&dir.join("IncorrectVertexArrays/Cube.gltf"));
    let counts: Vec<usize> = i
        .objects
        .iter()
        .map(|o| match &o.shape {
            Shape::Mesh(m) => m.indices.len(),
            Shape::Sphere(_) => 0,
        })
        .collect();
    assert_eq!(counts, [12, 11, 12, 11]);
    assert!(has_warning(&i, "not a multiple of 3"), "{:?}", i.warnings);
    assert!(
        has_warning(&i, "points and lines: 4 primitives skipped"),
        "{:?}",
        i.warnings
    );
}

#[test]
fn assimp_broken_files_are_refused() {
    let Some(dir) = assimp() else { return };
    let cases: [(&str, &[&str]); 14] = [
        (
            "IndexOutOfRange/IndexOutOfRange.gltf",
            &[
                "meshes[0].primitives[0]",
                "= 255 is not below the vertex count 24",
            ],
        ),
        (
            "IndexOutOfRange/AllIndicesOutOfRange.gltf",
            &["meshes[0].primitives[0]", "not below the vertex count 24"],
        ),
        (
            "MissingBin/BoxTextured.gltf",
            &["buffers[0]", "BoxTextured0.bin: file not found"],
        ),
        ("RecursiveNodes/RecursiveNodes.gltf", &["nodes[0]", "cycle"]),
        (
            "SchemaFailures/sceneWrongType.gltf",
            &["sceneWrongType.gltf:6:", "invalid type: string \"hello\""],
        ),
        (
            "BoxWithInfinites-glTF-Binary/BoxWithInfinites.glb",
            &["meshes[0].primitives[0]: POSITION[0] is not finite"],
        ),
        (
            "draco/2CylinderEngine.gltf",
            &["extensionsRequired[0]", "KHR_draco_mesh_compression"],
        ),
        (
            "BoxTextured-glTF-techniqueWebGL/BoxTextured.gltf",
            &["extensionsRequired[0]", "KHR_technique_webgl"],
        ),
        (
            "TestNoRootNode/NoScene.gltf",
            &["scene: scenes[0] does not exist"],
        ),
        (
            "wrongTypes/badArray.gltf",
            &["badArray.gltf:44:", "expected an array"],
        ),
        (
            "wrongTypes/badNumber.gltf",
            &["badNumber.gltf:132:", "expected f32"],
        ),
        (
            "wrongTypes/badObject.gltf",
            &["badObject.gltf:125:", "not an object"],
        ),
        (
            "wrongTypes/badString.gltf",
            &["badString.gltf:12:", "expected a string"],
        ),
        ("wrongTypes/badUint.gltf", &["badUint.gltf:128:", "-1"]),
    ];
    for (f, parts) in cases {
        check(&load_err(&dir.join(f)), parts);
    }
    // `scenes: [{}]` is valid glTF (a scene's nodes are optional) but the
    // gltf crate's schema requires them: a parse error, not a panic.
    let e = load_err(&dir.join("TestNoRootNode/SceneWithoutNodes.gltf"));
    check(&e, &["missing field `nodes`"]);
}
