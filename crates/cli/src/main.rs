//! `lightmesh`: the command-line renderer.
//!
//! ```text
//! lightmesh render                      # built-in `base` scene -> lightmesh.png
//! lightmesh render many -o many.exr --width 1920 --height 1080 --spp 4
//! lightmesh render my_scene.toml --threads 2 --stats stats.json
//! lightmesh scenes                      # list the built-in scenes
//! ```
//!
//! Exit codes: 0 success, 2 bad input (scene file, arguments, output path),
//! 1 any other failure (for example a full disk).

mod animate;
mod args;
mod compare;
mod error_time;
mod experiment;
mod info;
mod output;
mod render;
mod terminal;
mod view;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

pub(crate) use args::{LoadArgs, MeshArgs, ShadeArgs, apply_light_radius, resolution, thread_pool};
use render::{RenderArgs, render};
pub(crate) use terminal::{count, print_notes, printable, private_runtime_dir};

#[derive(Parser)]
#[command(
    name = "lightmesh",
    version = env!("LIGHTMESH_VERSION"),
    about = "Renders scenes lit by point lights: ray tracing with sharp shadows (RRTA) or soft shadows from light meshes (LMM, LMM1)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene file or a built-in scene to a PNG (8-bit sRGB) or EXR (linear float).
    Render(RenderArgs),
    /// List the built-in scenes.
    Scenes,
    /// Compare two images (.png or .exr): RMSE (linear and 8-bit sRGB), PSNR, SSIM, FLIP.
    Diff(DiffArgs),
    /// Render a scene with several methods and write an HTML report against the reference.
    Compare(compare::CompareArgs),
    /// Render the frames of an animated scene, keeping one light mesh across them.
    Animate(animate::AnimateArgs),
    /// What a scene holds: meshes, triangles, instances, lights by type, cameras,
    /// materials, textures, bounds, and every warning of its importers.
    Info(info::InfoArgs),
    /// Measurement experiments (`cost-model`: RRTA vs LMM vs LMM1 over lights and resolutions).
    #[command(subcommand)]
    Experiment(experiment::Experiment),
    /// Open a window with the scene rendered live, a panel to edit its lights, camera and
    /// light mesh, and Ctrl+S to save it as native TOML (docs/VIEW.md).
    View(view::ViewArgs),
    /// Print a shell completion script: `lightmesh completions bash > /etc/bash_completion.d/lightmesh`.
    Completions {
        /// The shell: bash, elvish, fish, powershell or zsh.
        shell: clap_complete::Shell,
    },
    /// Print the manual page (roff): `lightmesh man > lightmesh.1 && man ./lightmesh.1`.
    Man,
}

#[derive(Args)]
struct DiffArgs {
    /// The reference image (for example a `--method reference` render).
    reference: PathBuf,
    /// The image to measure against it.
    test: PathBuf,
    /// Write the FLIP error map here (.png, magma colours: black = equal).
    #[arg(long)]
    heatmap: Option<PathBuf>,
    /// Write the metrics as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
}

fn diff(args: DiffArgs) -> Result<(), CliError> {
    if let Some(h) = &args.heatmap {
        match output::check_output_path(h).map_err(input)? {
            output::Format::Png => {}
            _ => return Err(input(format!("--heatmap: {}: write a .png", h.display()))),
        }
    }
    if let Some(j) = &args.json {
        output::check_text_path(j).map_err(|e| input(format!("--json: {e}")))?;
    }
    let mut files = vec![
        ("the reference", args.reference.as_path(), false),
        ("the test image", args.test.as_path(), false),
    ];
    files.extend(args.heatmap.as_deref().map(|h| ("--heatmap", h, true)));
    files.extend(args.json.as_deref().map(|j| ("--json", j, true)));
    output::check_distinct(&files).map_err(input)?;
    let a = output::read_image(&args.reference).map_err(input)?;
    let b = output::read_image(&args.test).map_err(input)?;
    let c = lightmesh_metrics::compare(&a, &b).map_err(|e| {
        input(format!(
            "{} against {}: {e}",
            args.test.display(),
            args.reference.display()
        ))
    })?;
    let m = &c.metrics;
    println!(
        "{} against {} ({}x{}):",
        args.test.display(),
        args.reference.display(),
        c.width,
        c.height
    );
    println!("  RMSE linear  {:.6}", m.rmse_linear);
    println!("  RMSE sRGB 8  {:.4} (of 255)", m.rmse_srgb8);
    println!("  PSNR         {:.2} dB", m.psnr_srgb8);
    println!("  SSIM         {:.5}", m.ssim);
    println!("  FLIP         {:.5}", m.flip);
    if let Some(h) = &args.heatmap {
        output::write_png(h, c.width, c.height, c.heatmap_rgb8())?;
        println!("wrote {}", h.display());
    }
    if let Some(j) = &args.json {
        let json = serde_json::json!({
            "reference": args.reference.display().to_string(),
            "test": args.test.display().to_string(),
            "width": c.width,
            "height": c.height,
            "rmse_linear": m.rmse_linear,
            "rmse_srgb8": m.rmse_srgb8,
            // JSON has no infinity: equal images give null.
            "psnr_srgb8": m.psnr_srgb8.is_finite().then_some(m.psnr_srgb8),
            "ssim": m.ssim,
            "flip": m.flip,
        });
        let text = serde_json::to_string_pretty(&json).map_err(|e| CliError::Other(e.into()))?;
        output::write_text(j, &text)?;
    }
    Ok(())
}

