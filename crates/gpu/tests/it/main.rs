//! The crate's integration tests, one binary (one link) for all: each
//! module below was a test file of its own. Run one module with
//! `cargo test -p lightmesh-gpu --test it MODULE::`.

mod common;

mod carry;
mod frames;
mod images;
mod masks;
mod rays;
mod shaders;
mod trace;
