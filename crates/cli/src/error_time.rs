//! `lightmesh experiment error-time`: how close each method comes to the
//! soft-shadow ground truth, against how long it takes.
//!
//! For every scene, a converged reference (the reference method at
//! `--truth-samples` light samples and `--truth-spp` camera samples) is
//! rendered once (or read from `--truths`); then RRTA, LMM and LMM1 at each
//! `--spp`, and the reference method at each `--light-samples` and `--spp`,
//! are rendered (the fastest of `--repeat`, interleaved) and compared with it:
//! RMSE in 8-bit sRGB and FLIP. The table (`error-time.md`, `.csv`) and the
//! plot of error against time with the Pareto front (`error-time.svg`) say
//! which method gives the most truth per second.
//!
//! ```text
//! lightmesh experiment error-time -o study/                  # base, many, leaves, street-crop
//! lightmesh experiment error-time --scenes many --spp 4 --light-samples 4 --repeat 5
//! ```

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use lightmesh_core::integrator::render_with;
use lightmesh_core::prelude::*;
use lightmesh_metrics::{Image, compare_films};

use crate::{CliError, input, output};

#[derive(Args)]
pub struct ErrorTimeArgs {
    /// Scenes, comma-separated: scene files or built-ins; `street-crop` is the
    /// centre 320x240 of the built-in street's 640x480 view (64 lamps).
    #[arg(long, default_value = "base,many,leaves,street-crop")]
    scenes: String,
    /// Light samples of the reference method, comma-separated.
    #[arg(long, default_value = "1,2,4,8,16")]
    light_samples: String,
    /// Camera samples per pixel of every method, comma-separated squares.
    #[arg(long, default_value = "1,16")]
    spp: String,
    /// Light samples of the converged reference.
    #[arg(long, default_value_t = 256)]
    truth_samples: u32,
    /// Camera samples per pixel of the converged reference.
    #[arg(long, default_value_t = 16)]
    truth_spp: u32,
    /// A folder of converged references, read where there and written where not
    /// (named SCENE-WxH-SAMPLESxSPP.exr; default: OUTPUT/truth).
    #[arg(long, value_name = "DIR")]
    truths: Option<PathBuf>,
    /// Image width for every scene (the height follows its aspect ratio;
    /// default: each scene's own).
    #[arg(long)]
    width: Option<u32>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Renders per method and configuration; the fastest counts.
    #[arg(long, default_value_t = 1)]
    repeat: u32,
    /// Folder for error-time.md, error-time.csv and error-time.svg (created if
    /// missing).
    #[arg(short, long, value_name = "DIR", default_value = "error-time")]
    output: PathBuf,
    #[command(flatten)]
    load: crate::LoadArgs,
    /// No table on stdout (the files are still written).
    #[arg(short, long)]
    quiet: bool,
    /// Also write every render to OUTPUT/images/SCENE-METHOD-SPP.exr, to
    /// look at where the error is (`lightmesh diff --heatmap`).
    #[arg(long)]
    images: bool,
    /// `--device gpu` renders every method on the GPU (one sample per pixel, so `--spp 1`;
    /// each render the fastest of `--repeat` frames after an untimed one, which compiles
    /// its pipelines). The converged reference stays the CPU's.
    #[command(flatten)]
    gpu: crate::args::GpuArgs,
}

/// One render measured against the truth.
struct Row {
    scene: String,
    method: &'static str,
    /// Light samples (reference method) or 0.
    samples: u32,
    spp: u32,
    seconds: f64,
    rmse: f64,
    flip: f64,
}

impl Row {
    fn label(&self) -> String {
        if self.method == "reference" {
            format!("reference {}x{}", self.samples, self.spp)
        } else {
            format!("{} {}", self.method, self.spp)
        }
    }
}

fn parse_list(s: &str, what: &str) -> Result<Vec<u32>, CliError> {
    let v: Result<Vec<u32>, _> = s.split(',').map(|x| x.trim().parse::<u32>()).collect();
    match v {
        Ok(v) if !v.is_empty() && v.iter().all(|&x| x > 0) => Ok(v),
        _ => Err(input(format!(
            "--{what}: {s:?} is not a comma-separated list of positive numbers"
        ))),
    }
}

/// The scene named `name`: a file or a built-in, or `street-crop`.
fn scene(args: &ErrorTimeArgs, name: &str) -> Result<Scene, CliError> {
    if name == "street-crop" {
        let mut s = args.load.load("street", args.quiet)?.scene;
        // The centre quarter of the 640x480 view, pixel for pixel.
        let t = (s.camera.hfov_deg.to_radians() * 0.5).tan() * 0.5;
        s.camera.hfov_deg = (2.0 * t.atan()).to_degrees();
        s.camera.width = 320;
        s.camera.height = 240;
        s.name = "street-crop".into();
        return Ok(s);
    }
    let mut s = args.load.load(name, args.quiet)?.scene;
    if s.name.is_empty() {
        s.name = name.into();
    }
    Ok(s)
}

