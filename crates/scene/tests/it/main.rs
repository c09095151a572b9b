//! The crate's integration tests, one binary (one link) for all: each
//! module below was a test file of its own. Run one module with
//! `cargo test -p lightmesh-scene --test it MODULE::`.

mod common;

mod animation;
mod bad_input;
mod gltf;
mod gltf_animation;
mod native;
mod obj;
mod out_of_spec;
mod reference;
mod street;
