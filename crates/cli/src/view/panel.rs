//! The side panel: method, camera, lights (list, add, duplicate, delete,
//! position, colour, intensity, radius), light mesh (step, kI, penumbra),
//! keyframes on a time slider, and saving. Every edit goes through the
//! document, which refuses what the scene format refuses; the refusal is
//! shown under the panel, never a panic.

use egui::{Color32, DragValue, RichText};
use lightmesh_core::glam::Vec3;
use lightmesh_core::prelude::*;

use super::app::Model;
use super::overlay::ACCENT;

/// The window's look: egui's dark theme, darker and calmer, with the
/// accent of the markers.
pub(super) fn style(ctx: &egui::Context) {
    ctx.set_visuals(egui::Visuals::dark());
    ctx.global_style_mut(|s| {
        s.spacing.item_spacing = egui::vec2(6.0, 5.0);
        s.visuals.panel_fill = Color32::from_gray(24);
        s.visuals.selection.bg_fill = ACCENT.linear_multiply(0.45);
        s.visuals.selection.stroke.color = ACCENT;
        s.visuals.widgets.noninteractive.bg_stroke.color = Color32::from_gray(48);
    });
}

fn heading(ui: &mut egui::Ui, text: &str) {
    ui.add_space(6.0);
    ui.label(RichText::new(text).strong().color(Color32::from_gray(235)));
}

/// A row of three DragValues for a vector; whether it changed.
fn vec3_edit(ui: &mut egui::Ui, v: &mut Vec3, speed: f32) -> bool {
    let mut changed = false;
    ui.horizontal(|ui| {
        for (c, label) in [(&mut v.x, "x"), (&mut v.y, "y"), (&mut v.z, "z")] {
            changed |= ui
                .add(
                    DragValue::new(c)
                        .speed(speed)
                        .prefix(format!("{label} "))
                        .max_decimals(3),
                )
                .changed();
        }
    });
    changed
}

/// Shows the panel on the right of `root`.
pub(super) fn show(root: &mut egui::Ui, model: &mut Model) {
    egui::Panel::right("lightmesh-panel")
        .resizable(true)
        .default_size(290.0)
        .min_size(240.0)
        .frame(
            egui::Frame::new()
                .fill(Color32::from_gray(24))
                .inner_margin(10.0),
        )
        .show(root, |ui| {
            egui::ScrollArea::vertical()
                .auto_shrink([false, false])
                .show(ui, |ui| {
                    ui.label(RichText::new("lightmesh").size(18.0).strong().color(ACCENT));
                    ui.label(
                        RichText::new(model.doc.origin())
                            .small()
                            .color(Color32::GRAY),
                    );
                    method(ui, model);
                    ui.separator();
                    camera(ui, model);
                    ui.separator();
                    lights(ui, model);
                    if model.method.uses_mesh() {
                        ui.separator();
                        mesh(ui, model);
                    }
                    ui.separator();
                    time(ui, model);
                    ui.separator();
                    save(ui, model);
                });
        });
}

fn method(ui: &mut egui::Ui, model: &mut Model) {
    heading(ui, "Method");
    ui.horizontal(|ui| {
        for (m, label, tip) in [
            (
                Method::Rrta,
                "RRTA",
                "sharp shadows: one segment per light (formula 1)",
            ),
            (
                Method::Lmm1,
                "LMM1",
                "soft shadows, quick: the light mesh without step 3",
            ),
            (
                Method::Lmm,
                "LMM",
                "soft shadows: the light mesh (formula 2)",
            ),
        ] {
            if ui
                .selectable_label(model.method == m, label)
                .on_hover_text(tip)
                .clicked()
                && model.method != m
            {
                model.method = m;
                model.rerender = true;
            }
        }
    });
}

