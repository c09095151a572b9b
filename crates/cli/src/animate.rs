//! `lightmesh animate`: the frames of an animated scene, one light mesh kept
//! across them (the paper's "Dynamic scenes"), as shardable jobs.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicUsize;
use std::time::Instant;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use lightmesh_core::animation::{Animation, FrameStats, Sequence, Target};
use lightmesh_core::film::Film;
use lightmesh_core::scene::Scene;
use serde::Serialize;

use crate::{CliError, LoadArgs, ShadeArgs, input, output, thread_pool};

#[derive(Args)]
pub struct AnimateArgs {
    /// An animated scene: a native file with `[animation]` or animated imports, an animated
    /// glTF file, or a built-in (`base`, `street`).
    scene: String,
    #[command(flatten)]
    load: LoadArgs,
    /// Frame files: a run of `#` is replaced by the zero-padded frame number
    /// (`frames/frame_####.png`); .png or .exr. Each is written atomically.
    #[arg(short, long, default_value = "frames/frame_####.png")]
    output: String,
    /// Frames to render, `A..B` (inclusive) or one number (default: all).
    #[arg(long)]
    frames: Option<String>,
    /// Frames per second (default: the animation's).
    #[arg(long)]
    fps: Option<f32>,
    /// Render only every N-th frame starting at I (`I/N`, 0 <= I < N), for
    /// one job of a job array per shard.
    #[arg(long)]
    shard: Option<String>,
    /// Render frames whose file exists (default: skip them, so a killed run resumes).
    #[arg(long)]
    overwrite: bool,
    /// Tracks to play, comma-separated from camera, lights, materials, objects (default: all).
    #[arg(long)]
    tracks: Option<String>,
    /// A fresh light mesh every frame (for measuring what reuse saves).
    #[arg(long)]
    from_scratch: bool,
    /// Also write an animated GIF of the range's finished frames (at most 480 pixels wide).
    #[arg(long)]
    preview: Option<PathBuf>,
    #[command(flatten)]
    shade: ShadeArgs,
    #[command(flatten)]
    develop: crate::args::DevelopArgs,
    #[command(flatten)]
    gpu: crate::args::GpuArgs,
    /// Worker threads (default: all cores). The frames are the same for any count.
    #[arg(long)]
    threads: Option<usize>,
    /// Per-frame statistics as JSON.
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Print nothing but warnings and errors (no progress bar, per-frame lines, notes or summary).
    #[arg(short, long)]
    quiet: bool,
}

/// A frame's statistics as the JSON has them.
#[derive(Serialize)]
struct FrameRecord {
    #[serde(flatten)]
    stats: FrameStats,
    write_seconds: f64,
}

#[derive(Serialize)]
struct AnimateStats {
    scene: String,
    method: &'static str,
    width: u32,
    height: u32,
    fps: f32,
    from_scratch: bool,
    frames: Vec<FrameRecord>,
    skipped: Vec<u32>,
}

/// `A..B`, `A`: an inclusive frame range inside `0..n`.
fn parse_frames(s: &str, n: u32) -> Result<(u32, u32), String> {
    let num = |t: &str| {
        t.trim()
            .parse::<u32>()
            .map_err(|_| format!("--frames: {t:?} is not a frame number"))
    };
    let (a, b) = match s.split_once("..") {
        Some((a, b)) => (num(a)?, num(b.trim_start_matches('='))?),
        None => {
            let f = num(s)?;
            (f, f)
        }
    };
    if a > b {
        return Err(format!("--frames: {a}..{b} is empty (A must not exceed B)"));
    }
    if b >= n {
        return Err(format!(
            "--frames: frame {b} is past the end (the animation has frames 0..{})",
            n - 1
        ));
    }
    Ok((a, b))
}

