//! glTF 2.0 (`.gltf` JSON or `.glb`) from arbitrary bytes: the importer must
//! return a scene part or an error, never panic, and never allocate from a
//! count it has not checked against the bytes it holds.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lightmesh_scene::ImportOptions;

fuzz_target!(|data: &[u8]| {
    // No folder: every external URI is refused, data URIs and the GLB
    // chunk are read.
    if let Ok(part) = lightmesh_scene::gltf::parse_gltf(data, "fuzz.glb", None, &ImportOptions::default()) {
        // Whatever it accepts is a scene the renderer can take.
        part.check("fuzz.glb").expect("accepted parts validate");
    }
});