fn camera(ui: &mut egui::Ui, model: &mut Model) {
    heading(ui, "Camera");
    let mut pick: Option<Camera> = None;
    egui::ComboBox::from_id_salt("camera")
        .selected_text("look through...")
        .show_ui(ui, |ui| {
            if ui.selectable_label(false, "the scene's camera").clicked() {
                match model.doc.scene() {
                    Ok(s) => pick = Some(s.camera),
                    Err(e) => model.fail(format!("camera: {e}")),
                }
            }
            for c in &model.cameras {
                if ui.selectable_label(false, &c.name).clicked() {
                    pick = Some(c.camera.clone());
                }
            }
        });
    if let Some(c) = pick {
        model.look_through(&c);
    }
    ui.horizontal(|ui| {
        if ui.button("Frame all").on_hover_text("Home").clicked() {
            model.frame_all();
        }
        let mut fov = model.view.to_camera().hfov_deg;
        if ui
            .add(
                DragValue::new(&mut fov)
                    .speed(0.5)
                    .range(1.0..=170.0)
                    .suffix(" deg fov"),
            )
            .changed()
        {
            match model.view.set_hfov_deg(fov) {
                Ok(()) => model.rerender = true,
                Err(e) => model.fail(format!("field of view: {e}")),
            }
        }
    });
    ui.label(
        RichText::new("orbit: middle or left drag  pan: shift+drag\nzoom: wheel  fly: WASD QE")
            .small()
            .color(Color32::GRAY),
    );
}

fn lights(ui: &mut egui::Ui, model: &mut Model) {
    let lights = model.doc.lights();
    heading(ui, &format!("Lights ({})", model.scene.lights.len()));
    egui::ScrollArea::vertical()
        .id_salt("lights")
        .max_height(140.0)
        .show(ui, |ui| {
            for (i, l) in lights.iter().enumerate() {
                let text = format!("{i}  {:?}  {:.0}", l.kind, l.intensity).to_lowercase();
                if ui
                    .selectable_label(model.selected == Some(i), text)
                    .clicked()
                {
                    model.selected = Some(i);
                }
            }
            let others = model.scene.lights.len().saturating_sub(lights.len());
            if others > 0 {
                ui.label(
                    RichText::new(format!(
                        "+ {others} grid or imported lights (not editable here)"
                    ))
                    .small()
                    .color(Color32::GRAY),
                );
            }
        });
    ui.horizontal(|ui| {
        if ui
            .button("Add")
            .on_hover_text("a point light at the view's target")
            .clicked()
        {
            let at = model.view.target();
            match model.doc.add_light(at) {
                Ok(i) => {
                    model.selected = Some(i);
                    model.reload = true;
                }
                Err(e) => model.fail(format!("add light: {e}")),
            }
        }
        let sel = model.selected.filter(|&i| i < lights.len());
        if ui
            .add_enabled(sel.is_some(), egui::Button::new("Duplicate"))
            .clicked()
            && let Some(i) = sel
        {
            match model.doc.duplicate_light(i) {
                Ok(j) => {
                    model.selected = Some(j);
                    model.reload = true;
                }
                Err(e) => model.fail(format!("duplicate light: {e}")),
            }
        }
        if ui
            .add_enabled(sel.is_some(), egui::Button::new("Delete"))
            .on_hover_text("Delete")
            .clicked()
            && let Some(i) = sel
        {
            model.edit("delete light", |d| d.delete_light(i));
            model.selected = None;
        }
    });
    let Some(i) = model.selected.filter(|&i| i < lights.len()) else {
        return;
    };
    let l = lights[i].clone();
    egui::Grid::new("light")
        .num_columns(2)
        .spacing([8.0, 6.0])
        .show(ui, |ui| {
            if let Some(mut p) = l.position {
                ui.label("position");
                let step = model.view.scene_size() * 0.002;
                if vec3_edit(ui, &mut p, step) {
                    model.edit("position", |d| d.set_light_position(i, p));
                }
                ui.end_row();
            }
            if let Some(mut d) = l.direction {
                ui.label("direction");
                if vec3_edit(ui, &mut d, 0.01) {
                    model.edit("direction", |doc| doc.set_light_direction(i, d));
                }
                ui.end_row();
            }
            if let Some((mut inner, mut outer)) = l.cones_deg {
                ui.label("cones");
                ui.horizontal(|ui| {
                    let a = ui
                        .add(DragValue::new(&mut inner).speed(0.2).suffix(" deg"))
                        .on_hover_text("inner half-angle: full intensity");
                    let b = ui
                        .add(DragValue::new(&mut outer).speed(0.2).suffix(" deg"))
                        .on_hover_text("outer half-angle: no light beyond");
                    if a.changed() || b.changed() {
                        model.edit("cones", |doc| doc.set_light_cones(i, inner, outer));
                    }
                });
                ui.end_row();
            }
            ui.label("colour");
            let mut c = l.color.to_array();
            if ui.color_edit_button_rgb(&mut c).changed() {
                model.edit("colour", |d| d.set_light_colour(i, Vec3::from_array(c)));
            }
            ui.end_row();
            ui.label("intensity");
            let mut v = l.intensity;
            let speed = (v.abs() * 0.01).max(0.01);
            if ui
                .add(DragValue::new(&mut v).speed(speed).range(0.0..=f32::MAX))
                .changed()
            {
                model.edit("intensity", |d| d.set_light_intensity(i, v));
            }
            ui.end_row();
            if l.kind != lightmesh_scene::native::LightType::Directional {
                ui.label("radius");
                ui.horizontal(|ui| {
                    let mut own = l.radius.is_some();
                    if ui
                        .checkbox(&mut own, "own")
                        .on_hover_text("off: the scene's default radius")
                        .changed()
                    {
                        let r = own.then(|| model.scene.light_radius(i));
                        model.edit("radius", |d| d.set_light_radius(i, r));
                    }
                    if let Some(mut r) = l.radius
                        && ui
                            .add(
                                DragValue::new(&mut r)
                                    .speed(0.005)
                                    .range(0.0..=f32::MAX)
                                    .max_decimals(3),
                            )
                            .changed()
                    {
                        model.edit("radius", |d| d.set_light_radius(i, Some(r)));
                    }
                });
                ui.end_row();
            }
        });
}