/// `scene` at `--width`, checked.
fn sized(args: &ErrorTimeArgs, mut s: Scene) -> Result<Scene, CliError> {
    if let Some(w) = args.width {
        let h = (w as u64 * s.camera.height as u64)
            .div_ceil(s.camera.width as u64)
            .max(1);
        s.camera.width = w;
        s.camera.height = h.min(u32::MAX as u64) as u32;
    }
    s.validate()
        .map_err(|e| input(format!("{}: {e}", s.name)))?;
    Ok(s)
}

/// Renders `scene` with `method` on the GPU, the fastest of `repeat`
/// frames after one untimed frame (which compiles the pipelines).
fn render_gpu(
    args: &ErrorTimeArgs,
    scene: &Scene,
    method: Method,
    repeat: u32,
) -> Result<(Film, f64), CliError> {
    let settings = RenderSettings::new(method, 1);
    let mut renderer = args.gpu.renderer(scene, &settings, &scene.name)?;
    let mut frame = || {
        renderer
            .render(scene)
            .map_err(|e| CliError::Other(anyhow::anyhow!("{}: {e}", scene.name)))
    };
    frame()?;
    let mut best: Option<(Film, f64)> = None;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let (film, _) = frame()?;
        let s = t.elapsed().as_secs_f64();
        if best.as_ref().is_none_or(|b| s < b.1) {
            best = Some((film, s));
        }
    }
    Ok(best.expect("at least one render"))
}

/// Renders `scene` with `method` at `spp`, the fastest of `repeat`.
fn render(
    scene: &Scene,
    accel: &SceneAccel,
    method: Method,
    spp: u32,
    repeat: u32,
) -> Result<(Film, f64), CliError> {
    let settings = RenderSettings::new(method, spp);
    let mut best: Option<(Film, f64)> = None;
    for _ in 0..repeat.max(1) {
        // A fresh mesh each time: its masks are part of the method's cost.
        let mesh = if method.uses_mesh() {
            Some(LightMesh::for_scene(scene).map_err(|e| input(format!("{}: {e}", scene.name)))?)
        } else {
            None
        };
        let t = Instant::now();
        let options = RenderOptions::with_mesh(mesh.as_ref());
        let film = render_with(scene, accel, &settings, options)
            .map_err(|e| input(format!("{}: {e}", scene.name)))?
            .film;
        let s = t.elapsed().as_secs_f64();
        if best.as_ref().is_none_or(|b| s < b.1) {
            best = Some((film, s));
        }
    }
    Ok(best.expect("at least one render"))
}

