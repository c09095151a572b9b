//! The crate's integration tests, one binary (one link) for all: each
//! module below was a test file of its own. Run one module with
//! `cargo test -p lightmesh-core --test it MODULE::`.

mod common;

mod accel;
mod adaptive;
mod degenerate;
mod dynamic;
mod integrator;
mod lattice;
mod lightmesh;
mod lights;
mod properties;
mod reference;
mod render;
mod validate;
