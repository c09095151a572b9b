//! # lightmesh-core
//!
//! The core of lightmesh, a renderer of scenes lit by point lights after
//! V. A. Debelov, L. F. Vasilyeva, I. E. Novikov, "Light meshes development:
//! approximation of ray tracing solution, GPU implementation", Graphicon 2005.
//! The formula numbers in this crate's docs are the paper's (restated in
//! `docs/PAPER.md`); `docs/FORMULAS.md` maps each to its function.
//!
//! This crate knows nothing of files, serde or GPUs: scenes arrive as
//! [`scene::Scene`] values and images leave as [`film::Film`]s.
//!
//! - [`integrator`]: Whitted's recursive ray tracer with three ways to light a
//!   shading point: RRTA's sharp shadows, formula (1); the light mesh method
//!   LMM, steps 1-6 and formula (2); and LMM1, LMM without step 3.
//! - [`lightmesh`]: the light mesh itself: a lazily filled, sparse grid of
//!   light points with per-light visibility masks, and regions of other density.
//! - [`accel`]: the two-level acceleration structure (per-object BVHs under a
//!   top-level BVH over instances) whose segment tests cost in proportion to
//!   segment length, the paper's criterion (*).
//! - [`bvh`]: the 8-wide SAH BVH used at both levels (AVX2 where the CPU has it).
//!
//! ```
//! use lightmesh_core::prelude::*;
//! use std::sync::Arc;
//!
//! // A white plane lit from 2 m above by a 10 W/sr light.
//! let plane = TriangleMesh::new(
//!     vec![Vec3::new(-5.0, 0.0, -5.0), Vec3::new(-5.0, 0.0, 5.0),
//!          Vec3::new(5.0, 0.0, 5.0), Vec3::new(5.0, 0.0, -5.0)],
//!     vec![[0, 1, 2], [0, 2, 3]],
//! );
//! let scene = Scene {
//!     name: "plane".into(),
//!     camera: Camera { position: Vec3::new(0.0, 1.0, 0.0), look_at: Vec3::ZERO,
//!                      up: Vec3::Z, hfov_deg: 10.0, width: 4, height: 4 },
//!     background: Vec3::ZERO,
//!     max_depth: 5,
//!     materials: vec![Material::diffuse("white", Vec3::ONE)],
//!     objects: vec![Object { name: "plane".into(), shape: Shape::Mesh(Arc::new(plane)),
//!                            material: 0, world_from_object: Affine3A::IDENTITY }],
//!     lights: vec![Light::point(Vec3::new(0.0, 2.0, 0.0), Vec3::ONE, 10.0)],
//!     soft_light_radius: None,
//!     light_mesh: Default::default(),
//! };
//! let accel = SceneAccel::build(&scene);
//! let out = render(&scene, &accel, &RenderSettings::default()).unwrap();
//! assert!((out.film.get(2, 2).x - 10.0 / (4.0 * std::f32::consts::PI)).abs() < 1e-3);
//! ```

#![warn(missing_docs)]

pub mod accel;
pub mod animation;
pub mod bvh;
pub mod camera;
pub mod error;
pub mod film;
pub mod geometry;
pub mod integrator;
pub mod lightmesh;
pub mod rng;
pub mod scene;
pub mod shape;
pub mod simd;

pub use glam;

/// The types most programs need.
pub mod prelude {
    pub use crate::accel::{Accelerator, BruteForce, Hit, SceneAccel};
    pub use crate::camera::Camera;
    pub use crate::film::Film;
    pub use crate::geometry::{Aabb, Ray};
    pub use crate::integrator::{
        LmmStats, Method, RayCounts, RenderOptions, RenderOutput, RenderSettings, render,
        render_with,
    };
    pub use crate::lightmesh::{LightMesh, LightMeshSettings, MeshRegion};
    pub use crate::scene::{Light, LightKind, Material, Object, Scene, Shape, Texture};
    pub use crate::shape::{Sphere, TriangleMesh};
    pub use glam::{Affine3A, Vec3};
}