/// An optional number: a checkbox for "set", a DragValue for the value.
fn optional(
    ui: &mut egui::Ui,
    label: &str,
    value: Option<f64>,
    default: f64,
    speed: f64,
) -> Option<Option<f64>> {
    let mut out = None;
    ui.label(label);
    ui.horizontal(|ui| {
        let mut set = value.is_some();
        if ui.checkbox(&mut set, "").changed() {
            out = Some(set.then_some(value.unwrap_or(default)));
        }
        match value {
            Some(mut v) => {
                if ui
                    .add(
                        DragValue::new(&mut v)
                            .speed(speed)
                            .range(0.0..=1e6)
                            .max_decimals(4),
                    )
                    .changed()
                {
                    out = Some(Some(v));
                }
            }
            None => {
                ui.label(RichText::new("default").color(Color32::GRAY));
            }
        }
    });
    ui.end_row();
    out
}

fn mesh(ui: &mut egui::Ui, model: &mut Model) {
    heading(ui, "Light mesh");
    let m = model.doc.light_mesh();
    let step = m.and_then(|m| m.step.as_ref()).map(|s| *s.get_ref());
    let k = m.and_then(|m| m.k.as_ref()).map(|s| *s.get_ref());
    let penumbra = m.and_then(|m| m.penumbra.as_ref()).map(|s| *s.get_ref());
    let size = model.view.scene_size() as f64;
    egui::Grid::new("mesh")
        .num_columns(2)
        .spacing([8.0, 6.0])
        .show(ui, |ui| {
            if let Some(v) = optional(ui, "step h", step, size / 64.0, size * 1e-4) {
                model.edit("mesh step", |d| d.set_mesh_step(v));
            }
            if let Some(v) = optional(ui, "kI", k, 2.0, 0.05) {
                model.edit("mesh kI", |d| d.set_mesh_k(v));
            }
            if let Some(v) = optional(ui, "penumbra", penumbra, size / 32.0, size * 1e-4) {
                model.edit("penumbra", |d| d.set_mesh_penumbra(v));
            }
        });
    ui.checkbox(&mut model.probe, "Light points under the cursor")
        .on_hover_text(
            "Steps 1-2 at the pixel under the cursor: its light points, green where the \
             selected light (else light 0) is seen from them, red where it is blocked",
        );
    let regions = model.scene.light_mesh.regions.len();
    ui.checkbox(&mut model.regions, format!("Regions ({regions})"))
        .on_hover_text("The light mesh's boxes: the outer level's (if the scene sets one) and each region's, with its step");
    regions_editor(ui, model);
    ui.checkbox(&mut model.heat, "Candidates per pixel")
        .on_hover_text("A heat map of m, the light points steps 1-2 choose at each pixel");
}

