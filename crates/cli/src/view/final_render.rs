//! "Render final" (Ctrl+R): the view's scene through the view's camera,
//! rendered by the CPU renderer at the render size with the chosen method
//! and `--spp` samples on a thread of its own, and written as PNG or EXR
//! (atomically, as `lightmesh render` writes). The image is the one
//! `lightmesh render` gives for the saved scene with the same method and
//! samples.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use lightmesh_core::integrator::RenderOptions;
use lightmesh_core::prelude::*;

/// A final render in progress, or finished.
pub(super) struct FinalRender {
    pub path: PathBuf,
    rows: Arc<AtomicUsize>,
    height: u32,
    result: Arc<Mutex<Option<Result<(), String>>>>,
}

impl FinalRender {
    /// Starts rendering `scene` (its camera and size as they are) with
    /// `method` at `spp` into `path`; `wake` is called when it ends.
    pub(super) fn start(
        scene: Scene,
        method: Method,
        spp: u32,
        path: PathBuf,
        threads: Option<usize>,
        wake: impl Fn() + Send + 'static,
    ) -> Self {
        let rows = Arc::new(AtomicUsize::new(0));
        let result = Arc::new(Mutex::new(None));
        let (r, out, p) = (rows.clone(), result.clone(), path.clone());
        let height = scene.camera.height;
        std::thread::Builder::new()
            .name("lightmesh-final".into())
            .spawn(move || {
                let done = render(&scene, method, spp, &p, threads, &r);
                *out.lock().unwrap_or_else(|e| e.into_inner()) = Some(done);
                wake();
            })
            .expect("spawn the final render's thread");
        Self {
            path,
            rows,
            height,
            result,
        }
    }

    /// The share of rows rendered, 0 to 1.
    pub(super) fn progress(&self) -> f32 {
        self.rows.load(Ordering::Relaxed) as f32 / self.height.max(1) as f32
    }

    /// How it ended, once it has.
    pub(super) fn finished(&self) -> Option<Result<(), String>> {
        self.result
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }
}

fn render(
    scene: &Scene,
    method: Method,
    spp: u32,
    path: &Path,
    threads: Option<usize>,
    rows: &AtomicUsize,
) -> Result<(), String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| format!("threads: {e}"))?;
    pool.install(|| {
        scene.validate().map_err(|e| e.to_string())?;
        let accel = SceneAccel::build(scene);
        let mesh = method
            .uses_mesh()
            .then(|| LightMesh::for_scene(scene))
            .transpose()
            .map_err(|e| format!("light mesh: {e}"))?;
        let options = RenderOptions {
            progress: Some(rows),
            ..RenderOptions::with_mesh(mesh.as_ref())
        };
        let settings = RenderSettings::new(method, spp);
        let out = render_with(scene, &accel, &settings, options).map_err(|e| e.to_string())?;
        crate::output::write_image(&out.film, path).map_err(|e| format!("{e:#}"))
    })
}

/// Where "Render final" writes by default: beside the saved scene, its name
/// with `-final.png`.
pub(super) fn default_final_path(save_path: &Path) -> PathBuf {
    let stem = save_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "lightmesh".into());
    save_path.with_file_name(format!("{stem}-final.png"))
}
