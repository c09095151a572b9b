//! `lightmesh compare SCENE -o DIR`: renders a scene with several methods,
//! measures each against the reference method, and writes a self-contained
//! HTML report (images side by side, FLIP heatmaps, enlarged crops of the
//! region where soft and sharp shadows differ most, a table and bar charts).
//! The report references only files in DIR, so it opens offline.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use lightmesh_core::prelude::*;
use lightmesh_metrics::{Image, Metrics};

use crate::{CliError, MeshArgs, input, output, resolution, thread_pool};

#[derive(Args)]
pub struct CompareArgs {
    /// A scene file or the name of a built-in scene.
    scene: String,
    #[command(flatten)]
    load: crate::LoadArgs,
    /// The folder to write the report into (created if missing).
    #[arg(short, long, default_value = "compare")]
    output: PathBuf,
    /// Methods to render, comma-separated; the reference is always rendered.
    #[arg(long, default_value = "rrta,lmm1,lmm,reference")]
    methods: String,
    /// Image width in pixels (default: the scene's; with only --width, the height keeps the aspect ratio).
    #[arg(long)]
    width: Option<u32>,
    /// Image height in pixels (default: the scene's; with only --height, the width keeps the aspect ratio).
    #[arg(long)]
    height: Option<u32>,
    /// Samples per light and shading point of the reference (a square number).
    #[arg(long, default_value_t = lightmesh_core::integrator::DEFAULT_LIGHT_SAMPLES)]
    light_samples: u32,
    /// Radius of every light's sphere, for the reference and the adaptive light mesh
    /// alike (default: each light's own, else the scene's soft_light_radius, else the
    /// median object size / 16).
    #[arg(long, allow_negative_numbers = true)]
    light_radius: Option<f32>,
    #[command(flatten)]
    mesh: MeshArgs,
    /// Worker threads (default: all cores). The images are the same for any count.
    #[arg(long)]
    threads: Option<usize>,
    /// Sweep light mesh parameters for the light mesh methods among
    /// --methods: `--sweep mesh-k=1.5,2,3 mesh-step=0.05,0.1` renders every
    /// combination and charts its error against its time.
    #[arg(long, num_args = 1.., value_name = "PARAM=V1,V2,...")]
    sweep: Vec<String>,
    /// Also run the cost-model experiment on this scene (lights 1 to 64 at
    /// the report's resolution) and show its plot in the report.
    #[arg(long)]
    cost_model: bool,
    /// No progress bar and no notes (warnings and errors are still printed).
    #[arg(short, long)]
    quiet: bool,
    #[command(flatten)]
    gpu: crate::args::GpuArgs,
}

/// A light mesh parameter a sweep varies.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Param {
    Step,
    K,
    Penumbra,
}

impl Param {
    fn name(self) -> &'static str {
        match self {
            Param::Step => "mesh-step",
            Param::K => "mesh-k",
            Param::Penumbra => "penumbra",
        }
    }
}

