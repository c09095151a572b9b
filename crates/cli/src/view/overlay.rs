//! The image area of the window: the render, the light markers over it,
//! the statistics overlay, and the mouse and keys that move the view and
//! the lights (through `lightmesh_view::controls`).

use egui::{
    Color32, Event, FontId, Key, Modifiers, PointerButton, Pos2, Rect, Sense, Stroke, Vec2,
};
use lightmesh_core::prelude::*;
use lightmesh_view::controls::{Action, Button, Controls, FlyKeys};
use lightmesh_view::{pick_light, project};

use super::app::Model;
use super::worker::Shown;

/// Radius of an editable light's marker, in points.
const MARKER_PT: f32 = 7.0;
/// Accent of selections: a warm orange, as Blender's.
pub(super) const ACCENT: Color32 = Color32::from_rgb(255, 160, 40);

/// The adapter that presents, for the overlay.
pub(super) struct AdapterLine {
    pub name: String,
    pub cpu: bool,
}

#[derive(Default)]
pub(super) struct Overlay {
    pub controls: Controls,
    fly: FlyKeys,
    /// Each marked light and its marker's centre, in points from the
    /// window's top-left corner.
    pub markers: Vec<(usize, Pos2)>,
    probe: super::probe::ProbeView,
}

/// A light's colour for its marker: its hue at full brightness.
fn marker_colour(c: Vec3) -> Color32 {
    let m = c.max_element();
    let c = if m > 0.0 && m.is_finite() {
        c / m
    } else {
        Vec3::ONE
    };
    let e = |x: f32| lightmesh_core::film::linear_to_srgb8(x);
    Color32::from_rgb(e(c.x), e(c.y), e(c.z))
}

use lightmesh_core::glam::Vec3;

fn stage_label(s: &Shown) -> String {
    let st = &s.stage;
    let what = if st.divisor > 1 {
        format!("1/{} resolution", st.divisor)
    } else {
        format!("{} spp", st.spp)
    };
    if s.done {
        format!("{}x{}, {} spp: done", s.width, s.height, st.spp)
    } else if s.stage_done {
        format!("{}x{}: {what} done, refining", s.width, s.height)
    } else {
        format!("{}x{}: rendering {what}", s.width, s.height)
    }
}

fn count(n: u64) -> String {
    match n {
        0..1_000 => n.to_string(),
        1_000..1_000_000 => format!("{:.1}k", n as f64 / 1e3),
        _ => format!("{:.2}M", n as f64 / 1e6),
    }
}

impl Overlay {
    /// Whether the heat map waits for the camera `camera` to rest (the
    /// window paints again a little later).
    pub(super) fn heat_waiting(&self, camera: &Camera) -> bool {
        self.probe.waiting(camera)
    }

    /// Whether a fly key is held (the window keeps repainting).
    pub(super) fn flying(&self) -> bool {
        self.fly.any()
    }

