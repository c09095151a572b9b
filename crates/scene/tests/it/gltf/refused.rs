//! Bad input made from the Blender export: refused with the file and the place.

use super::*;

#[test]
fn truncated_and_foreign_glb_is_refused() {
    let bytes = std::fs::read(base_glb()).unwrap();
    let parse = |b: &[u8]| parse_gltf(b, "bad.glb", None, &ImportOptions::default()).unwrap_err();
    let e = parse(&bytes[..bytes.len() - 1000]);
    assert!(matches!(e, SceneError::Parse { .. }));
    check(&e, &["bad.glb", "truncated GLB", "496384"]);
    check(&parse(&bytes[..7]), &["truncated GLB", "12-byte header"]);
    let mut wrong = bytes.clone();
    wrong[..4].copy_from_slice(b"glTX");
    check(&parse(&wrong), &["bad.glb", "not glTF"]);
    // A header that agrees with the truncation: the JSON chunk is cut.
    let mut cut = bytes[..1000].to_vec();
    cut[8..12].copy_from_slice(&1000u32.to_le_bytes());
    check(&parse(&cut), &["malformed GLB", "JSON chunk"]);
    // A BIN chunk shorter than the buffer's byteLength.
    let (json, bin) = glb_parts(&bytes);
    let short = make_glb(&json, &bin[..bin.len() / 2]);
    check(
        &parse(&short),
        &["buffers[0]", "BIN chunk", "fewer than its byteLength"],
    );
}

#[test]
fn accessors_outside_their_data_are_refused() {
    let dir = TempDir::new("accessors");
    // Elements beyond the end of the view.
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["accessors"][0]["byteOffset"] = json!(40)
    }));
    check(
        &e,
        &[
            "scene.gltf",
            "meshes[0].primitives[0]",
            "POSITION (accessors[0])",
            "do not fit",
            "bufferViews[0]",
        ],
    );
    // A view beyond the end of the buffer.
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["bufferViews"][1]["byteOffset"] = json!(10_000_000)
    }));
    check(
        &e,
        &[
            "NORMAL (accessors[1])",
            "bufferViews[1]",
            "goes beyond",
            "buffers[0]",
        ],
    );
    // A huge declared count allocates nothing: over the limit, and under
    // it but beyond the data.
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["accessors"][0]["count"] = json!(4_000_000_000u64)
    }));
    check(&e, &["accessors[0]", "count 4000000000 exceeds the limit"]);
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["accessors"][2]["count"] = json!(200_000_000u64)
    }));
    check(
        &e,
        &["indices (accessors[2])", "200000000 elements", "do not fit"],
    );
    // The wrong type.
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["accessors"][0]["type"] = json!("VEC2")
    }));
    check(
        &e,
        &[
            "POSITION (accessors[0])",
            "is VEC2 of floats, expected VEC3 of floats",
        ],
    );
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["accessors"][2]["componentType"] = json!(5126)
    }));
    check(
        &e,
        &["indices (accessors[2])", "expected SCALAR of unsigned"],
    );
    // A dangling index.
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = json!(99)
    }));
    check(
        &e,
        &["meshes[0].primitives[0]", "accessors[99] does not exist"],
    );
}

#[test]
fn bad_vertex_data_is_refused() {
    let dir = TempDir::new("vertices");
    let e = load_err(&base_as_gltf(&dir, |json, bin| {
        let k = element_offset(json, 2, 0, 2);
        bin[k..k + 2].copy_from_slice(&60000u16.to_le_bytes());
    }));
    check(
        &e,
        &[
            "meshes[0].primitives[0]",
            "indices (accessors[2])",
            "60000",
            "not below the vertex count 4",
        ],
    );
    let e = load_err(&base_as_gltf(&dir, |json, bin| {
        let k = element_offset(json, 0, 0, 12);
        bin[k..k + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    }));
    check(&e, &["meshes[0].primitives[0]: POSITION[0] is not finite"]);
}

#[test]
fn missing_and_outside_files_are_refused() {
    let dir = TempDir::new("uris");
    let path = base_as_gltf(&dir, |_, _| {});
    std::fs::remove_file(dir.0.join("scene.bin")).unwrap();
    check(
        &load_err(&path),
        &["scene.gltf", "buffers[0]", "scene.bin", "file not found"],
    );

    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["images"] = json!([{"uri": "missing.png"}]);
        json["textures"] = json!([{"source": 0}]);
        json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
    }));
    check(&e, &["images[0]", "missing.png", "file not found"]);
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["images"] = json!([{"uri": "scene.bin"}]);
        json["textures"] = json!([{"source": 0}]);
        json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
    }));
    check(&e, &["images[0]", "neither PNG nor JPEG"]);

    for (uri, part) in [
        ("../outside.bin", "leaves the scene's folder"),
        (
            "/etc/hostname",
            "not a relative path inside the scene's folder",
        ),
        (
            "http://example.com/scene.bin",
            "not a relative path inside the scene's folder",
        ),
        (
            "file:///etc/hostname",
            "not a relative path inside the scene's folder",
        ),
    ] {
        let e = load_err(&base_as_gltf(&dir, |json, _| {
            json["buffers"][0]["uri"] = json!(uri)
        }));
        check(&e, &["buffers[0]", part]);
    }
    // Without a folder, no external file at all.
    let (mut json, _) = glb_parts(&std::fs::read(base_glb()).unwrap());
    json["buffers"][0]["uri"] = json!("scene.bin");
    let text = serde_json::to_vec(&json).unwrap();
    let e = parse_gltf(&text, "fuzz.gltf", None, &ImportOptions::default()).unwrap_err();
    check(&e, &["buffers[0]", "\"scene.bin\" refused"]);
}

#[test]
fn bad_structure_is_refused() {
    let dir = TempDir::new("structure");
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["extensionsRequired"] = json!(["KHR_lights_punctual", "KHR_draco_mesh_compression"])
    }));
    check(
        &e,
        &[
            "extensionsRequired[1]",
            "requires KHR_draco_mesh_compression",
        ],
    );
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["nodes"][1]["children"] = json!([1])
    }));
    check(&e, &["nodes[1]", "cycle"]);
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["nodes"][1]["children"] = json!([2])
    }));
    check(&e, &["nodes[2]", "reached twice"]);
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["nodes"][1]["children"] = json!([70])
    }));
    check(&e, &["nodes[1].children[0]", "nodes[70] does not exist"]);
    let e = load_err(&base_as_gltf(&dir, |json, _| json["scene"] = json!(3)));
    check(&e, &["scene", "scenes[3] does not exist"]);
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["asset"]["version"] = json!("1.0")
    }));
    check(&e, &["asset.version", "not supported"]);
    let e = load_err(&base_as_gltf(&dir, |json, _| {
        json["materials"][0]["pbrMetallicRoughness"]["roughnessFactor"] = json!(1e300)
    }));
    check(
        &e,
        &[
            "materials[0].pbrMetallicRoughness.roughnessFactor",
            "not finite",
        ],
    );
    // Malformed JSON names the line and column.
    let path = base_as_gltf(&dir, |_, _| {});
    let mut text = std::fs::read_to_string(&path).unwrap();
    text.insert(text.find("\"nodes\"").unwrap(), '@');
    std::fs::write(&path, text).unwrap();
    let e = load_err(&path);
    assert!(
        matches!(
            e,
            SceneError::Parse {
                location: Some(_),
                ..
            }
        ),
        "{e}"
    );
}
