//! The window of `lightmesh view`: winit's event loop, egui's frame, the
//! edited model and the render jobs it sends the worker; the test hooks
//! (`--screenshot`, `--exit-after-save`, `--print-markers`).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use lightmesh_core::prelude::*;
use lightmesh_scene::NamedCamera;
use lightmesh_view::{Document, OrbitCamera, ViewError};
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop, EventLoopProxy};
use winit::window::{Window, WindowId};

use super::ViewArgs;
use super::final_render::{FinalRender, default_final_path};
use super::gfx::Gfx;
use super::worker::{Job, Shown, Worker};
use crate::{CliError, input};

/// The largest render side: egui's textures (and WebGPU's default
/// limits) go to 8192.
pub(super) const MAX_RENDER_SIDE: u32 = 8192;

/// The worker's call: a new image is there.
#[derive(Debug)]
pub(super) struct Wake;

/// A message under the panel: what the last action did.
pub(super) struct Status {
    pub text: String,
    pub error: bool,
}

/// What the panel and the image edit: the document and the view of it.
pub(super) struct Model {
    pub doc: Document,
    /// The scene at `time`, parsed from the document (its camera unused:
    /// the view's is rendered).
    pub scene: Arc<Scene>,
    pub cameras: Vec<NamedCamera>,
    pub view: OrbitCamera,
    pub method: Method,
    pub selected: Option<usize>,
    /// Seconds, on the time slider; `None` until it is moved: the scene at
    /// rest, as `lightmesh render` renders it without `--frame`.
    pub time: Option<f32>,
    pub status: Option<Status>,
    pub save_path: PathBuf,
    /// Set by an edit: the scene must be parsed again and rendered.
    pub reload: bool,
    /// Set by a view change: render again.
    pub rerender: bool,
    /// Set by the time slider: objects may have moved.
    pub geometry_changed: bool,
    /// Ctrl+S or the Save button.
    pub save_requested: bool,
    /// The panel's "Light points under the cursor" (`probe.rs`).
    pub probe: bool,
    /// The panel's "Candidates per pixel" heat map (`probe.rs`).
    pub heat: bool,
    /// The panel's "Regions": the light mesh's boxes drawn (`probe.rs`).
    pub regions: bool,
    /// Ctrl+R or the panel's "Render final".
    pub render_final_requested: bool,
    /// The panel's Play: the time advances with the clock, looping.
    pub playing: bool,
    /// The final render in progress: where it writes and its share done.
    pub final_progress: Option<(PathBuf, f32)>,
    /// Bumped (by the window, with the worker's jobs) whenever objects may
    /// have moved: the probe's acceleration structure is made again then.
    pub geometry: u64,
    /// Whether the GPU renderer draws the image: its mesh is the paper's,
    /// which the probe then shows.
    pub on_gpu: bool,
}

impl Model {
    /// The time slider's end: the last keyframe's time, at least 5 s.
    pub(super) fn animation_end(&self) -> f32 {
        self.doc.times().last().copied().unwrap_or(0.0).max(5.0) as f32
    }

    /// Moves the time slider to `t` seconds: the scene at that time, looked
    /// at through its camera there.
    pub(super) fn set_time(&mut self, t: f32) {
        self.time = Some(t);
        self.geometry_changed = true;
        // One parse: the scene at `t` is the model's, and its camera the view's.
        match self.doc.scene_at(t) {
            Ok(s) => {
                self.scene = Arc::new(s);
                let camera = self.scene.camera.clone();
                self.look_through(&camera);
                self.rerender = true;
            }
            Err(e) => self.fail(format!("the edited scene: {e}")),
        }
    }

    /// Applies `edit` to the document; a refusal goes to the status line
    /// (nothing typed into a field can do more).
    pub(super) fn edit(
        &mut self,
        what: &str,
        edit: impl FnOnce(&mut Document) -> Result<(), ViewError>,
    ) {
        match edit(&mut self.doc) {
            Ok(()) => {
                self.reload = true;
                self.status = None;
            }
            Err(e) => self.fail(format!("{what}: {e}")),
        }
    }

    pub(super) fn fail(&mut self, text: String) {
        self.status = Some(Status { text, error: true });
    }

    pub(super) fn say(&mut self, text: String) {
        self.status = Some(Status { text, error: false });
    }