    /// Shows the image area; returns its size in physical pixels (for the
    /// render size).
    pub(super) fn show(
        &mut self,
        root: &mut egui::Ui,
        model: &mut Model,
        shown: Option<&Shown>,
        texture: Option<(egui::TextureId, Vec2)>,
        adapter: &AdapterLine,
        frame_ms: f32,
    ) -> (u32, u32) {
        let mut area = (1, 1);
        egui::CentralPanel::no_frame().show(root, |ui| {
            let rect = ui.max_rect();
            let ppp = ui.ctx().pixels_per_point();
            area = (
                (rect.width() * ppp).max(1.0) as u32,
                (rect.height() * ppp).max(1.0) as u32,
            );
            let response = ui.interact(rect, ui.scope_id().with("image"), Sense::click_and_drag());
            let cam = model.view.to_camera();
            // The image, as large as fits, centred.
            let (iw, ih) = (cam.width.max(1) as f32, cam.height.max(1) as f32);
            let scale = (rect.width() / iw).min(rect.height() / ih).max(1e-3);
            let img = Rect::from_center_size(rect.center(), Vec2::new(iw, ih) * scale);
            let painter = ui.painter_at(rect);
            painter.rect_filled(rect, 0.0, Color32::from_gray(12));
            match texture {
                Some((id, _)) => {
                    let uv = Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0));
                    painter.image(id, img, uv, Color32::WHITE);
                }
                None => {
                    painter.text(
                        rect.center(),
                        egui::Align2::CENTER_CENTER,
                        "rendering...",
                        FontId::proportional(16.0),
                        Color32::GRAY,
                    );
                }
            }
            self.input(ui, model, &response, img, scale, &cam);
            self.markers(&painter, model, img, scale);
            if model.heat {
                self.probe.show_heat(&painter, model, &cam, img, scale);
            }
            if model.regions {
                super::probe::show_regions(&painter, &model.scene, &cam, img, scale);
            }
            if model.probe {
                self.probe
                    .show(&painter, model, &cam, img, scale, response.hover_pos());
            }
            stats(&painter, rect, model, shown, adapter, frame_ms);
        });
        area
    }

    fn input(
        &mut self,
        ui: &egui::Ui,
        model: &mut Model,
        response: &egui::Response,
        img: Rect,
        scale: f32,
        cam: &Camera,
    ) {
        let to_img = |p: Pos2| ((p.x - img.min.x) / scale, (p.y - img.min.y) / scale);
        let hovered = response.contains_pointer();
        let editable = model.doc.lights().len().min(model.scene.lights.len());
        let events = ui.input(|i| i.events.clone());
        for ev in events {
            let action = match ev {
                Event::PointerButton {
                    pos,
                    button,
                    pressed,
                    modifiers,
                } => {
                    let b = match button {
                        PointerButton::Primary => Button::Left,
                        PointerButton::Middle => Button::Middle,
                        _ => continue,
                    };
                    if pressed {
                        if !hovered {
                            continue;
                        }
                        let (x, y) = to_img(pos);
                        let hit = pick_light(
                            cam,
                            &model.scene.lights[..editable],
                            x,
                            y,
                            MARKER_PT * 1.5 / scale,
                        )
                        .map(|i| (i, model.scene.lights[i].position));
                        self.controls.press(b, modifiers.shift, (x, y), hit)
                    } else {
                        self.controls.release(b)
                    }
                }
                Event::PointerMoved(pos) => self.controls.moved(to_img(pos), cam),
                Event::PointerGone | Event::WindowFocused(false) => self.controls.cancel(),
                _ => continue,
            };
            apply(action, model, scale);
        }
        if hovered {
            let dy = ui.input(|i| i.smooth_scroll_delta.y);
            if dy != 0.0 {
                model.view.zoom(dy / 50.0);
                model.rerender = true;
            }
        }
        // Ctrl+S saves even from a text field.
        if ui.input_mut(|i| i.consume_key(Modifiers::COMMAND, Key::S)) {
            model.save_requested = true;
        }
        // Ctrl+R: render final.
        if ui.input_mut(|i| i.consume_key(Modifiers::COMMAND, Key::R)) {
            model.render_final_requested = true;
        }
        if ui.ctx().egui_wants_keyboard_input() {
            self.fly = FlyKeys::default();
            return;
        }
        ui.input(|i| {
            for (k, c) in [
                (Key::W, 'w'),
                (Key::A, 'a'),
                (Key::S, 's'),
                (Key::D, 'd'),
                (Key::Q, 'q'),
                (Key::E, 'e'),
            ] {
                self.fly.set(c, i.key_down(k) && !i.modifiers.command);
            }
        });
        if self.fly.any() {
            let (f, r, u) = self.fly.axes();
            let dt = ui.input(|i| i.stable_dt).clamp(0.0, 0.1);
            model.view.fly(f, r, u, dt);
            model.rerender = true;
        }
        let (home, delete, escape) = ui.input(|i| {
            (
                i.key_pressed(Key::Home),
                i.key_pressed(Key::Delete),
                i.key_pressed(Key::Escape),
            )
        });
        if home {
            model.frame_all();
        }
        if escape {
            model.selected = None;
        }
        if delete && let Some(i) = model.selected {
            model.edit("delete light", |d| d.delete_light(i));
            model.selected = None;
        }
    }

    fn markers(&mut self, painter: &egui::Painter, model: &Model, img: Rect, scale: f32) {
        self.markers.clear();
        let cam = model.view.to_camera();
        let editable = model.doc.lights().len();
        for (i, l) in model.scene.lights.iter().enumerate() {
            if l.is_directional() {
                continue;
            }
            let Some((x, y)) = project(&cam, l.position) else {
                continue;
            };
            let p = img.min + Vec2::new(x, y) * scale;
            if !img.expand(MARKER_PT).contains(p) {
                continue;
            }
            let colour = marker_colour(l.color);
            if i >= editable {
                // Grid and imported lights: shown, not editable here.
                painter.circle_filled(p, 2.5, colour);
                continue;
            }
            let selected = model.selected == Some(i);
            painter.circle_filled(p, MARKER_PT + 2.0, Color32::from_black_alpha(140));
            painter.circle(p, MARKER_PT, colour, Stroke::new(1.5, Color32::WHITE));
            if selected {
                painter.circle_stroke(p, MARKER_PT + 4.0, Stroke::new(2.5, ACCENT));
            }
            painter.text(
                p + Vec2::new(MARKER_PT + 5.0, -MARKER_PT - 3.0),
                egui::Align2::LEFT_BOTTOM,
                i.to_string(),
                FontId::proportional(11.0),
                if selected {
                    ACCENT
                } else {
                    Color32::from_gray(230)
                },
            );
            self.markers.push((i, p));
        }
    }
}

