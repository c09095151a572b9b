//! The light points under the cursor (the panel's "Light points under the
//! cursor"): `lightmesh_view::probe` at the pixel the pointer is over,
//! drawn over the image. Each candidate of steps 1-2 is a dot, green where
//! its mask bit for the selected light (else light 0) says the light is
//! seen, red where it is blocked; the shading point is a white ring, and a
//! label gives formula (2)'s share `c_i / m`.
//!
//! The panel's "Candidates per pixel" draws a heat map over the image: the
//! number `m` of steps 1-2's candidates (`lightmesh_view::probe::candidates`)
//! on a grid of cells, blue for the fewest through red for the most.
//!
//! The probe traces its bits on the window's thread with its own
//! acceleration structure, made again when the geometry changes (a scene
//! reloaded, the time moved), and light mesh (its storage empty), made again
//! with every edit. The heat map is computed again when the camera moves.

use std::sync::Arc;

use egui::{Color32, FontId, Pos2, Rect, Stroke};
use lightmesh_core::prelude::*;
use lightmesh_view::probe::{Probe, probe};
use lightmesh_view::project;

use super::app::Model;

#[derive(Default)]
pub(super) struct ProbeView {
    /// The acceleration structure, and the model's geometry number it was
    /// made for.
    accel: Option<(u64, SceneAccel)>,
    /// The light mesh (its storage empty: the probe traces its bits), and
    /// the scene it was made for and whether it is the paper's (the GPU's).
    mesh: Option<(Arc<Scene>, bool, Option<LightMesh>)>,
    /// The last probe and what it was asked.
    last: Option<Asked>,
    /// The last heat map.
    heat: Option<Heat>,
    /// The camera of the last frame, and since when it has not moved: the
    /// heat map is computed once it is still (not on every orbit frame).
    still: Option<(Camera, std::time::Instant)>,
}

/// How long the camera must be still before the heat map is computed again.
const HEAT_AFTER: std::time::Duration = std::time::Duration::from_millis(150);

/// Candidates per cell of the image, for one scene and camera.
struct Heat {
    scene: Arc<Scene>,
    camera: Camera,
    /// Cell side, in image pixels.
    cell: u32,
    cols: u32,
    rows: u32,
    /// `m` per cell, row by row (`None`: no shading point or no level).
    counts: Vec<Option<usize>>,
    min: usize,
    max: usize,
}

/// Cells across the image's width in the heat map.
const HEAT_COLUMNS: u32 = 96;