/// The `[[light_mesh.regions]]`: each box's corners, step and kI, a button
/// to remove it, and one to add a box around the selected light (else the
/// view's target).
fn regions_editor(ui: &mut egui::Ui, model: &mut Model) {
    let Some(m) = model.doc.light_mesh() else {
        add_region_button(ui, model);
        return;
    };
    let regions: Vec<_> = m.regions.iter().map(|r| r.get_ref().clone()).collect();
    let size = model.view.scene_size() as f64;
    for (i, r) in regions.iter().enumerate() {
        let title = r.name.clone().unwrap_or_else(|| format!("region {i}"));
        egui::CollapsingHeader::new(title)
            .id_salt(("region", i))
            .show(ui, |ui| {
                let (mut min, mut max) = (*r.min.get_ref(), *r.max.get_ref());
                let mut moved = false;
                egui::Grid::new(("region grid", i))
                    .num_columns(2)
                    .spacing([8.0, 6.0])
                    .show(ui, |ui| {
                        for (label, v) in [("min", &mut min), ("max", &mut max)] {
                            ui.label(label);
                            ui.horizontal(|ui| {
                                for c in v.iter_mut() {
                                    moved |= ui
                                        .add(DragValue::new(c).speed(size * 1e-3).max_decimals(3))
                                        .changed();
                                }
                            });
                            ui.end_row();
                        }
                        let step = r.step.as_ref().map(|s| *s.get_ref());
                        if let Some(v) = optional(ui, "step h", step, size / 128.0, size * 1e-4) {
                            model.edit("region step", |d| d.set_region_step(i, v));
                        }
                        let k = r.k.as_ref().map(|s| *s.get_ref());
                        if let Some(v) = optional(ui, "kI", k, 2.0, 0.05) {
                            model.edit("region kI", |d| d.set_region_k(i, v));
                        }
                    });
                if moved {
                    let (lo, hi) = (vec3(min), vec3(max));
                    model.edit("region bounds", |d| d.set_region_bounds(i, lo, hi));
                }
                if ui.button("Remove region").clicked() {
                    model.edit("remove region", |d| d.remove_region(i));
                }
            });
    }
    add_region_button(ui, model);
}

