//! The light points under the cursor (the panel's "Light points under the
//! cursor"): `lightmesh_view::probe` at the pixel the pointer is over,
//! drawn over the image. Each candidate of steps 1-2 is a dot, green where
//! its mask bit for the selected light (else light 0) says the light is
//! seen, red where it is blocked; the shading point is a white ring, and a
//! label gives formula (2)'s share `c_i / m`.
//!
//! The probe traces its bits on the window's thread with its own
//! acceleration structure and (empty) light mesh, made again when the scene
//! changes: milliseconds for the built-in scenes.

use std::sync::Arc;

use egui::{Color32, FontId, Pos2, Rect, Stroke};
use lightmesh_core::prelude::*;
use lightmesh_view::probe::{Probe, probe};
use lightmesh_view::project;

use super::app::Model;

#[derive(Default)]
pub(super) struct ProbeView {
    /// The scene the structures below were made for, and them.
    built: Option<(Arc<Scene>, SceneAccel, Option<LightMesh>)>,
    /// The last probe and what it was asked.
    last: Option<Asked>,
}

/// A probe's question (the scene, the image pixel, the light) and answer.
struct Asked {
    scene: Arc<Scene>,
    pixel: (u32, u32),
    light: usize,
    probe: Option<Probe>,
}

impl ProbeView {
    /// Draws the probe at window point `pointer` (if it is over the image
    /// `img`, drawn `scale` points per pixel of `camera`'s image).
    pub(super) fn show(
        &mut self,
        painter: &egui::Painter,
        model: &Model,
        camera: &Camera,
        img: Rect,
        scale: f32,
        pointer: Option<Pos2>,
    ) {
        let Some(pointer) = pointer.filter(|p| img.contains(*p)) else {
            return;
        };
        let px = (
            ((pointer.x - img.min.x) / scale) as u32,
            ((pointer.y - img.min.y) / scale) as u32,
        );
        let light = model
            .selected
            .filter(|&i| i < model.scene.lights.len())
            .unwrap_or(0);
        let fresh = self.last.as_ref().is_some_and(|a| {
            Arc::ptr_eq(&a.scene, &model.scene) && a.pixel == px && a.light == light
        });
        if !fresh {
            let probe = self.probe_at(model, camera, px, light);
            self.last = Some(Asked {
                scene: model.scene.clone(),
                pixel: px,
                light,
                probe,
            });
        }
        let Some(p) = self.last.as_ref().and_then(|a| a.probe.as_ref()) else {
            return;
        };
        let to_screen = |x: Vec3| {
            project(camera, x).map(|(u, v)| Pos2::new(img.min.x + u * scale, img.min.y + v * scale))
        };
        for c in &p.points {
            if let Some(q) = to_screen(c.x) {
                let fill = if c.sees {
                    Color32::from_rgb(80, 220, 110)
                } else {
                    Color32::from_rgb(235, 70, 60)
                };
                painter.circle(
                    q,
                    3.0,
                    fill,
                    Stroke::new(1.0, Color32::from_black_alpha(200)),
                );
            }
        }
        if let Some(q) = to_screen(p.point) {
            painter.circle_stroke(q, 5.0, Stroke::new(1.5, Color32::WHITE));
        }
        let label = format!(
            "light {}: {} of {} light points see it (formula (2): {:.2})\nh {:.3}  r {:.3}",
            p.light,
            p.seeing(),
            p.points.len(),
            p.share(),
            p.step,
            p.radius
        );
        let galley = painter.layout_no_wrap(label, FontId::monospace(11.0), Color32::WHITE);
        // Right of and below the pointer, or left of it where the image ends.
        let mut at = pointer + egui::vec2(14.0, 10.0);
        if at.x + galley.size().x + 4.0 > painter.clip_rect().max.x {
            at.x = pointer.x - 14.0 - galley.size().x;
        }
        let bg = Rect::from_min_size(at, galley.size()).expand(4.0);
        painter.rect_filled(bg, 3.0, Color32::from_black_alpha(180));
        painter.galley(at, galley, Color32::WHITE);
    }

    /// The probe at image pixel `px`, the structures made first if the
    /// scene changed.
    fn probe_at(
        &mut self,
        model: &Model,
        camera: &Camera,
        px: (u32, u32),
        light: usize,
    ) -> Option<Probe> {
        let stale = self
            .built
            .as_ref()
            .is_none_or(|(s, _, _)| !Arc::ptr_eq(s, &model.scene));
        if stale {
            let accel = SceneAccel::build(&model.scene);
            let mesh = LightMesh::for_scene(&model.scene).ok();
            self.built = Some((model.scene.clone(), accel, mesh));
        }
        let (scene, accel, mesh) = self.built.as_ref()?;
        probe(
            scene,
            camera,
            accel,
            mesh.as_ref()?,
            px.0 as f32 + 0.5,
            px.1 as f32 + 0.5,
            light,
        )
    }
}