    /// Parses the document again (at the slider's time).
    fn reparse(&mut self) {
        let scene = match self.time {
            Some(t) => self.doc.scene_at(t),
            None => self.doc.scene(),
        };
        match scene {
            Ok(s) => self.scene = Arc::new(s),
            Err(e) => self.fail(format!("the edited scene: {e}")),
        }
    }

    /// Looks through `camera` (a scene camera), keeping the render size.
    pub(super) fn look_through(&mut self, camera: &Camera) {
        let size = self.scene.bounds().diagonal();
        match OrbitCamera::from_camera(camera, size) {
            Ok(mut v) => {
                let c = self.view.to_camera();
                if v.set_viewport(c.width, c.height).is_ok() {
                    self.view = v;
                    self.rerender = true;
                }
            }
            Err(e) => self.fail(format!("camera: {e}")),
        }
    }

    /// Frames the whole scene (Home).
    pub(super) fn frame_all(&mut self) {
        match self.view.frame_all(self.scene.bounds()) {
            Ok(()) => self.rerender = true,
            Err(e) => self.fail(format!("frame all: {e}")),
        }
    }
}

/// The window and egui, once the event loop has made them.
struct Ui {
    gfx: Gfx,
    egui: egui_winit::State,
    texture: Option<egui::TextureHandle>,
}

struct App {
    args: ViewArgs,
    window_size: (u32, u32),
    model: Model,
    worker: Worker,
    ui: Option<Ui>,
    /// The render size: fixed by --width/--height, else the image area's.
    render_size: (u32, u32),
    generation: u64,
    geometry: u64,
    /// The image shown and the worker publication it came from.
    shown: Option<Shown>,
    seen: u64,
    /// Frames painted since the finished image of the current generation
    /// came.
    final_frames: u32,
    printed_markers: u64,
    overlay: super::overlay::Overlay,
    last_frame: Instant,
    frame_ms: f32,
    /// "Render final": the render in progress, and the window's waker.
    final_render: Option<FinalRender>,
    proxy: EventLoopProxy<Wake>,
    /// When Play last moved the time.
    played_at: Instant,
    /// What ended the loop: `Err` for a failure (exit code 2).
    exit: Result<(), String>,
}

pub(super) fn run(
    args: ViewArgs,
    doc: Document,
    window_size: (u32, u32),
    save_path: PathBuf,
    pool: rayon::ThreadPool,
) -> Result<(), CliError> {
    let loaded = doc
        .loaded()
        .map_err(|e| super::scene_error(&args.scene, e))?;
    for w in &loaded.warnings {
        eprintln!("warning: {w}");
    }
    let scene = doc
        .scene()
        .map_err(|e| super::scene_error(&args.scene, e))?;
    let view = OrbitCamera::from_camera(&scene.camera, scene.bounds().diagonal())
        .map_err(|e| super::scene_error(&args.scene, e))?;
    let event_loop = EventLoop::<Wake>::with_user_event().build().map_err(|e| {
        let why = if std::env::var_os("DISPLAY").is_none() {
            "DISPLAY is not set".to_string()
        } else {
            e.to_string()
        };
        input(format!(
            "no display for the window ({why}): lightmesh view needs an X11 display (run it under xvfb-run where there is none)"
        ))
    })?;
    let proxy = event_loop.create_proxy();
    let final_proxy = event_loop.create_proxy();
    let worker = Worker::start(pool, move || {
        let _ = proxy.send_event(Wake);
    });
    let method = args.method;
    let mut app = App {
        window_size,
        render_size: (0, 0),
        args,
        model: Model {
            doc,
            scene: Arc::new(scene),
            cameras: loaded.cameras,
            view,
            method,
            selected: None,
            time: None,
            status: None,
            save_path,
            reload: false,
            rerender: false,
            geometry_changed: false,
            save_requested: false,
            probe: false,
            heat: false,
            regions: false,
            render_final_requested: false,
            playing: false,
            final_progress: None,
            geometry: 0,
            on_gpu: false,
        },
        worker,
        ui: None,
        generation: 0,
        geometry: 0,
        shown: None,
        seen: 0,
        final_frames: 0,
        printed_markers: 0,
        overlay: Default::default(),
        last_frame: Instant::now(),
        frame_ms: 0.0,
        exit: Ok(()),
        final_render: None,
        proxy: final_proxy,
        played_at: Instant::now(),
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| input(format!("the window's event loop failed: {e}")))?;
    app.exit.map_err(input)
}