fn apply(action: Action, model: &mut Model, scale: f32) {
    match action {
        Action::None => {}
        Action::Orbit(dx, dy) => {
            model.view.orbit(dx * scale, dy * scale);
            model.rerender = true;
        }
        Action::Pan(dx, dy) => {
            model.view.pan(dx, dy);
            model.rerender = true;
        }
        Action::Select(i) => model.selected = i,
        Action::MoveLight { index, position } => {
            match model.doc.set_light_position(index, position) {
                Ok(()) => {
                    // During the drag the parsed scene is patched, not parsed
                    // again; the release parses it (`DragEnded`).
                    if let Some(l) = std::sync::Arc::make_mut(&mut model.scene)
                        .lights
                        .get_mut(index)
                    {
                        l.position = position;
                    }
                    model.rerender = true;
                }
                Err(e) => model.fail(format!("move light {index}: {e}")),
            }
        }
        Action::DragEnded(_) => model.reload = true,
    }
}

/// The statistics in the image area's top-left corner.
fn stats(
    painter: &egui::Painter,
    area: Rect,
    model: &Model,
    shown: Option<&Shown>,
    adapter: &AdapterLine,
    frame_ms: f32,
) {
    let mut lines = vec![(format!("{}", model.method).to_uppercase(), Color32::WHITE)];
    if let Some(s) = shown {
        lines[0].0 += &format!("  {}", stage_label(s));
        let st = &s.stats;
        if st.phases.is_empty() {
            lines.push((
                format!(
                    "frame {frame_ms:5.1} ms  render {:.2} s  {} rays",
                    st.seconds,
                    count(st.rays)
                ),
                Color32::from_gray(210),
            ));
        } else {
            // The GPU's phases (it counts no rays).
            let phases: Vec<String> = st
                .phases
                .iter()
                .filter(|(_, t)| *t > 0.0)
                .map(|(name, t)| format!("{name} {}", ms(*t)))
                .collect();
            lines.push((
                format!(
                    "frame {frame_ms:5.1} ms  GPU {} ms: {} ms",
                    ms(st.stage_seconds),
                    phases.join("  ")
                ),
                Color32::from_gray(210),
            ));
        }
        if model.method.uses_mesh() {
            lines.push((
                format!(
                    "Npix {}  N_LM {}  mesh {}{}",
                    count(st.npix),
                    count(st.n_lm),
                    st.mesh,
                    if st.mesh == "kept" && !st.phases.is_empty() {
                        format!(" ({} bits retraced)", count(st.bits_retraced))
                    } else {
                        String::new()
                    }
                ),
                Color32::from_gray(210),
            ));
        }
    }
    let renderer = shown.map_or("CPU renderer", |s| s.stats.renderer.as_str());
    let on_gpu = renderer.starts_with("GPU");
    lines.push((
        if on_gpu {
            format!("image: {renderer}, 1 spp")
        } else {
            format!("image: {renderer}, shown by {}", adapter.name)
        },
        Color32::from_gray(170),
    ));
    if adapter.cpu {
        lines.push((
            if on_gpu {
                "that is a CPU device (no GPU): --device cpu is far faster".into()
            } else {
                "that is a CPU device (no GPU): wgpu only presents".into()
            },
            ACCENT,
        ));
    }
    let font = FontId::monospace(11.5);
    let pad = 6.0;
    let mut y = area.min.y + pad + 4.0;
    let galleys: Vec<_> = lines
        .into_iter()
        .map(|(t, c)| painter.layout_no_wrap(t, font.clone(), c))
        .collect();
    let w = galleys.iter().map(|g| g.size().x).fold(0.0, f32::max);
    let h: f32 = galleys.iter().map(|g| g.size().y + 1.0).sum();
    let bg = Rect::from_min_size(
        Pos2::new(area.min.x + 4.0, area.min.y + 4.0),
        Vec2::new(w + 2.0 * pad, h + 2.0 * pad),
    );
    painter.rect_filled(bg, 4.0, Color32::from_black_alpha(170));
    for g in galleys {
        let gh = g.size().y;
        painter.galley(Pos2::new(area.min.x + 4.0 + pad, y), g, Color32::WHITE);
        y += gh + 1.0;
    }
}

/// Seconds as milliseconds, to a tenth below 10 ms and whole above.
fn ms(seconds: f64) -> String {
    let ms = seconds * 1e3;
    if ms < 10.0 {
        format!("{ms:.1}")
    } else {
        format!("{ms:.0}")
    }
}