pub fn run(args: ErrorTimeArgs) -> Result<(), CliError> {
    let samples = parse_list(&args.light_samples, "light-samples")?;
    let spps = parse_list(&args.spp, "spp")?;
    for &n in spps.iter().chain([&args.truth_spp]) {
        let s = (n as f64).sqrt().round() as u32;
        if s * s != n || s > 64 {
            return Err(input(format!(
                "--spp: {n} is not a square number of samples in 1..=4096"
            )));
        }
    }
    let on_gpu = args.gpu.on_gpu();
    args.gpu.warn_unused();
    if on_gpu && spps.iter().any(|&n| n != 1) {
        return Err(input(
            "--spp: --device gpu traces one ray per pixel centre: give --spp 1",
        ));
    }
    if args.repeat == 0 || args.repeat > 1000 {
        return Err(input(format!(
            "--repeat: {} is not in 1..=1000",
            args.repeat
        )));
    }
    let names: Vec<&str> = args.scenes.split(',').map(str::trim).collect();
    let scenes = names
        .iter()
        .map(|n| scene(&args, n).and_then(|s| sized(&args, s)))
        .collect::<Result<Vec<_>, _>>()?;
    let dir = &args.output;
    std::fs::create_dir_all(dir).map_err(|e| input(format!("{}: {e}", dir.display())))?;
    let truths = args.truths.clone().unwrap_or_else(|| dir.join("truth"));
    std::fs::create_dir_all(&truths).map_err(|e| input(format!("{}: {e}", truths.display())))?;
    let pool = crate::thread_pool(args.threads)?;
    let threads = pool.current_num_threads();
    let mut rows = Vec::new();
    for s in &scenes {
        let accel = pool.install(|| SceneAccel::build(s));
        let truth_path = truths.join(format!(
            "{}-{}x{}-{}x{}.exr",
            s.name, s.camera.width, s.camera.height, args.truth_samples, args.truth_spp
        ));
        let truth = if truth_path.exists() {
            film_of(output::read_image(&truth_path).map_err(input)?)
        } else {
            if !args.quiet {
                eprintln!(
                    "{}: rendering the converged reference ({})",
                    s.name,
                    truth_path.display()
                );
            }
            let (film, _) = pool.install(|| {
                render(
                    s,
                    &accel,
                    Method::Reference {
                        samples: args.truth_samples,
                    },
                    args.truth_spp,
                    1,
                )
            })?;
            output::write_image(&film, &truth_path)?;
            film
        };
        let mut configs: Vec<(Method, u32)> = Vec::new();
        for &spp in &spps {
            configs.extend([(Method::Rrta, spp), (Method::Lmm, spp), (Method::Lmm1, spp)]);
            configs.extend(
                samples
                    .iter()
                    .map(|&n| (Method::Reference { samples: n }, spp)),
            );
        }
        for (method, spp) in configs {
            let (film, seconds) = if on_gpu {
                render_gpu(&args, s, method, args.repeat)?
            } else {
                pool.install(|| render(s, &accel, method, spp, args.repeat))?
            };
            let c = compare_films(&truth, &film).map_err(|e| input(e.to_string()))?;
            if args.images {
                let name = match method {
                    Method::Reference { samples } => format!("reference{samples}"),
                    _ => method.name().to_string(),
                };
                let images = dir.join("images");
                std::fs::create_dir_all(&images)
                    .map_err(|e| input(format!("{}: {e}", images.display())))?;
                output::write_image(&film, &images.join(format!("{}-{name}-{spp}.exr", s.name)))?;
            }
            let row = Row {
                scene: s.name.clone(),
                method: method.name(),
                samples: match method {
                    Method::Reference { samples } => samples,
                    _ => 0,
                },
                spp,
                seconds,
                rmse: c.metrics.rmse_srgb8,
                flip: c.metrics.flip,
            };
            if !args.quiet {
                eprintln!(
                    "{}: {:<18} {:8.3} s  RMSE {:7.4}  FLIP {:.5}",
                    row.scene,
                    row.label(),
                    row.seconds,
                    row.rmse,
                    row.flip
                );
            }
            rows.push(row);
        }
    }
    let device = if on_gpu {
        "the GPU (the reference: the CPU's)".to_string()
    } else {
        format!("{threads} threads")
    };
    let md = markdown(&rows, &args, &device);
    output::write_text(&dir.join("error-time.md"), &md)?;
    output::write_text(&dir.join("error-time.csv"), &csv(&rows))?;
    let plot = svg(&rows, &device).map_err(|e| CliError::Other(anyhow::anyhow!("{e}")))?;
    output::write_text(&dir.join("error-time.svg"), &plot)?;
    if !args.quiet {
        print!("{md}");
    }
    Ok(())
}

fn film_of(image: Image) -> Film {
    let mut film = Film::new(image.width, image.height);
    film.pixels = image.linear;
    film
}

/// Whether `r` is on the Pareto front of its scene: no other render is both
/// faster and closer (RMSE).
fn on_front(r: &Row, rows: &[Row]) -> bool {
    !rows.iter().any(|o| {
        o.scene == r.scene
            && o.seconds <= r.seconds
            && o.rmse <= r.rmse
            && (o.seconds < r.seconds || o.rmse < r.rmse)
    })
}

fn markdown(rows: &[Row], args: &ErrorTimeArgs, device: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Error against the converged reference ({} light samples x {} spp), render time \
         (fastest of {}, {device}); * marks the Pareto front (no render both faster and closer).\n",
        args.truth_samples, args.truth_spp, args.repeat
    );
    let _ = writeln!(
        s,
        "| scene | method | seconds | RMSE sRGB8 | FLIP | front |"
    );
    let _ = writeln!(s, "|---|---|---:|---:|---:|:---:|");
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {:.3} | {:.3} | {:.4} | {} |",
            r.scene,
            r.label(),
            r.seconds,
            r.rmse,
            r.flip,
            if on_front(r, rows) { "*" } else { "" }
        );
    }
    s
}

fn csv(rows: &[Row]) -> String {
    let mut s = String::from("scene,method,light_samples,spp,seconds,rmse_srgb8,flip,pareto\n");
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{:.6},{:.6},{:.6},{}",
            r.scene,
            r.method,
            r.samples,
            r.spp,
            r.seconds,
            r.rmse,
            r.flip,
            on_front(r, rows) as u8
        );
    }
    s
}

