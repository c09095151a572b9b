//! `lightmesh view [SCENE]`: a window with the scene rendered live and a
//! side panel to edit it (docs/VIEW.md).
//!
//! - `app`: the winit application: events, the frame loop, the test hooks.
//! - `gfx`: wgpu presents what egui draws.
//! - `worker`: the CPU renderer on its own thread, progressive and
//!   cancellable.
//! - `panel`: the side panel (method, camera, lights, light mesh, time).
//! - `overlay`: the image with its light markers and statistics.

mod app;
mod final_render;
mod gfx;
mod overlay;
mod panel;
mod probe;
mod worker;

use std::path::PathBuf;

use clap::Args;
use lightmesh_core::prelude::*;

use crate::{CliError, input};

#[derive(Args)]
pub(crate) struct ViewArgs {
    /// A scene file (.toml, .json, .gltf/.glb, .obj) or the name of a built-in scene.
    #[arg(default_value = "base")]
    pub(crate) scene: String,
    /// Direct light at the start (switchable in the panel): rrta, lmm or lmm1.
    #[arg(long, default_value = "lmm1")]
    pub(crate) method: Method,
    /// Window size in pixels, WxH.
    #[arg(long, value_name = "WxH", default_value = "1280x800")]
    pub(crate) size: String,
    /// Render width in pixels (default: the image area of the window; with only --width,
    /// the height follows the window's image area's aspect).
    #[arg(long)]
    pub(crate) width: Option<u32>,
    /// Render height in pixels (default: the image area of the window).
    #[arg(long)]
    pub(crate) height: Option<u32>,
    /// Samples per pixel the render reaches while the view stays still (a square: 1, 4,
    /// 16, ...).
    #[arg(long, default_value_t = 16)]
    pub(crate) spp: u32,
    /// Who renders the image: gpu (the GPU renderer, `render --device gpu`: one sample per
    /// pixel), cpu (the CPU renderer, progressive), or
    /// auto: the GPU where the window's adapter is a real GPU, the CPU where it is a CPU
    /// device such as Mesa's lavapipe (there the CPU renderer is far faster).
    #[arg(long, default_value = "auto", value_parser = ["auto", "cpu", "gpu"])]
    pub(crate) device: String,
    /// The GPU renderer's masks (LMM1, LMM): depth-maps (the paper's cube maps, filled
    /// every frame) or rays (shadow segments, the CPU's masks bit for bit, kept from frame
    /// to frame: dragging one light retraces that light's bits alone).
    #[arg(long, default_value = "depth-maps", value_parser = ["depth-maps", "rays"])]
    pub(crate) gpu_masks: String,
    /// Worker threads of the renderer (default: all cores but one, left to the window).
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    /// Where Ctrl+S saves the edited scene, as native TOML (default: NAME-edited.toml
    /// beside the scene file, or in the current folder for a built-in; never the file
    /// opened).
    #[arg(long, value_name = "PATH")]
    pub(crate) output_scene: Option<PathBuf>,
    /// Where "Render final" (Ctrl+R) writes, .png or .exr (default: beside the saved scene,
    /// NAME-final.png).
    #[arg(long, value_name = "FILE")]
    pub(crate) final_output: Option<PathBuf>,
    /// Test hook: write the displayed render as PNG (atomically) once --after-frames frames
    /// have shown it at full resolution and --spp, then exit 0 (with --exit-after-save: at
    /// the save instead).
    #[arg(long, value_name = "FILE")]
    pub(crate) screenshot: Option<PathBuf>,
    /// With --screenshot: frames to show the finished image before writing it.
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub(crate) after_frames: u32,
    /// Test hook: exit 0 after the first save (Ctrl+S or the panel's Save), once the
    /// render in progress has finished.
    #[arg(long)]
    pub(crate) exit_after_save: bool,
    /// Test hook: print the light markers' window pixel positions on stdout whenever a
    /// render finishes ("markers GEN I:X,Y ...").
    #[arg(long)]
    pub(crate) print_markers: bool,
}

/// Window size from `WxH`.
fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("--size: {s:?} is not WxH (two pixel counts, like 1280x800)");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if !(64..=16_384).contains(&w) || !(64..=16_384).contains(&h) {
        return Err(format!("--size: {w}x{h}: each side must be in 64..=16384"));
    }
    Ok((w, h))
}

pub(crate) fn run(args: ViewArgs) -> Result<(), CliError> {
    let size = parse_size(&args.size).map_err(input)?;
    if matches!(args.method, Method::Reference { .. }) {
        return Err(input(
            "--method: the window renders rrta, lmm or lmm1 (reference is for `lightmesh render`)",
        ));
    }
    for (flag, v) in [("--width", args.width), ("--height", args.height)] {
        if let Some(v) = v
            && !(1..=app::MAX_RENDER_SIDE).contains(&v)
        {
            return Err(input(format!(
                "{flag} {v}: not in 1..={}",
                app::MAX_RENDER_SIDE
            )));
        }
    }
    if args.spp == 0 || args.spp > 1024 {
        return Err(input(format!("--spp {}: not in 1..=1024", args.spp)));
    }
    if args.after_frames == 0 {
        return Err(input(
            "--after-frames 0: at least one frame must show the image",
        ));
    }
    let doc =
        lightmesh_view::Document::open(&args.scene).map_err(|e| scene_error(&args.scene, e))?;
    let cwd = std::env::current_dir().map_err(|e| CliError::Other(e.into()))?;
    let save_path = args
        .output_scene
        .clone()
        .unwrap_or_else(|| lightmesh_view::save_path::default_save_path(doc.origin(), &cwd));
    lightmesh_view::save_path::check_save_path(&save_path, doc.origin()).map_err(|e| {
        let why = match e {
            lightmesh_view::ViewError::Invalid { message, .. } => message,
            other => other.to_string(),
        };
        input(format!("--output-scene {}: {why}", save_path.display()))
    })?;
    if let Some(f) = &args.final_output {
        crate::output::check_output_path(f).map_err(|e| input(format!("--final-output: {e}")))?;
    }
    if let Some(s) = &args.screenshot {
        match crate::output::check_output_path(s).map_err(input)? {
            crate::output::Format::Png => {}
            _ => {
                return Err(input(format!(
                    "--screenshot: {}: write a .png",
                    s.display()
                )));
            }
        }
    }
    // One core is left to the window, so that it stays responsive.
    let threads = args.threads.or_else(|| {
        std::thread::available_parallelism()
            .ok()
            .map(|n| n.get().saturating_sub(1).max(1))
    });
    let pool = crate::thread_pool(threads)?;
    app::run(args, doc, size, save_path, pool)
}

/// A view error about the scene `scene` as a CLI input error: a scene
/// file's own errors already name their file (and line); the others get the
/// scene's name in front.
pub(crate) fn scene_error(scene: &str, e: lightmesh_view::ViewError) -> CliError {
    match e {
        lightmesh_view::ViewError::Scene(e) => input(e.to_string()),
        e => input(format!("{scene}: {e}")),
    }
}

#[cfg(test)]
mod tests {
    use super::parse_size;

    #[test]
    fn window_sizes() {
        assert_eq!(parse_size("640x400"), Ok((640, 400)));
        assert_eq!(parse_size("640X400"), Ok((640, 400)));
        for bad in ["640", "x400", "640x", "0x400", "640x-4", "99999x400", "axb"] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
    }
}
