//! Render a built-in scene with RRTA (sharp shadows) and write a PNG.
//!
//! ```sh
//! cargo run --release -p lightmesh-scene --example render_builtin [WIDTH] [OUT.png]
//! ```
//!
//! The four steps of every render: a scene, its acceleration structure,
//! settings, and a film to encode.

use std::error::Error;
use std::path::Path;

use lightmesh_core::prelude::*;

/// Renders the built-in `base` at `width` pixels across (the height keeps
/// the camera's aspect ratio) and writes it to `out` as an 8-bit sRGB PNG.
fn run(width: u32, out: &Path) -> Result<Film, Box<dyn Error>> {
    // 1. The scene: a plain `lightmesh_core::scene::Scene` value. The scene
    //    crate makes it from a built-in name (or, with `lightmesh_scene::load`,
    //    from a TOML, JSON, glTF or OBJ file).
    let mut scene = lightmesh_scene::builtin("base").ok_or("no built-in scene `base`")?;

    // 2. The image's size is the camera's: `width` across, the height
    //    keeping the aspect ratio.
    let height = (width as u64 * scene.camera.height as u64 / scene.camera.width as u64).max(1);
    scene.camera.width = width;
    scene.camera.height = height as u32;

    // 3. The two-level BVH over the scene's objects. Build it once per scene;
    //    any number of renders can share it.
    let accel = SceneAccel::build(&scene);

    // 4. How to render: samples per pixel (a square: 1, 4, 9, ...) and how
    //    shadows are computed. RRTA traces one shadow segment per light at
    //    every shading point.
    let settings = RenderSettings::new(Method::Rrta, 1);
    let output = render(&scene, &accel, &settings)?;
    println!(
        "{}: {}x{} pixels, {} rays ({} camera, {} shadow, {} reflection)",
        scene.name,
        output.film.width,
        output.film.height,
        output.rays.total(),
        output.rays.camera,
        output.rays.shadow,
        output.rays.reflection,
    );

    // 5. The film holds linear radiance; `to_srgb8` clips at 1 and applies
    //    the sRGB curve, ready for an 8-bit image file.
    let film = output.film;
    image::save_buffer(
        out,
        &film.to_srgb8(),
        film.width,
        film.height,
        image::ColorType::Rgb8,
    )?;
    println!("wrote {}", out.display());
    Ok(film)
}

fn main() -> Result<(), Box<dyn Error>> {
    let mut args = std::env::args().skip(1);
    let width = args.next().map_or(Ok(640), |w| w.parse())?;
    let out = args.next().unwrap_or_else(|| "render_builtin.png".into());
    run(width, Path::new(&out))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_a_lit_png_of_the_requested_size() {
        let dir = std::env::temp_dir().join(format!("lightmesh-example-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("render_builtin.png");
        let film = run(48, &out).unwrap();

        // The file is a PNG of the film's pixels: 48 wide, height by the
        // camera's aspect ratio (base is 640x480).
        let png = image::open(&out).unwrap().to_rgb8();
        assert_eq!(png.dimensions(), (48, 36));
        assert_eq!(png.as_raw(), &film.to_srgb8());
        // Lit, not black: most pixels see a lit surface.
        let lit = png.pixels().filter(|p| p.0.iter().any(|&c| c > 10)).count();
        assert!(lit > 48 * 36 / 2, "{lit} of {} pixels lit", 48 * 36);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