impl App {
    /// Sends the worker a job for the model as it is.
    fn submit(&mut self) {
        let m = &mut self.model;
        if m.geometry_changed {
            self.geometry += 1;
            m.geometry_changed = false;
        }
        m.geometry = self.geometry;
        let on_gpu = self.renders_on_gpu();
        self.model.on_gpu = on_gpu;
        let m = &mut self.model;
        if m.reload {
            m.reparse();
            m.reload = false;
        }
        m.rerender = false;
        self.generation += 1;
        self.final_frames = 0;
        let (w, h) = self.render_size;
        if let Err(e) = m.view.set_viewport(w, h) {
            m.fail(format!("render size: {e}"));
            return;
        }
        let mut scene = (*m.scene).clone();
        scene.camera = m.view.to_camera();
        self.worker.submit(Job {
            generation: self.generation,
            scene: Arc::new(scene),
            geometry: self.geometry,
            method: m.method,
            width: w,
            height: h,
            spp: self.args.spp,
            // While a light is dragged or the animation plays, the coarse
            // stages only: the next frame comes before a full one would.
            coarse_only: self.overlay.controls.dragging_light().is_some() || m.playing,
            gpu: self.renders_on_gpu(),
            gpu_fallback: self.args.device == "auto",
            gpu_masks: if self.args.gpu_masks == "rays" {
                lightmesh_gpu::Masks::Rays
            } else {
                lightmesh_gpu::Masks::DepthMaps
            },
        });
    }

    /// Whether the GPU renderer draws the image: `--device gpu`, or `auto`
    /// where the window's adapter is a real GPU (on a CPU device such as
    /// lavapipe the CPU renderer is far faster).
    fn renders_on_gpu(&self) -> bool {
        match self.args.device.as_str() {
            "gpu" => true,
            "cpu" => false,
            _ => self.ui.as_ref().is_some_and(|u| !u.gfx.adapter_is_cpu()),
        }
    }

    /// The render size for an image area of `area` pixels.
    fn render_size_for(&self, area: (u32, u32)) -> (u32, u32) {
        let (aw, ah) = (area.0.max(1) as f64, area.1.max(1) as f64);
        let (w, h) = match (self.args.width, self.args.height) {
            (Some(w), Some(h)) => (w, h),
            (Some(w), None) => (w, ((w as f64 * ah / aw).round() as u32).max(1)),
            (None, Some(h)) => (((h as f64 * aw / ah).round() as u32).max(1), h),
            (None, None) => (aw as u32, ah as u32),
        };
        (w.clamp(1, MAX_RENDER_SIDE), h.clamp(1, MAX_RENDER_SIDE))
    }

    /// Whether the finished image of the current view is on screen.
    fn showing_final(&self) -> bool {
        self.shown
            .as_ref()
            .is_some_and(|s| s.done && s.generation == self.generation)
            && self.overlay.controls.gesture() == &lightmesh_view::controls::Gesture::Idle
    }

    /// Writes the image shown to --screenshot, atomically.
    fn write_screenshot(&self) -> Result<(), String> {
        let (Some(path), Some(s)) = (&self.args.screenshot, &self.shown) else {
            return Ok(());
        };
        let rgb: Vec<u8> = s
            .rgba
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect();
        crate::output::write_png(path, s.width, s.height, rgb)
            .map_err(|e| format!("--screenshot: {e:#}"))?;
        eprintln!("wrote {}", path.display());
        Ok(())
    }

    /// Saves the document (the view's camera as its `[camera]`).
    fn save(&mut self) -> bool {
        let m = &mut self.model;
        let camera = m.view.to_camera();
        let path = m.save_path.clone();
        let r = m.doc.set_camera(&camera).and_then(|()| m.doc.save(&path));
        match r {
            Ok(()) => {
                m.say(format!("saved {}", path.display()));
                eprintln!("saved {}", path.display());
                true
            }
            Err(e) => {
                m.fail(format!("save: {e}"));
                false
            }
        }
    }

