//! The native TOML scene format from arbitrary text: a validated scene or an
//! error, never a panic (imports are refused without a folder).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(scene) = lightmesh_scene::parse_toml(text, "fuzz.toml") {
            scene.validate().expect("accepted scenes validate");
        }
    }
});