fn vec3(v: [f64; 3]) -> Vec3 {
    Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

fn add_region_button(ui: &mut egui::Ui, model: &mut Model) {
    if ui
        .button("Add region")
        .on_hover_text(
            "A box of finer light points (half the outer step), as wide as a typical object, \
             around the selected light, else the view's target",
        )
        .clicked()
    {
        let centre = model
            .selected
            .and_then(|i| model.doc.lights().get(i).and_then(|l| l.position))
            .unwrap_or_else(|| model.view.target());
        // As wide as a typical object (the median object's diagonal).
        let half = Vec3::splat(
            lightmesh_core::lightmesh::typical_object_size(&model.scene)
                .unwrap_or(model.view.scene_size() / 8.0),
        );
        // The outer level's step as the renderer resolves it (the step,
        // else the penumbra's, else the scene's default).
        let resolved = lightmesh_core::lightmesh::resolved_settings(&model.scene);
        let k = resolved.k.unwrap_or(lightmesh_core::lightmesh::DEFAULT_K);
        let outer = resolved.step.or(resolved.penumbra.map(|w| w / (2.0 * k)));
        model.edit("add region", |d| {
            let i = d.add_region(None, centre - half, centre + half)?;
            match outer {
                Some(h) => d.set_region_step(i, Some(h as f64 / 2.0)),
                None => Ok(()),
            }
        });
        model.regions = true;
    }
}

fn time(ui: &mut egui::Ui, model: &mut Model) {
    heading(ui, "Animation");
    let times = model.doc.times();
    let end = model.animation_end();
    let mut t = model.time.unwrap_or(0.0);
    ui.horizontal(|ui| {
        let play = if model.playing { "Pause" } else { "Play" };
        if ui
            .add_enabled(!times.is_empty(), egui::Button::new(play))
            .on_hover_text(
                "Play the animation live, looping (the renders stay coarse while it plays)",
            )
            .clicked()
        {
            model.playing = !model.playing;
            // Paused: the frame shown is refined to full resolution.
            model.rerender |= !model.playing;
        }
        if ui
            .add(
                egui::Slider::new(&mut t, 0.0..=end)
                    .suffix(" s")
                    .max_decimals(2),
            )
            .changed()
        {
            model.set_time(t);
        }
    });
    ui.horizontal(|ui| {
        if ui.button("Key camera").clicked() {
            let c = model.view.to_camera();
            let time = model.time.unwrap_or(0.0) as f64;
            model.edit("camera key", |d| {
                d.set_camera(&c).and_then(|()| d.record_camera(time))
            });
        }
        let sel = model.selected.filter(|&i| i < model.doc.lights().len());
        if ui
            .add_enabled(sel.is_some(), egui::Button::new("Key light"))
            .clicked()
            && let Some(i) = sel
        {
            let time = model.time.unwrap_or(0.0) as f64;
            model.edit("light key", |d| d.record_light(i, time));
        }
        if ui
            .add_enabled(!times.is_empty(), egui::Button::new("Delete keys here"))
            .clicked()
        {
            model.doc.delete_keys_at(model.time.unwrap_or(0.0) as f64);
            model.reload = true;
        }
    });
    if !times.is_empty() {
        let list: Vec<String> = times.iter().map(|t| format!("{t:.2}")).collect();
        ui.label(
            RichText::new(format!("keys at {} s", list.join(", ")))
                .small()
                .color(Color32::GRAY),
        );
    }
}

fn save(ui: &mut egui::Ui, model: &mut Model) {
    match &model.final_progress {
        Some((path, done)) => {
            ui.add(
                egui::ProgressBar::new(*done)
                    .show_percentage()
                    .text(format!("rendering {}", path.display())),
            );
        }
        None => {
            if ui
                .button("Render final")
                .on_hover_text(
                    "Ctrl+R: the CPU renderer at the render size, this method and --spp \
                     samples, written as --final-output (default NAME-final.png)",
                )
                .clicked()
            {
                model.render_final_requested = true;
            }
        }
    }
    ui.horizontal(|ui| {
        if ui
            .button(RichText::new("Save").strong())
            .on_hover_text("Ctrl+S")
            .clicked()
        {
            model.save_requested = true;
        }
        ui.label(
            RichText::new(model.save_path.display().to_string())
                .small()
                .color(Color32::GRAY),
        );
    });
    if let Some(s) = &model.status {
        let colour = if s.error {
            Color32::from_rgb(255, 110, 100)
        } else {
            Color32::from_rgb(140, 220, 140)
        };
        ui.label(RichText::new(&s.text).color(colour));
    }
}