fn parse_shard(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("--shard: {s:?} is not I/N with 0 <= I < N");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (u32, u32) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// The file of frame `f`: the last run of `#` replaced by the number,
/// zero-padded to the run's length (`_####` is added before the extension
/// when the pattern has none).
pub fn frame_path(pattern: &str, f: u32) -> PathBuf {
    let pattern = if pattern.contains('#') {
        pattern.to_string()
    } else {
        let p = Path::new(pattern);
        let stem = p
            .file_stem()
            .map_or("frame".into(), |s| s.to_string_lossy());
        let ext = p.extension().map_or("png".into(), |s| s.to_string_lossy());
        p.with_file_name(format!("{stem}_####.{ext}"))
            .to_string_lossy()
            .into_owned()
    };
    let end = pattern.rfind('#').expect("has a #") + 1;
    let start = pattern[..end].trim_end_matches('#').len();
    let width = end - start;
    PathBuf::from(format!(
        "{}{f:0width$}{}",
        &pattern[..start],
        &pattern[end..]
    ))
}

fn keep_tracks(animation: &mut Animation, spec: &str) -> Result<(), String> {
    let kinds: Vec<&str> = spec.split(',').map(str::trim).collect();
    for k in &kinds {
        if !["camera", "lights", "materials", "objects"].contains(k) {
            return Err(format!(
                "--tracks: unknown kind {k:?} (expected camera, lights, materials, objects)"
            ));
        }
    }
    animation.tracks.retain(|t| {
        let kind = match t.target {
            Target::CameraPosition | Target::CameraLookAt | Target::CameraHfov => "camera",
            Target::LightPosition(_)
            | Target::LightDirection(_)
            | Target::LightColor(_)
            | Target::LightIntensity(_) => "lights",
            Target::MaterialAlbedo(_)
            | Target::MaterialKs(_)
            | Target::MaterialN(_)
            | Target::MaterialKr(_) => "materials",
            _ => "objects",
        };
        kinds.contains(&kind)
    });
    // A glTF node hierarchy moves objects, lights and the camera: keep the
    // bindings of the kinds asked for.
    if let Some(g) = &mut animation.nodes {
        if !kinds.contains(&"objects") {
            g.objects.clear();
        }
        if !kinds.contains(&"lights") {
            g.lights.clear();
        }
        if !kinds.contains(&"camera") {
            g.camera = None;
        }
    }
    Ok(())
}

impl AnimateArgs {
    /// Whether `--device gpu` was asked for.
    pub(crate) fn on_gpu(&self) -> bool {
        self.gpu.on_gpu()
    }
}

pub fn run(args: AnimateArgs) -> Result<(), CliError> {
    let t_start = Instant::now();
    let pool = thread_pool(args.threads)?;
    args.develop.check()?;
    if let Some(s) = &args.stats {
        output::check_text_path(s).map_err(|e| input(format!("--stats: {e}")))?;
        output::check_distinct(&[
            ("the scene", Path::new(&args.scene), false),
            ("--stats", s, true),
        ])
        .map_err(input)?;
    }
    if let Some(p) = &args.preview
        && p.extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref()
            != Some("gif")
    {
        return Err(input(format!(
            "--preview {}: the preview is a .gif file",
            p.display()
        )));
    }
    // The folder is made when the first frame is written.
    let first = frame_path(&args.output, 0);
    if output::Format::from_path(&first).is_none() {
        return Err(input(format!(
            "--output: {}: unsupported output format (use a .png or .exr file name)",
            args.output
        )));
    }

    let loaded = args.load.load(&args.scene, args.quiet)?;
    let mut base = loaded.scene;
    let Some(mut animation) = loaded.animation else {
        return Err(input(format!(
            "{}: the scene has no animation (add an [animation] table, import an animated glTF file, or use a built-in animated scene: base, street)",
            args.scene
        )));
    };
    if let Some(fps) = args.fps {
        animation.fps = fps;
    }
    if let Some(spec) = &args.tracks {
        keep_tracks(&mut animation, spec).map_err(input)?;
    }
    let on_gpu = args.gpu.on_gpu();
    let (settings, notes) = args.shade.apply(&mut base, &args.scene, on_gpu)?;
    crate::print_notes(&notes, args.quiet);
    args.gpu.warn_unused();
    // On the GPU the BVH's top level follows the moved objects; with masks
    // by rays the light mesh is kept from frame to frame (its changed bits
    // retraced), with depth maps filled again each frame.
    let mut gpu = if on_gpu {
        let mut r = args.gpu.renderer(&base, &settings, &args.scene)?;
        r.set_reuse_masks(!args.from_scratch);
        Some(r)
    } else {
        None
    };
    let base = sequence_base(base, on_gpu);
    let (width, height, method, spp) = (
        base.camera.width,
        base.camera.height,
        settings.method,
        settings.spp,
    );
    // Validates the animation against the scene (before its frames are counted).
    let mut sequence = Sequence::new(&base, &animation, settings, args.from_scratch)
        .map_err(|e| input(format!("{}: {e}", args.scene)))?;

    let n = animation.frames();
    let (a, b) = match &args.frames {
        Some(s) => parse_frames(s, n).map_err(input)?,
        None => (0, n - 1),
    };
    let (shard, shards) = match &args.shard {
        Some(s) => parse_shard(s).map_err(input)?,
        None => (0, 1),
    };
    let selected: Vec<u32> = (a..=b).filter(|f| f % shards == shard).collect();

    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(selected.len() as u64);
        b.set_style(
            ProgressStyle::with_template("{spinner} frames [{bar:40}] {pos}/{len}, {eta} left")
                .expect("valid template")
                .progress_chars("=> "),
        );
        b
    };
    let mut stats = AnimateStats {
        scene: base.name.clone(),
        method: method.name(),
        width,
        height,
        fps: animation.fps,
        from_scratch: args.from_scratch,
        frames: Vec::new(),
        skipped: Vec::new(),
    };
    remove_stale_partials(&args.output, &selected);
    // What the frames are rendered with, kept beside them: a rerun that
    // skips frames made with other settings says so.
    let record_path = settings_record_path(&args.output);
    let record = serde_json::json!({
        "scene": args.scene,
        "method": method.to_string(),
        "width": width,
        "height": height,
        "spp": spp,
        "fps": animation.fps,
        "tracks": args.tracks,
        "from_scratch": args.from_scratch,
        "light_mesh": format!("{:?}", base.light_mesh),
        "light_radii": format!("{:?}", base.light_radii()),
    });
    let recorded: Option<serde_json::Value> = std::fs::read(&record_path)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    let differ: Vec<String> = match (&recorded, record.as_object()) {
        (Some(serde_json::Value::Object(old)), Some(new)) => new
            .iter()
            .filter(|(k, v)| old.get(*k) != Some(v))
            .map(|(k, v)| {
                let was = old.get(k).map_or("(none)".to_string(), |o| o.to_string());
                format!("{k} {was} -> {v}")
            })
            .collect(),
        _ => Vec::new(),
    };
    for &f in &selected {
        let path = frame_path(&args.output, f);
        if path.exists() && !args.overwrite {
            stats.skipped.push(f);
            bar.inc(1);
            continue;
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| {
                CliError::Other(anyhow::anyhow!("cannot create {}: {e}", dir.display()))
            })?;
        }
        let (mut film, fs) = match gpu.as_mut() {
            Some(renderer) => gpu_frame(renderer, &sequence, &animation, f)?,
            None => {
                let rows = AtomicUsize::new(0);
                pool.install(|| sequence.render(f, &rows))
                    .map_err(|e| input(format!("{}: {e}", args.scene)))?
            }
        };
        let t = Instant::now();
        args.develop.write(&mut film, &path, base.background)?;
        let write_seconds = t.elapsed().as_secs_f64();
        if !args.quiet {
            let line = if gpu.is_some() {
                format!(
                    "frame {f:>4} ({:6.3} s): gpu {:.3} s; masks reused {} ({} bits retraced), traced {}; wrote {}",
                    fs.time,
                    fs.render_seconds,
                    fs.masks_reused,
                    fs.bits_retraced,
                    fs.masks_computed,
                    path.display()
                )
            } else {
                format!(
                    "frame {f:>4} ({:6.3} s): render {:.3} s, top level {:.4} s, mesh update {:.4} s; masks reused {} ({} with {} bits retraced), dropped {} ({:.1}%), traced {}; wrote {}",
                    fs.time,
                    fs.render_seconds,
                    fs.accel_seconds,
                    fs.mesh_update_seconds,
                    fs.masks_reused,
                    fs.masks_retraced,
                    fs.bits_retraced,
                    fs.masks_invalidated,
                    100.0 * fs.invalidated_share,
                    fs.masks_computed,
                    path.display()
                )
            };
            // A hidden bar (stderr not a terminal: a cluster job's log)
            // prints nothing: the line goes to stderr itself.
            if bar.is_hidden() {
                eprintln!("{line}");
            } else {
                bar.println(line);
            }
        }
        bar.inc(1);
        stats.frames.push(FrameRecord {
            stats: fs,
            write_seconds,
        });
    }
    bar.finish_and_clear();

    if let Some(p) = &args.preview {
        write_preview(p, &args.output, a..=b, animation.fps)?;
    }
    let rendered = stats.frames.len();
    if !stats.skipped.is_empty() && !differ.is_empty() {
        eprintln!(
            "warning: {} kept on disk were rendered with other settings ({}); --overwrite renders them again",
            crate::count(stats.skipped.len(), "frame"),
            differ.join(", ")
        );
    }
    if rendered > 0 {
        let text = serde_json::to_string_pretty(&record).map_err(|e| CliError::Other(e.into()))?;
        output::write_text(&record_path, &(text + "\n"))?;
    }
    // (An empty f64 sum is -0.0.)
    let render_total: f64 = 0.0
        + stats
            .frames
            .iter()
            .map(|f| f.stats.render_seconds)
            .sum::<f64>();
    if !args.quiet {
        eprintln!(
            "{}: {} rendered, {} skipped (already on disk), {width}x{height}, {}; render {render_total:.2} s, total {:.2} s",
            crate::printable(&stats.scene),
            crate::count(rendered, "frame"),
            stats.skipped.len(),
            method.name(),
            t_start.elapsed().as_secs_f64()
        );
    }
    if let Some(s) = &args.stats {
        let json = serde_json::to_string_pretty(&stats).map_err(|e| CliError::Other(e.into()))?;
        output::write_text(s, &(json + "\n"))?;
    }
    Ok(())
}

