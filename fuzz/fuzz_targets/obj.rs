//! Wavefront OBJ from arbitrary bytes: a scene part or an error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lightmesh_scene::ImportOptions;

fuzz_target!(|data: &[u8]| {
    if let Ok(part) = lightmesh_scene::obj::parse_obj(data, "fuzz.obj", None, &ImportOptions::default()) {
        part.check("fuzz.obj").expect("accepted parts validate");
    }
});
