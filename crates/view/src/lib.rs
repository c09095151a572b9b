//! # lightmesh-view
//!
//! The view logic of `lightmesh view [SCENE]`, plain Rust with no window, GPU
//! or egui: the window (winit + egui-wgpu) calls it and draws what it says.
//!
//! - [`camera`]: an orbit camera as Blender users expect (orbit, pan, zoom,
//!   fly, frame), to and from the renderer's [`Camera`](lightmesh_core::camera::Camera).
//! - [`pick`]: the renderer's primary rays, projection of points to pixels,
//!   picking a light's marker, dragging a point in the view plane.
//! - [`document`]: the edited scene as a native description, edits checked as
//!   the format checks them, saved atomically as TOML, rendered by parsing
//!   that TOML back, so that the view shows what `lightmesh render` of the
//!   saved file renders.
//! - [`probe`]: the light mesh at one pixel made visible: the light points
//!   steps 1-2 choose there and their mask bits for one light.
//! - [`progressive`]: the window's render schedule (coarse, full, more
//!   samples) and how coarse bands are upscaled.
//! - [`controls`]: mouse and keys to view actions (orbit, pan, select and
//!   drag a light, fly).
//! - [`save_path`]: where the edited scene is saved.
//! - [`keys`]: keyframes of the camera and lights recorded into the
//!   `[animation]` table, and the scene at a time for scrubbing.
//!
//! ```
//! use lightmesh_view::{Document, OrbitCamera};
//! let mut doc = Document::open("base")?;
//! let scene = doc.scene()?;
//! let mut view = OrbitCamera::from_camera(&scene.camera, scene.bounds().diagonal())?;
//! view.orbit(40.0, 0.0);
//! doc.set_camera(&view.to_camera())?;
//! doc.set_light_intensity(0, 200.0)?;
//! assert!(doc.set_light_intensity(0, f32::NAN).is_err());
//! assert_eq!(doc.scene()?.lights[0].intensity, 200.0);
//! # Ok::<(), lightmesh_view::ViewError>(())
//! ```

#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod camera;
pub mod controls;
mod describe;
pub mod document;
mod error;
pub mod keys;
mod merge;
pub mod pick;
pub mod probe;
pub mod progressive;
pub mod save_path;

pub use camera::OrbitCamera;
pub use document::{Document, LightFields};
pub use error::ViewError;
pub use pick::{drag_in_view_plane, pick_light, primary_ray, project};