/// The scene a [`Sequence`] is built on: `base`, and on the GPU with the
/// paper's mesh (the GPU's LMM1 has no adaptive mesh), so that the step
/// every frame shares is the one `render --device gpu` uses.
pub(crate) fn sequence_base(mut base: Scene, on_gpu: bool) -> Scene {
    if on_gpu {
        base.light_mesh.adaptive = Some(false);
    }
    base
}

/// Frame `f` of `sequence` on the GPU, on the sequence's lattice.
fn gpu_frame(
    renderer: &mut lightmesh_gpu::GpuRenderer,
    sequence: &Sequence,
    animation: &Animation,
    f: u32,
) -> Result<(Film, FrameStats), CliError> {
    let time = animation.time(f);
    let scene = sequence.scene(f);
    let (film, t) = renderer
        .render(&scene)
        .map_err(|e| CliError::Other(anyhow::anyhow!("frame {f}: {e}")))?;
    // With masks by rays the renderer keeps the last frame's bricks (64
    // light points each) and retraces the bits that may have changed.
    let st = &t.stats;
    let bits = st.bricks_carried as f64 * 64.0 * scene.lights.len().max(1) as f64;
    Ok((
        film,
        FrameStats {
            frame: f,
            time,
            render_seconds: t.total,
            lights_moved: st.lights_moved,
            masks_reused: st.bricks_carried as u64 * 64,
            masks_computed: (st.bricks - st.bricks_carried) as u64 * 64,
            bits_retraced: st.bits_retraced as u64,
            bits_retraced_share: if bits > 0.0 {
                st.bits_retraced as f64 / bits
            } else {
                0.0
            },
            ..Default::default()
        },
    ))
}

