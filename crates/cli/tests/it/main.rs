//! The crate's integration tests, one binary (one link) for all: each
//! module below was a test file of its own. Run one module with
//! `cargo test -p lightmesh --test it MODULE::`.

mod common;

mod animate;
mod bounded;
mod cli;
mod experiment;
mod flags;
mod golden;
mod hostile;
mod import;
mod output;
mod readme;
mod view;
