//! Texture images (PNG, JPEG) from arbitrary bytes, as every importer
//! decodes them: texels within the limits or an error, never a panic and
//! never an allocation the header alone sets.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok((w, h, texels)) = lightmesh_scene::texture::decode_srgb(data) {
        assert_eq!(texels.len() as u64, w as u64 * h as u64);
        assert!(texels.len() as u64 <= lightmesh_scene::texture::MAX_TEXELS);
    }
});