/// Where `animate` keeps the settings its frames of `pattern` were rendered
/// with: `.NAME.settings.json` beside them (`NAME` the pattern's file name).
fn settings_record_path(pattern: &str) -> PathBuf {
    let p = Path::new(pattern);
    let name = p
        .file_name()
        .map_or_else(|| "frames".into(), |n| n.to_string_lossy().into_owned());
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    dir.join(format!(".{name}.settings.json"))
}

/// Removes the temporary files killed runs left for the frames this run
/// owns (`.NAME.PID.partial.EXT` beside `NAME`) whose writer is gone; other
/// shards' frames, and a live run's temporaries, are left alone.
fn remove_stale_partials(pattern: &str, frames: &[u32]) {
    let mut by_dir: std::collections::HashMap<PathBuf, Vec<PathBuf>> = Default::default();
    for &f in frames {
        let p = frame_path(pattern, f);
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        by_dir.entry(dir).or_default().push(p);
    }
    for (dir, targets) in by_dir {
        output::remove_stale_partials(&dir, &targets);
    }
}

/// An animated GIF of the frames of `range` that are on disk, scaled to at
/// most 480 pixels wide, written atomically.
fn write_preview(
    path: &Path,
    pattern: &str,
    range: std::ops::RangeInclusive<u32>,
    fps: f32,
) -> Result<(), CliError> {
    use image::codecs::gif::{GifEncoder, Repeat};
    use image::{Delay, Frame, RgbaImage};
    let mut frames = Vec::new();
    let mut shown = Vec::new();
    for f in range {
        let p = frame_path(pattern, f);
        if !p.exists() {
            continue;
        }
        let img = output::read_image(&p).map_err(input)?;
        let rgb = image::RgbImage::from_raw(img.width, img.height, img.srgb8)
            .ok_or_else(|| input(format!("{}: bad image size", p.display())))?;
        let rgb = if rgb.width() > 480 {
            let h = (rgb.height() as u64 * 480 / rgb.width() as u64).max(1) as u32;
            image::imageops::resize(&rgb, 480, h, image::imageops::FilterType::Triangle)
        } else {
            rgb
        };
        let rgba: RgbaImage = image::DynamicImage::ImageRgb8(rgb).into_rgba8();
        shown.push((f, rgba));
    }
    // Each frame is held until the next one shown is due: a shard's every
    // N-th frame (or a range with gaps) plays at the animation's speed.
    for k in 0..shown.len() {
        let gap = match (
            shown.get(k + 1),
            k.checked_sub(1).and_then(|j| shown.get(j)),
        ) {
            (Some(next), _) => next.0 - shown[k].0,
            (None, Some(prev)) => shown[k].0 - prev.0,
            (None, None) => 1,
        };
        let fps = fps.max(1e-3) as f64;
        let ms = (gap as f64 * 1000.0 / fps).round().max(1.0) as u32;
        let rgba = std::mem::take(&mut shown[k].1);
        frames.push(Frame::from_parts(
            rgba,
            0,
            0,
            Delay::from_numer_denom_ms(ms, 1),
        ));
    }
    if frames.is_empty() {
        return Err(input(format!(
            "--preview {}: no finished frames to show",
            path.display()
        )));
    }
    let mut bytes = Vec::new();
    {
        let mut enc = GifEncoder::new_with_speed(&mut bytes, 20);
        enc.set_repeat(Repeat::Infinite)
            .map_err(|e| CliError::Other(e.into()))?;
        enc.encode_frames(frames)
            .map_err(|e| CliError::Other(e.into()))?;
    }
    output::write_bytes(path, &bytes)?;
    eprintln!("wrote {}", path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_paths_pad_the_last_run_of_hashes() {
        assert_eq!(
            frame_path("f/frame_####.png", 7),
            PathBuf::from("f/frame_0007.png")
        );
        assert_eq!(frame_path("a#b_##.exr", 123), PathBuf::from("a#b_123.exr"));
        assert_eq!(frame_path("out.png", 3), PathBuf::from("out_0003.png"));
        assert_eq!(frame_path("x_#.png", 12345), PathBuf::from("x_12345.png"));
    }

    #[test]
    fn frame_ranges_and_shards_parse_strictly() {
        assert_eq!(parse_frames("0..9", 10), Ok((0, 9)));
        assert_eq!(parse_frames("4", 10), Ok((4, 4)));
        assert_eq!(parse_frames("2..=5", 10), Ok((2, 5)));
        assert!(parse_frames("5..2", 10).is_err());
        assert!(
            parse_frames("0..10", 10)
                .unwrap_err()
                .contains("past the end")
        );
        assert!(parse_frames("x", 10).is_err());
        assert_eq!(parse_shard("1/4"), Ok((1, 4)));
        assert!(parse_shard("4/4").is_err());
        assert!(parse_shard("0/0").is_err());
        assert!(parse_shard("1-4").is_err());
    }
}