    /// "Render final": starts it when asked (one at a time), reports its
    /// end in the status line.
    fn render_final(&mut self) {
        if let Some(f) = &self.final_render {
            match f.finished() {
                None => {
                    self.model.final_progress = Some((f.path.clone(), f.progress()));
                    if std::mem::take(&mut self.model.render_final_requested) {
                        self.model
                            .say(format!("already rendering {}", f.path.display()));
                    }
                    return;
                }
                Some(Ok(())) => {
                    self.model.say(format!("rendered {}", f.path.display()));
                    eprintln!("rendered {}", f.path.display());
                }
                Some(Err(e)) => self.model.fail(format!("render final: {e}")),
            }
            self.final_render = None;
            self.model.final_progress = None;
        }
        if !std::mem::take(&mut self.model.render_final_requested) {
            return;
        }
        let m = &self.model;
        let mut scene = Scene::clone(&m.scene);
        scene.camera = m.view.to_camera();
        let path = self
            .args
            .final_output
            .clone()
            .unwrap_or_else(|| default_final_path(&m.save_path));
        let proxy = self.proxy.clone();
        let f = FinalRender::start(
            scene,
            m.method,
            self.args.spp,
            path.clone(),
            self.args.threads.or_else(|| {
                std::thread::available_parallelism()
                    .ok()
                    .map(|n| n.get().saturating_sub(1).max(1))
            }),
            move || {
                let _ = proxy.send_event(Wake);
            },
        );
        self.model.final_progress = Some((path, 0.0));
        self.final_render = Some(f);
    }

    /// One frame: take the latest image, run egui, paint, then the hooks.
    fn frame(&mut self, event_loop: &ActiveEventLoop) {
        let now = Instant::now();
        self.frame_ms = (now - self.last_frame).as_secs_f32() * 1000.0;
        self.last_frame = now;
        // Play: the next time step once the current one has shown its first
        // stage whole (a step per window frame would cancel every render
        // before its first stage ends). Real time, looping; a slow step
        // advances at most 0.25 s.
        let step_shown = self
            .shown
            .as_ref()
            .is_some_and(|s| s.generation == self.generation && s.stage_done);
        if self.model.playing && step_shown && !self.model.reload {
            let dt = (now - self.played_at).as_secs_f32().min(0.25);
            self.played_at = now;
            let end = self.model.animation_end();
            let t = (self.model.time.unwrap_or(0.0) + dt) % end;
            self.model.set_time(t);
        } else if !self.model.playing {
            self.played_at = now;
        }
        if self.worker.published() != self.seen {
            self.seen = self.worker.published();
            if let Some(s) = self.worker.latest() {
                if let Some(e) = &s.error {
                    self.model.fail(format!("render: {e}"));
                }
                if let Some(ui) = &mut self.ui {
                    let img = egui::ColorImage::from_rgba_unmultiplied(
                        [s.width as usize, s.height as usize],
                        &s.rgba,
                    );
                    let opts = egui::TextureOptions::LINEAR;
                    match &mut ui.texture {
                        Some(t) => t.set(img, opts),
                        None => {
                            ui.texture = Some(ui.egui.egui_ctx().load_texture("render", img, opts))
                        }
                    }
                }
                self.shown = Some(s);
            }
        }
        let Some(ui) = &mut self.ui else { return };
        let raw = ui.egui.take_egui_input(&ui.gfx.window);
        let ctx = ui.egui.egui_ctx().clone();
        let adapter = super::overlay::AdapterLine {
            name: ui.gfx.adapter.name.clone(),
            cpu: ui.gfx.adapter_is_cpu(),
        };
        let texture = ui.texture.as_ref().map(|t| (t.id(), t.resolution_vec2()));
        let mut area = None;
        let (model, overlay, shown) = (&mut self.model, &mut self.overlay, self.shown.as_ref());
        let frame_ms = self.frame_ms;
        let out = ctx.run_ui(raw, |root| {
            super::panel::show(root, model);
            area = Some(overlay.show(root, model, shown, texture, &adapter, frame_ms));
        });
        ui.egui
            .handle_platform_output(&ui.gfx.window, out.platform_output.clone());
        let repaint_now = out
            .viewport_output
            .get(&egui::ViewportId::ROOT)
            .is_some_and(|v| v.repaint_delay.is_zero());
        match ui.gfx.paint(&ctx, out) {
            Ok(true) => {}
            Ok(false) => {
                ui.gfx.window.request_redraw();
                return;
            }
            Err(e) => {
                self.exit = Err(e);
                event_loop.exit();
                return;
            }
        }
        // The image area sets the render size unless --width/--height do.
        if let Some(a) = area {
            let want = self.render_size_for(a);
            if want != self.render_size {
                self.render_size = want;
                self.model.rerender = true;
            }
        }
        if self.model.reload || self.model.rerender || self.model.geometry_changed {
            self.submit();
        }
        if self.showing_final() {
            self.final_frames = self.final_frames.saturating_add(1);
        }
        self.hooks(event_loop);
        if (repaint_now
            || self.overlay.flying()
            || self.model.playing
            || (self.args.screenshot.is_some() && self.final_frames < self.args.after_frames))
            && let Some(ui) = &self.ui
        {
            ui.gfx.window.request_redraw();
        }
    }