/// One panel per scene: RMSE against time, both on log scales; the reference
/// method's light-sample ladder as a line per spp, the other methods as
/// points, the Pareto front dashed.
fn svg(rows: &[Row], device: &str) -> Result<String, Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let mut scenes: Vec<&str> = Vec::new();
    for r in rows {
        if !scenes.contains(&r.scene.as_str()) {
            scenes.push(&r.scene);
        }
    }
    let cols = scenes.len().clamp(1, 2);
    let lines = scenes.len().div_ceil(cols).max(1);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (700 * cols as u32, 460 * lines as u32))
            .into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!(
                "RMSE (8-bit sRGB) against the converged reference, against render time ({device}); dashed: Pareto front"
            ),
            ("sans-serif", 17),
        )?;
        let panels = root.split_evenly((lines, cols));
        let colour = |m: &str| match m {
            "rrta" => RGBColor(90, 90, 90),
            "lmm" => RGBColor(200, 40, 40),
            "lmm1" => RGBColor(230, 140, 20),
            _ => RGBColor(40, 90, 200),
        };
        for (panel, scene) in panels.iter().zip(&scenes) {
            let mine: Vec<&Row> = rows.iter().filter(|r| r.scene == *scene).collect();
            let (t0, t1) = mine.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
                (a.min(r.seconds), b.max(r.seconds))
            });
            let (e0, e1) = mine.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
                (a.min(r.rmse), b.max(r.rmse))
            });
            let (t0, t1) = (t0.max(1e-4) / 1.5, t1.max(1e-4) * 1.5);
            let (e0, e1) = (e0.max(1e-3) / 1.3, e1.max(1e-3) * 1.3);
            let mut chart = ChartBuilder::on(panel)
                .caption(*scene, ("sans-serif", 16))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(55)
                .build_cartesian_2d((t0..t1).log_scale(), (e0..e1).log_scale())?;
            chart
                .configure_mesh()
                .x_desc("seconds (log)")
                .y_desc("RMSE (log)")
                .x_label_formatter(&|x| format!("{x:.2}"))
                .y_labels(12)
                .y_label_formatter(&|y| format!("{y:.2}"))
                .draw()?;
            let mut spps: Vec<u32> = mine.iter().map(|r| r.spp).collect();
            spps.sort_unstable();
            spps.dedup();
            for spp in &spps {
                let ladder: Vec<&&Row> = mine
                    .iter()
                    .filter(|r| r.method == "reference" && r.spp == *spp)
                    .collect();
                let (n0, n1) = ladder.iter().fold((u32::MAX, 0), |(a, b), r| {
                    (a.min(r.samples), b.max(r.samples))
                });
                let ladder = ladder.iter().map(|r| (r.seconds, r.rmse));
                chart
                    .draw_series(LineSeries::new(ladder, colour("reference").stroke_width(2)))?
                    .label(format!("reference, {n0}..{n1} light samples, {spp} spp"))
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 18, y)], colour("reference"))
                    });
            }
            for r in &mine {
                let c = colour(r.method);
                // LMM1 often lands on LMM: its label goes below the point.
                let dy = if r.method == "lmm1" { 4 } else { -14 };
                chart.draw_series([EmptyElement::at((r.seconds, r.rmse))
                    + Circle::new((0, 0), 4, c.filled())
                    + Text::new(r.label(), (6, dy), ("sans-serif", 11).into_font().color(&c))])?;
            }
            let mut front: Vec<(f64, f64)> = mine
                .iter()
                .filter(|r| on_front(r, rows))
                .map(|r| (r.seconds, r.rmse))
                .collect();
            front.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart.draw_series(DashedLineSeries::new(front, 6, 4, BLACK.stroke_width(1)))?;
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerLeft)
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()?;
        }
        root.present()?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(method: &'static str, seconds: f64, rmse: f64) -> Row {
        Row {
            scene: "s".into(),
            method,
            samples: 4,
            spp: 1,
            seconds,
            rmse,
            flip: 0.0,
        }
    }

    #[test]
    fn the_front_keeps_what_nothing_beats() {
        let rows = vec![
            row("rrta", 1.0, 3.0),
            row("lmm", 2.0, 1.0),
            row("reference", 3.0, 2.0),
            row("reference", 4.0, 0.5),
        ];
        let front: Vec<bool> = rows.iter().map(|r| on_front(r, &rows)).collect();
        assert_eq!(front, [true, true, false, true]);
        assert_eq!(rows[2].label(), "reference 4x1");
        assert_eq!(rows[1].label(), "lmm 1");
    }

    #[test]
    fn lists_are_checked() {
        assert!(matches!(parse_list("1, 2,16", "spp"), Ok(v) if v == [1, 2, 16]));
        assert!(parse_list("1,x", "spp").is_err());
        assert!(parse_list("0", "spp").is_err());
        assert!(parse_list("", "spp").is_err());
    }
}