/// A probe's question (the scene, camera, image pixel, light) and answer.
struct Asked {
    scene: Arc<Scene>,
    camera: Camera,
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
            Arc::ptr_eq(&a.scene, &model.scene)
                && a.camera == *camera
                && a.pixel == px
                && a.light == light
        });
        if !fresh {
            let probe = self.probe_at(model, camera, px, light);
            self.last = Some(Asked {
                scene: model.scene.clone(),
                camera: camera.clone(),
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

    /// Draws the heat map of candidates per pixel over the image `img`.
    pub(super) fn show_heat(
        &mut self,
        painter: &egui::Painter,
        model: &Model,
        camera: &Camera,
        img: Rect,
        scale: f32,
    ) {
        let fresh = self
            .heat
            .as_ref()
            .is_some_and(|h| Arc::ptr_eq(&h.scene, &model.scene) && h.camera == *camera);
        if !fresh {
            let now = std::time::Instant::now();
            match &self.still {
                Some((c, since)) if c == camera => {
                    if now - *since >= HEAT_AFTER {
                        self.heat = self.heat_map(model, camera);
                    }
                }
                _ => self.still = Some((camera.clone(), now)),
            }
        }
        let Some(h) = self.heat.as_ref().filter(|h| h.camera == *camera) else {
            // Moving: nothing until the camera rests (the window paints
            // again then: `waiting`).
            return;
        };
        let side = h.cell as f32 * scale;
        for r in 0..h.rows {
            for c in 0..h.cols {
                let Some(m) = h.counts[(r * h.cols + c) as usize] else {
                    continue;
                };
                let min = Pos2::new(img.min.x + c as f32 * side, img.min.y + r as f32 * side);
                let cell = Rect::from_min_size(min, egui::vec2(side, side)).intersect(img);
                let t = (m - h.min) as f32 / (h.max - h.min).max(1) as f32;
                painter.rect_filled(cell, 0.0, heat_colour(t));
            }
        }
        let label = format!("candidates per pixel (m): {} blue .. {} red", h.min, h.max);
        let galley = painter.layout_no_wrap(label, FontId::monospace(11.0), Color32::WHITE);
        let at = Pos2::new(img.min.x + 8.0, img.max.y - galley.size().y - 8.0);
        painter.rect_filled(
            Rect::from_min_size(at, galley.size()).expand(4.0),
            3.0,
            Color32::from_black_alpha(180),
        );
        painter.galley(at, galley, Color32::WHITE);
    }

    /// Whether a heat map waits for the camera to rest (the window must
    /// paint again after [`HEAT_AFTER`]).
    pub(super) fn waiting(&self, camera: &Camera) -> bool {
        self.heat.as_ref().is_none_or(|h| h.camera != *camera)
    }

    fn heat_map(&mut self, model: &Model, camera: &Camera) -> Option<Heat> {
        let (accel, mesh) = self.ensure_built(model)?;
        let scene = &model.scene;
        let cell = (camera.width / HEAT_COLUMNS).max(2);
        let (cols, rows) = (camera.width.div_ceil(cell), camera.height.div_ceil(cell));
        let mut out = Vec::new();
        let mut counts = Vec::with_capacity((cols * rows) as usize);
        for r in 0..rows {
            for c in 0..cols {
                let (x, y) = (
                    ((c * cell + cell / 2).min(camera.width - 1)) as f32 + 0.5,
                    ((r * cell + cell / 2).min(camera.height - 1)) as f32 + 0.5,
                );
                counts.push(lightmesh_view::probe::candidates(
                    scene, camera, accel, mesh, x, y, &mut out,
                ));
            }
        }
        let max = counts.iter().flatten().copied().max().unwrap_or(0);
        let min = counts.iter().flatten().copied().min().unwrap_or(0);
        Some(Heat {
            scene: model.scene.clone(),
            camera: camera.clone(),
            cell,
            cols,
            rows,
            counts,
            min,
            max,
        })
    }

    /// The acceleration structure (made again when the geometry changed)
    /// and the light mesh (when the scene did; it is cheap, its storage
    /// empty) of the model's scene.
    fn ensure_built(&mut self, model: &Model) -> Option<(&SceneAccel, &LightMesh)> {
        if self
            .accel
            .as_ref()
            .is_none_or(|(g, _)| *g != model.geometry)
        {
            self.accel = Some((model.geometry, SceneAccel::build(&model.scene)));
        }
        if self
            .mesh
            .as_ref()
            .is_none_or(|(s, paper, _)| !Arc::ptr_eq(s, &model.scene) || *paper != model.on_gpu)
        {
            // The mesh of the renderer that draws the image.
            let mesh = if model.on_gpu {
                LightMesh::paper_for_scene(&model.scene)
            } else {
                LightMesh::for_scene(&model.scene)
            };
            self.mesh = Some((model.scene.clone(), model.on_gpu, mesh.ok()));
        }
        let accel = &self.accel.as_ref()?.1;
        let mesh = self.mesh.as_ref()?.2.as_ref()?;
        Some((accel, mesh))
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
        let (accel, mesh) = self.ensure_built(model)?;
        probe(
            &model.scene,
            camera,
            accel,
            mesh,
            px.0 as f32 + 0.5,
            px.1 as f32 + 0.5,
            light,
        )
    }
}

/// Blue (0) through cyan, green and yellow to red (1), half transparent.
fn heat_colour(t: f32) -> Color32 {
    let stops = [
        (0.0, [40, 60, 220]),
        (0.25, [40, 200, 220]),
        (0.5, [60, 210, 80]),
        (0.75, [240, 220, 50]),
        (1.0, [235, 50, 40]),
    ];
    let t = t.clamp(0.0, 1.0);
    let k = stops
        .iter()
        .rposition(|s| s.0 <= t)
        .unwrap_or(0)
        .min(stops.len() - 2);
    let ((t0, a), (t1, b)) = (stops[k], stops[k + 1]);
    let u = (t - t0) / (t1 - t0);
    let mix = |i: usize| (a[i] as f32 + (b[i] as f32 - a[i] as f32) * u).round() as u8;
    Color32::from_rgba_unmultiplied(mix(0), mix(1), mix(2), 150)
}

/// Draws the light mesh's boxes over the image `img` as wireframes: the
/// outer level's (where the scene sets one) in grey, each region's in the
/// accent colour with its name and step. Edges with an end behind the
/// camera are left out.
pub(super) fn show_regions(
    painter: &egui::Painter,
    scene: &Scene,
    camera: &Camera,
    img: Rect,
    scale: f32,
) {
    let to_screen = |x: Vec3| {
        project(camera, x).map(|(u, v)| Pos2::new(img.min.x + u * scale, img.min.y + v * scale))
    };
    let settings = &scene.light_mesh;
    let outer = settings
        .bounds
        .map(|b| (b, String::new(), Color32::from_gray(190)));
    let regions = settings.regions.iter().map(|r| {
        let step = r.step.map_or(String::new(), |h| format!("  h {h:.3}"));
        (
            r.bounds,
            format!("{}{step}", r.name),
            super::overlay::ACCENT,
        )
    });
    for (b, name, colour) in outer.into_iter().chain(regions) {
        let corner = |i: usize| {
            Vec3::new(
                if i & 1 == 0 { b.min.x } else { b.max.x },
                if i & 2 == 0 { b.min.y } else { b.max.y },
                if i & 4 == 0 { b.min.z } else { b.max.z },
            )
        };
        let stroke = Stroke::new(1.5, colour);
        for i in 0..8 {
            for bit in [1, 2, 4] {
                let j = i | bit;
                if j == i {
                    continue;
                }
                if let (Some(a), Some(c)) = (to_screen(corner(i)), to_screen(corner(j))) {
                    painter.line_segment([a, c], stroke);
                }
            }
        }
        // The name over the box's top-left corner on screen.
        let top = (0..8)
            .filter_map(|i| to_screen(corner(i)))
            .min_by(|a, b| (a.y + 0.25 * a.x).total_cmp(&(b.y + 0.25 * b.x)));
        if let Some(top) = top.filter(|_| !name.is_empty()) {
            painter.text(
                top + egui::vec2(0.0, -4.0),
                egui::Align2::LEFT_BOTTOM,
                name,
                FontId::monospace(11.0),
                colour,
            );
        }
    }
}