fn parse_sweep(items: &[String]) -> Result<Vec<(Param, Vec<f32>)>, String> {
    let mut out: Vec<(Param, Vec<f32>)> = Vec::new();
    for item in items {
        let (key, values) = item.split_once('=').ok_or_else(|| {
            format!("{item}: write PARAM=V1,V2,... (mesh-k, mesh-step or penumbra)")
        })?;
        let param = match key {
            "mesh-step" => Param::Step,
            "mesh-k" => Param::K,
            "penumbra" => Param::Penumbra,
            _ => {
                return Err(format!(
                    "{key}: not a sweepable parameter (mesh-k, mesh-step or penumbra)"
                ));
            }
        };
        if out.iter().any(|(p, _)| *p == param) {
            return Err(format!("{key} is swept twice"));
        }
        let values = values
            .split(',')
            .map(|v| {
                let x: f32 = v
                    .trim()
                    .parse()
                    .map_err(|_| format!("{key}: {v:?} is not a number"))?;
                if x.is_finite() && x > 0.0 {
                    Ok(x)
                } else {
                    Err(format!("{key}: {v} is not a positive finite number"))
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        out.push((param, values));
    }
    if out.iter().any(|(p, _)| *p == Param::Step) && out.iter().any(|(p, _)| *p == Param::Penumbra)
    {
        return Err("sweep mesh-step or penumbra, not both".into());
    }
    let combos: usize = out.iter().map(|(_, v)| v.len()).product();
    if combos > 256 {
        return Err(format!("{combos} combinations; at most 256"));
    }
    Ok(out)
}

/// Every combination of the swept values, as (parameter, value) lists.
fn combinations(sweep: &[(Param, Vec<f32>)]) -> Vec<Vec<(Param, f32)>> {
    let mut all: Vec<Vec<(Param, f32)>> = vec![Vec::new()];
    for (p, values) in sweep {
        all = all
            .into_iter()
            .flat_map(|c| {
                values.iter().map(move |&v| {
                    let mut c = c.clone();
                    c.push((*p, v));
                    c
                })
            })
            .collect();
    }
    all
}

/// One swept render, measured.
struct SweepPoint {
    method: Method,
    label: String,
    seconds: f64,
    flip: f64,
    rmse: f64,
}

/// One method's render and its measurements.
struct Run {
    method: Method,
    seconds: f64,
    counts: RayCounts,
    lmm: LmmStats,
    film: Film,
    metrics: Option<Metrics>,
    heatmap: Option<Vec<u8>>,
}

fn parse_methods(list: &str, samples: u32) -> Result<Vec<Method>, String> {
    let mut out: Vec<Method> = Vec::new();
    for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let m = match name.parse::<Method>()? {
            Method::Reference { .. } => Method::Reference { samples },
            m => m,
        };
        if !out.contains(&m) {
            out.push(m);
        }
    }
    // The reference is what everything is measured against: last.
    out.retain(|m| !matches!(m, Method::Reference { .. }));
    out.push(Method::Reference { samples });
    Ok(out)
}

impl CompareArgs {
    /// Whether `--device gpu` was asked for.
    pub(crate) fn on_gpu(&self) -> bool {
        self.gpu.on_gpu()
    }
}

pub fn run(args: CompareArgs) -> Result<(), CliError> {
    let methods = parse_methods(&args.methods, args.light_samples)
        .map_err(|e| input(format!("--methods: {e}")))?;
    let sweep = parse_sweep(&args.sweep).map_err(|e| input(format!("--sweep: {e}")))?;
    let pool = thread_pool(args.threads)?;
    let mut scene = args.load.load(&args.scene, args.quiet)?.scene;
    args.mesh.apply(&mut scene).map_err(input)?;
    // As `render --method lmm` has it (every method here shares the scene).
    crate::apply_light_radius(&mut scene, args.light_radius, &args.mesh, true)?;
    let (width, height) = resolution(&scene, args.width, args.height)?;
    scene.camera.width = width;
    scene.camera.height = height;
    scene
        .validate()
        .map_err(|e| input(format!("{}: {e}", args.scene)))?;
    std::fs::create_dir_all(&args.output)
        .map_err(|e| input(format!("{}: {e}", args.output.display())))?;

    let on_gpu = args.gpu.on_gpu();
    args.gpu.warn_unused();
    if on_gpu && args.cost_model {
        return Err(input(
            "--cost-model runs on the CPU only: leave out --device gpu",
        ));
    }
    let accel = pool.install(|| SceneAccel::build(&scene));
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(methods.len() as u64 + 1).with_style(
            ProgressStyle::with_template("{spinner} comparing [{bar:30}] {pos}/{len} {msg}")
                .expect("valid template")
                .progress_chars("=> "),
        )
    };
    let mut runs = Vec::new();
    // The GPU's renderers, kept for the sweep.
    let mut renderers: Vec<(Method, lightmesh_gpu::GpuRenderer)> = Vec::new();
    for &method in &methods {
        bar.set_message(method.name());
        let settings = RenderSettings::new(method, 1);
        settings
            .validate()
            .map_err(|e| input(format!("--{}: {}", e.path, e.message)))?;
        if on_gpu {
            // The GPU's: the second of two frames timed (the first compiles
            // the pipelines it needs); no ray counts.
            let mut renderer = args.gpu.renderer(&scene, &settings, &args.scene)?;
            let (film, seconds) = gpu_timed(&mut renderer, &scene)
                .map_err(|e| CliError::Other(anyhow::anyhow!("{e}")))?;
            renderers.push((method, renderer));
            runs.push(Run {
                method,
                seconds,
                counts: RayCounts::default(),
                lmm: Default::default(),
                film,
                metrics: None,
                heatmap: None,
            });
            bar.inc(1);
            continue;
        }
        let t = Instant::now();
        let RenderOutput {
            film,
            rays: counts,
            lmm,
        } = pool
            .install(|| {
                let mesh = method
                    .uses_mesh()
                    .then(|| LightMesh::for_scene(&scene))
                    .transpose()?;
                let options = RenderOptions::with_mesh(mesh.as_ref());
                render_with(&scene, &accel, &settings, options)
            })
            .map_err(|e| input(format!("{}: {e}", args.scene)))?;
        runs.push(Run {
            method,
            seconds: t.elapsed().as_secs_f64(),
            counts,
            lmm,
            film,
            metrics: None,
            heatmap: None,
        });
        bar.inc(1);
    }
    bar.set_message("metrics");
    let reference = Image::from_film(&runs.last().expect("the reference").film);
    for run in &mut runs {
        let c = lightmesh_metrics::compare(&reference, &Image::from_film(&run.film))
            .map_err(|e| CliError::Other(e.into()))?;
        run.metrics = Some(c.metrics);
        run.heatmap = Some(c.heatmap_rgb8());
    }
    bar.inc(1);
    let mut points = Vec::new();
    if !sweep.is_empty() {
        let combos = combinations(&sweep);
        let mesh_methods: Vec<Method> = methods.iter().copied().filter(|m| m.uses_mesh()).collect();
        bar.inc_length((combos.len() * mesh_methods.len()) as u64);
        for combo in &combos {
            let mut swept = scene.clone();
            for &(p, v) in combo {
                let m = &mut swept.light_mesh;
                match p {
                    Param::Step => (m.step, m.penumbra) = (Some(v), None),
                    Param::Penumbra => (m.penumbra, m.step) = (Some(v), None),
                    Param::K => m.k = Some(v),
                }
            }
            let label = combo
                .iter()
                .map(|(p, v)| format!("{}={v}", p.name()))
                .collect::<Vec<_>>()
                .join(" ");
            for &method in &mesh_methods {
                bar.set_message(format!("{} {label}", method.name()));
                let settings = RenderSettings::new(method, 1);
                let gpu = renderers.iter_mut().find(|(m, _)| *m == method);
                let (film, seconds) = match gpu {
                    // The GPU lays its mesh out from the swept scene's settings.
                    Some((_, renderer)) => gpu_timed(renderer, &swept)
                        .map_err(|e| input(format!("--sweep {label}: {e}")))?,
                    None => {
                        let t = Instant::now();
                        let film = pool
                            .install(|| {
                                let mesh = LightMesh::for_scene(&swept)?;
                                let options = RenderOptions::with_mesh(Some(&mesh));
                                render_with(&swept, &accel, &settings, options)
                            })
                            .map_err(|e| input(format!("--sweep {label}: {e}")))?
                            .film;
                        (film, t.elapsed().as_secs_f64())
                    }
                };
                let m = lightmesh_metrics::compare(&reference, &Image::from_film(&film))
                    .map_err(|e| CliError::Other(e.into()))?
                    .metrics;
                points.push(SweepPoint {
                    method,
                    label: label.clone(),
                    seconds,
                    flip: m.flip,
                    rmse: m.rmse_linear,
                });
                bar.inc(1);
            }
        }
    }
    bar.finish_and_clear();

    let crop = penumbra_window(&runs, width, height);
    let dir = &args.output;
    for run in &runs {
        let name = run.method.name();
        output::write_image(&run.film, &dir.join(format!("{name}.png")))?;
        output::write_png(
            &dir.join(format!("{name}-flip.png")),
            width,
            height,
            run.heatmap.clone().expect("measured"),
        )?;
        let (cw, ch, rgb) = enlarged(&run.film.to_srgb8(), width, crop, 3);
        output::write_png(&dir.join(format!("{name}-crop.png")), cw, ch, rgb)?;
    }
    if args.cost_model {
        let mut words: Vec<String> = [
            "--scene",
            &args.scene,
            "--lights",
            "1,4,16,64",
            "--repeat",
            "1",
            "--quiet",
        ]
        .iter()
        .map(|w| w.to_string())
        .collect();
        words.extend(["--resolutions".into(), format!("{width}x{height}")]);
        words.extend(["-o".into(), dir.display().to_string()]);
        if let Some(t) = args.threads {
            words.extend(["--threads".into(), t.to_string()]);
        }
        crate::experiment::cost_model_with(&words)?;
    }
    let mut html = report(&scene.name, width, height, crop, &runs, &points);
    if args.cost_model {
        html = html.replace(
            "</body></html>",
            "<h2>Cost model</h2><p>The light count swept at this resolution by \
             <code>lightmesh experiment cost-model</code> (table: \
             <a href=\"cost-model.md\">cost-model.md</a>, data: \
             <a href=\"cost-model.csv\">cost-model.csv</a>).</p>\
             <img src=\"cost-model.svg\" alt=\"cost model plot\"></body></html>",
        );
    }
    let index = dir.join("index.html");
    output::write_text(&index, &html)?;
    if !args.quiet {
        for run in &runs {
            let m = run.metrics.expect("measured");
            println!(
                "{:<10} {:>8.3} s   FLIP {:.5}   SSIM {:.5}   RMSE {:.6}",
                run.method.name(),
                run.seconds,
                m.flip,
                m.ssim,
                m.rmse_linear
            );
        }
        println!("wrote {}", index.display());
    }
    Ok(())
}

/// The window (x, y, w, h), a quarter of the image's size each way, where the
/// reference differs most from the first method (usually RRTA's sharp
/// shadows): the penumbrae the report enlarges.
fn penumbra_window(runs: &[Run], width: u32, height: u32) -> (u32, u32, u32, u32) {
    let (w, h) = (width as usize, height as usize);
    let (cw, ch) = ((w / 4).max(1), (h / 4).max(1));
    let a = &runs.first().expect("a method").film.pixels;
    let b = &runs.last().expect("the reference").film.pixels;
    // Summed-area table of the luminance difference.
    let mut sat = vec![0f64; (w + 1) * (h + 1)];
    for y in 0..h {
        let mut row = 0.0;
        for x in 0..w {
            let d = a[y * w + x] - b[y * w + x];
            row += (d.x.abs() + d.y.abs() + d.z.abs()) as f64;
            sat[(y + 1) * (w + 1) + x + 1] = sat[y * (w + 1) + x + 1] + row;
        }
    }
    let sum = |x: usize, y: usize| {
        let at = |x: usize, y: usize| sat[y * (w + 1) + x];
        at(x + cw, y + ch) - at(x, y + ch) - at(x + cw, y) + at(x, y)
    };
    let mut best = (0, 0, -1.0);
    for y in (0..=h - ch).step_by((ch / 4).max(1)) {
        for x in (0..=w - cw).step_by((cw / 4).max(1)) {
            let s = sum(x, y);
            if s > best.2 {
                best = (x, y, s);
            }
        }
    }
    (best.0 as u32, best.1 as u32, cw as u32, ch as u32)
}

/// The crop `(x, y, w, h)` of RGB rows of width `width`, scaled `k` times
/// with nearest-neighbour pixels (so that penumbra steps stay visible).
fn enlarged(rgb: &[u8], width: u32, crop: (u32, u32, u32, u32), k: u32) -> (u32, u32, Vec<u8>) {
    let (x0, y0, cw, ch) = crop;
    let mut out = Vec::with_capacity((cw * ch * k * k * 3) as usize);
    for y in 0..ch * k {
        for x in 0..cw * k {
            let (sx, sy) = (x0 + x / k, y0 + y / k);
            let i = ((sy * width + sx) * 3) as usize;
            out.extend_from_slice(&rgb[i..i + 3]);
        }
    }
    (cw * k, ch * k, out)
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Horizontal bars, one per run, as inline SVG.
fn bars(title: &str, values: &[(String, f64)], unit: &str) -> String {
    let max = values.iter().map(|v| v.1).fold(0.0, f64::max).max(1e-12);
    let (w, row) = (520.0, 26.0);
    let h = row * values.len() as f64 + 30.0;
    let mut s = format!(
        "<figure><figcaption>{}</figcaption><svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" role=\"img\">",
        esc(title)
    );
    for (i, (name, v)) in values.iter().enumerate() {
        let y = 10.0 + row * i as f64;
        let len = (w - 230.0) * v / max;
        let _ = write!(
            s,
            "<text x=\"0\" y=\"{:.1}\" font-size=\"13\">{}</text><rect x=\"90\" y=\"{:.1}\" width=\"{len:.1}\" height=\"18\" fill=\"#4a7fb0\"/><text x=\"{:.1}\" y=\"{:.1}\" font-size=\"12\">{v:.4} {unit}</text>",
            y + 14.0,
            esc(name),
            y,
            96.0 + len,
            y + 14.0
        );
    }
    s.push_str("</svg></figure>");
    s
}

/// Error against time, one point per swept render, as inline SVG.
fn scatter(points: &[SweepPoint]) -> String {
    let (w, h, m) = (640.0, 400.0, 60.0);
    let tmax = points
        .iter()
        .map(|p| p.seconds)
        .fold(0.0, f64::max)
        .max(1e-9)
        * 1.05;
    let fmax = points.iter().map(|p| p.flip).fold(0.0, f64::max).max(1e-9) * 1.05;
    let x = |t: f64| m + (w - 2.0 * m) * t / tmax;
    let y = |f: f64| h - m - (h - 2.0 * m) * f / fmax;
    let mut s = format!(
        "<figure><figcaption>FLIP against render time, one point per setting</figcaption>\
         <svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" role=\"img\">\
         <line x1=\"{m}\" y1=\"{0}\" x2=\"{1}\" y2=\"{0}\" stroke=\"black\"/>\
         <line x1=\"{m}\" y1=\"{m}\" x2=\"{m}\" y2=\"{0}\" stroke=\"black\"/>\
         <text x=\"{2}\" y=\"{3}\" font-size=\"12\">time s (max {tmax:.3})</text>\
         <text x=\"4\" y=\"{4}\" font-size=\"12\">FLIP (max {fmax:.4})</text>",
        h - m,
        w - m,
        w / 2.0 - 40.0,
        h - m / 3.0,
        m - 20.0
    );
    for p in points {
        let colour = if p.method == Method::Lmm {
            "#c0392b"
        } else {
            "#2e86c1"
        };
        let _ = write!(
            s,
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"{colour}\"><title>{} {}: {:.3} s, FLIP {:.5}</title></circle>\
             <text x=\"{:.1}\" y=\"{:.1}\" font-size=\"10\">{} {}</text>",
            x(p.seconds),
            y(p.flip),
            p.method.name(),
            esc(&p.label),
            p.seconds,
            p.flip,
            x(p.seconds) + 6.0,
            y(p.flip) - 4.0,
            p.method.name(),
            esc(&p.label)
        );
    }
    s.push_str("</svg></figure>");
    s
}

fn report(
    scene: &str,
    width: u32,
    height: u32,
    crop: (u32, u32, u32, u32),
    runs: &[Run],
    points: &[SweepPoint],
) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>lightmesh: {0}</title>\
         <style>body{{font-family:sans-serif;margin:2em;background:#fafafa}}table{{border-collapse:collapse}}\
         td,th{{border:1px solid #bbb;padding:4px 8px;text-align:right}}th{{background:#eee}}\
         .grid{{display:flex;flex-wrap:wrap;gap:12px}}figure{{margin:0}}.grid figure{{flex:0 1 calc(50% - 12px);min-width:200px}}img{{display:block;width:100%;image-rendering:pixelated}}\
         figcaption{{font-size:14px;margin:4px 0}}</style></head><body>\
         <h1>{0}: methods against the reference</h1>\
         <p>{width}x{height} pixels, 1 sample per pixel. Errors are measured against the \
         <code>reference</code> render (sphere lights integrated by Monte Carlo); FLIP heatmaps: \
         black = equal, yellow = most different.</p>",
        esc(scene)
    );
    h.push_str(
        "<h2>Time and error</h2><table><tr><th>method</th><th>time s</th><th>segments to lights</th>\
         <th>step-3 segments</th><th>N_LM</th><th>RMSE linear</th><th>RMSE sRGB 8</th><th>PSNR dB</th><th>SSIM</th><th>FLIP</th></tr>",
    );
    for r in runs {
        let m = r.metrics.expect("measured");
        let psnr = if m.psnr_srgb8.is_finite() {
            format!("{:.2}", m.psnr_srgb8)
        } else {
            "&infin;".into()
        };
        let n_lm = if r.method.uses_mesh() && r.lmm.mesh.computed > 0 {
            r.lmm.mesh.computed.to_string()
        } else {
            String::new()
        };
        // A GPU run counts no rays.
        let (to_lights, step3) = if r.counts.total() == 0 {
            (String::new(), String::new())
        } else {
            (
                r.counts.to_lights().to_string(),
                r.counts.visibility.to_string(),
            )
        };
        let _ = write!(
            h,
            "<tr><th>{}</th><td>{:.3}</td><td>{to_lights}</td><td>{step3}</td><td>{n_lm}</td><td>{:.6}</td><td>{:.3}</td><td>{psnr}</td><td>{:.5}</td><td>{:.5}</td></tr>",
            r.method.name(),
            r.seconds,
            m.rmse_linear,
            m.rmse_srgb8,
            m.ssim,
            m.flip
        );
    }
    h.push_str("</table><div class=\"grid\">");
    let named = |f: fn(&Run) -> f64| -> Vec<(String, f64)> {
        runs.iter()
            .map(|r| (r.method.name().to_string(), f(r)))
            .collect()
    };
    h.push_str(&bars("Render time", &named(|r| r.seconds), "s"));
    h.push_str(&bars(
        "FLIP against the reference",
        &named(|r| r.metrics.expect("measured").flip),
        "",
    ));
    h.push_str("</div>");
    let section = |h: &mut String, title: &str, suffix: &str, note: &str| {
        let _ = write!(h, "<h2>{title}</h2><p>{note}</p><div class=\"grid\">");
        for r in runs {
            let name = r.method.name();
            let _ = write!(
                h,
                "<figure><figcaption>{name}</figcaption><img src=\"{name}{suffix}.png\" alt=\"{name} {title}\"></figure>"
            );
        }
        h.push_str("</div>");
    };
    section(&mut h, "Images", "", "");
    section(
        &mut h,
        "Penumbra crops",
        "-crop",
        &format!(
            "The {}x{} window at ({}, {}) where the reference differs most from {}, enlarged 3 times.",
            crop.2,
            crop.3,
            crop.0,
            crop.1,
            runs[0].method.name()
        ),
    );
    section(&mut h, "FLIP heatmaps", "-flip", "");
    if !points.is_empty() {
        h.push_str(
            "<h2>Parameter sweep</h2><p>Each light mesh setting rendered and measured against the \
             reference: pick the cheapest setting below the error you need.</p>",
        );
        h.push_str(&scatter(points));
        h.push_str("<table><tr><th>method</th><th>setting</th><th>time s</th><th>FLIP</th><th>RMSE linear</th></tr>");
        for p in points {
            let _ = write!(
                h,
                "<tr><th>{}</th><td>{}</td><td>{:.3}</td><td>{:.5}</td><td>{:.6}</td></tr>",
                p.method.name(),
                esc(&p.label),
                p.seconds,
                p.flip,
                p.rmse
            );
        }
        h.push_str("</table>");
    }
    h.push_str("</body></html>\n");
    h
}

/// A GPU render of `scene` timed as the second of two frames (the first
/// compiles the pipelines it needs and sizes the brick pool).
fn gpu_timed(
    renderer: &mut lightmesh_gpu::GpuRenderer,
    scene: &Scene,
) -> Result<(Film, f64), String> {
    let mut frame = || renderer.render(scene).map_err(|e| e.to_string());
    frame()?;
    let t = Instant::now();
    let (film, _) = frame()?;
    Ok((film, t.elapsed().as_secs_f64()))
}
