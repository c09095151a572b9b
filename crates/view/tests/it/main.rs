//! The crate's integration tests, one binary (one link) for all: each
//! module below was a test file of its own. Run one module with
//! `cargo test -p lightmesh-view --test it MODULE::`.

mod camera;
mod document;
mod keys;
mod pick;
mod probe;
