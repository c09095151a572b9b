//! Where the reference data is: the repository's `assets/reference/`
//! (`scenes/*.json`, `models/`), or the folder `$LIGHTMESH_REFERENCE` names.
//! Shared by the tests of `lightmesh-scene` and of the CLI (the CLI's include
//! this file by path).

use std::path::PathBuf;

/// The reference folder. Panics, rather than skipping, when it is not there:
/// these tests must not pass without their reference data.
pub fn reference_dir() -> PathBuf {
    let dir = std::env::var_os("LIGHTMESH_REFERENCE")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../assets/reference"
            ))
        });
    assert!(
        dir.join("scenes/base.json").is_file() && dir.join("models/bunny.obj").is_file(),
        "the reference data is missing: {} has no scenes/base.json or models/bunny.obj \
         (LIGHTMESH_REFERENCE names a folder of the layout of assets/reference/)",
        dir.display()
    );
    dir
}

/// A reference scene file, `scenes/NAME`.
pub fn reference_scene(name: &str) -> PathBuf {
    reference_dir().join("scenes").join(name)
}

/// A model made by another tool, `models/NAME`.
pub fn reference_model(name: &str) -> PathBuf {
    reference_dir().join("models").join(name)
}