/// Errors sorted by who must act: bad input (exit 2) or anything else (exit 1).
enum CliError {
    Input(String),
    Other(anyhow::Error),
}

impl From<anyhow::Error> for CliError {
    fn from(e: anyhow::Error) -> Self {
        CliError::Other(e)
    }
}

fn input(msg: impl std::fmt::Display) -> CliError {
    CliError::Input(msg.to_string())
}

fn main() -> ExitCode {
    // Output piped into `head` and closed: end quietly, as Unix tools do,
    // instead of panicking in `println!` (Rust ignores SIGPIPE by default).
    #[cfg(unix)]
    // SAFETY: restoring a signal's default disposition before any thread
    // starts has no memory-safety requirement.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    if matches!(&cli.command, Command::Render(a) if a.gpu.on_gpu())
        || matches!(&cli.command, Command::Animate(a) if a.on_gpu())
        || matches!(&cli.command, Command::Compare(a) if a.on_gpu())
        || matches!(&cli.command, Command::View(_))
    {
        private_runtime_dir();
    }
    let result = match cli.command {
        Command::Render(args) => render(args),
        Command::Experiment(e) => experiment::run(e),
        Command::Diff(args) => diff(args),
        Command::Compare(args) => compare::run(args),
        Command::Info(args) => info::run(args),
        Command::Animate(args) => animate::run(args),
        Command::View(args) => view::run(args),
        Command::Completions { shell } => {
            let mut cmd = <Cli as clap::CommandFactory>::command();
            clap_complete::generate(shell, &mut cmd, "lightmesh", &mut std::io::stdout());
            Ok(())
        }
        Command::Man => {
            let cmd = <Cli as clap::CommandFactory>::command();
            let mut out = Vec::new();
            clap_mangen::Man::new(cmd)
                .render(&mut out)
                .map_err(|e| CliError::Other(e.into()))
                .and_then(|()| {
                    use std::io::Write;
                    std::io::stdout()
                        .write_all(&out)
                        .map_err(|e| CliError::Other(e.into()))
                })
        }
        Command::Scenes => {
            for (name, about) in lightmesh_scene::BUILTINS {
                let animated = if lightmesh_scene::animations::ANIMATED.contains(name) {
                    format!(" (animated: `lightmesh animate {name}`)")
                } else {
                    String::new()
                };
                println!("{name:<10} {about}{animated}");
            }
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(CliError::Input(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
        Err(CliError::Other(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    /// Every flag of every command (and subcommand) says what it does in
    /// `--help`.
    #[test]
    fn every_flag_has_a_description() {
        fn check(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            for arg in cmd.get_arguments() {
                let id = arg.get_id().as_str();
                if id == "help" || id == "version" || arg.is_hide_set() {
                    continue;
                }
                if arg.get_help().is_none() && arg.get_long_help().is_none() {
                    missing.push(format!("{path} --{id}"));
                }
            }
            for sub in cmd.get_subcommands() {
                check(sub, &format!("{path} {}", sub.get_name()), missing);
            }
        }
        let mut missing = Vec::new();
        check(&super::Cli::command(), "lightmesh", &mut missing);
        assert!(
            missing.is_empty(),
            "flags without a description: {missing:?}"
        );
    }
}