    /// Markers on stdout, saves, screenshots and exits.
    fn hooks(&mut self, event_loop: &ActiveEventLoop) {
        if self.args.print_markers
            && self.final_frames >= 1
            && self.printed_markers != self.generation
        {
            self.printed_markers = self.generation;
            let ppp = self
                .ui
                .as_ref()
                .map_or(1.0, |u| u.gfx.window.scale_factor() as f32);
            let marks: Vec<String> = self
                .overlay
                .markers
                .iter()
                .map(|(i, p)| format!("{i}:{:.1},{:.1}", p.x * ppp, p.y * ppp))
                .collect();
            println!("markers {} {}", self.generation, marks.join(" "));
            use std::io::Write;
            let _ = std::io::stdout().flush();
        }
        if self.model.save_requested {
            // With --exit-after-save the save waits for the finished image,
            // so that the screenshot beside it shows what the file renders.
            if self.args.exit_after_save {
                if self.final_frames >= 1 && !self.model.reload && !self.model.rerender {
                    self.model.save_requested = false;
                    if self.save() {
                        self.exit = self.write_screenshot();
                        event_loop.exit();
                    }
                }
            } else {
                self.model.save_requested = false;
                self.save();
            }
        }
        self.render_final();
        if self.args.screenshot.is_some()
            && !self.args.exit_after_save
            && self.final_frames >= self.args.after_frames
        {
            self.exit = self.write_screenshot();
            event_loop.exit();
        }
    }
}

impl ApplicationHandler<Wake> for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.ui.is_some() {
            return;
        }
        let attrs = Window::default_attributes()
            .with_title(format!("lightmesh view: {}", self.model.doc.origin()))
            .with_inner_size(winit::dpi::PhysicalSize::new(
                self.window_size.0,
                self.window_size.1,
            ));
        let window = match event_loop.create_window(attrs) {
            Ok(w) => Arc::new(w),
            Err(e) => {
                self.exit = Err(format!("no window: {e}"));
                event_loop.exit();
                return;
            }
        };
        let gfx = match Gfx::new(window.clone()) {
            Ok(g) => g,
            Err(e) => {
                self.exit = Err(e);
                event_loop.exit();
                return;
            }
        };
        let ctx = egui::Context::default();
        super::panel::style(&ctx);
        let egui = egui_winit::State::new(
            ctx,
            egui::ViewportId::ROOT,
            &*window,
            Some(window.scale_factor() as f32),
            Some(winit::window::Theme::Dark),
            Some(MAX_RENDER_SIDE as usize),
        );
        self.ui = Some(Ui {
            gfx,
            egui,
            texture: None,
        });
        window.request_redraw();
    }

    fn user_event(&mut self, _: &ActiveEventLoop, _: Wake) {
        if let Some(ui) = &self.ui {
            ui.gfx.window.request_redraw();
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        let Some(ui) = &mut self.ui else { return };
        let response = ui.egui.on_window_event(&ui.gfx.window, &event);
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => {
                ui.gfx.resize(size.width, size.height);
                ui.gfx.window.request_redraw();
            }
            WindowEvent::RedrawRequested => self.frame(event_loop),
            _ => {
                if response.repaint {
                    ui.gfx.window.request_redraw();
                }
            }
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        let heat_waits = self.model.heat && self.overlay.heat_waiting(&self.model.view.to_camera());
        if self.final_render.is_some() || heat_waits {
            // The final render's progress bar moves ten times a second; the
            // heat map comes once the camera has rested.
            let next = Instant::now() + std::time::Duration::from_millis(100);
            event_loop.set_control_flow(ControlFlow::WaitUntil(next));
        } else {
            event_loop.set_control_flow(ControlFlow::Wait);
        }
    }

    fn new_events(&mut self, _: &ActiveEventLoop, cause: winit::event::StartCause) {
        if matches!(cause, winit::event::StartCause::ResumeTimeReached { .. })
            && let Some(ui) = &self.ui
        {
            ui.gfx.window.request_redraw();
        }
    }
}
