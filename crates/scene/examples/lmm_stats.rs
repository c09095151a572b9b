//! Render the built-in `many` (32 lights) with the light mesh method and
//! print what the mesh did: the paper's N_LM and Npix, the masks it stored,
//! the rays by kind, and the time.
//!
//! ```sh
//! cargo run --release -p lightmesh-scene --example lmm_stats [WIDTH] [OUT.png]
//! ```

use std::error::Error;
use std::path::Path;
use std::time::Instant;

use lightmesh_core::prelude::*;

/// The two renders of [`run`]: over a fresh mesh, then again over the
/// mesh the first one filled.
struct Renders {
    first: RenderOutput,
    again: RenderOutput,
}

/// Renders `many` with LMM at `width` pixels across, twice over one light
/// mesh, writes the image to `out` and prints the light mesh's statistics.
fn run(width: u32, out: &Path) -> Result<Renders, Box<dyn Error>> {
    let mut scene = lightmesh_scene::builtin("many").ok_or("no built-in scene `many`")?;
    let height = (width as u64 * scene.camera.height as u64 / scene.camera.width as u64).max(1);
    scene.camera.width = width;
    scene.camera.height = height as u32;
    let accel = SceneAccel::build(&scene);
    let settings = RenderSettings::new(Method::Lmm, 1);
    println!(
        "{}: {}x{}, {} lights",
        scene.name,
        scene.camera.width,
        scene.camera.height,
        scene.lights.len()
    );

    // The light mesh over the scene's lights, with the scene's settings
    // (lattice step, interpolation radius, regions). It starts empty: a
    // light point's mask (one visibility bit per light) is traced the first
    // time a shading point needs it, and kept. Passing it to `render_with`
    // keeps it for later renders while geometry and lights stay put.
    let mesh = LightMesh::for_scene(&scene)?;
    let options = RenderOptions::with_mesh(Some(&mesh));
    let t = Instant::now();
    let first = render_with(&scene, &accel, &settings, options)?;
    report("first render", &first, t.elapsed().as_secs_f64(), &scene);

    // The same view again: every light point it needs has its mask, so it
    // traces no new mask segment, and the image is the same bit for bit.
    let t = Instant::now();
    let again = render_with(&scene, &accel, &settings, options)?;
    report(
        "again, same mesh",
        &again,
        t.elapsed().as_secs_f64(),
        &scene,
    );

    let film = &first.film;
    image::save_buffer(
        out,
        &film.to_srgb8(),
        film.width,
        film.height,
        image::ColorType::Rgb8,
    )?;
    println!("wrote {}", out.display());
    Ok(Renders { first, again })
}

/// Prints one render's light-mesh statistics, in the paper's terms.
fn report(what: &str, output: &RenderOutput, seconds: f64, scene: &Scene) {
    let (rays, lmm) = (&output.rays, &output.lmm);
    // Npix: shading points lit by the mesh; N_LM: light points whose masks
    // the mesh holds (over its whole life, so far).
    let npix = lmm.shading_points;
    let n_lm = lmm.mesh.computed;
    println!("{what}: {seconds:.3} s");
    println!(
        "  light mesh: Npix {npix}, N_LM {n_lm} ({:.1}% of Npix), {} masks stored, {} bytes",
        100.0 * n_lm as f64 / npix.max(1) as f64,
        lmm.mesh.stored_masks,
        lmm.mesh.bytes,
    );
    println!(
        "  rays: {} camera, {} shadow (shading points to lights), {} mask (light \
         points to lights), {} step-3 (shading points to light points), {} reflection; {} total",
        rays.camera,
        rays.shadow,
        rays.mask,
        rays.visibility,
        rays.reflection,
        rays.total()
    );
    // RRTA traces one segment per light at every shading point.
    println!(
        "  segments to lights: {} (RRTA: {})",
        rays.to_lights(),
        npix * scene.lights.len() as u64
    );
    let time = &lmm.time;
    println!(
        "  CPU seconds: gather {:.3}, step 3 {:.3}, masks {:.3}, shading {:.3}",
        time.gather, time.visibility, time.masks, time.shading
    );
}

fn main() -> Result<(), Box<dyn Error>> {
    let mut args = std::env::args().skip(1);
    let width = args.next().map_or(Ok(640), |w| w.parse())?;
    let out = args.next().unwrap_or_else(|| "lmm_stats.png".into());
    let Renders { first, again } = run(width, Path::new(&out))?;
    let same = first.film.pixels == again.film.pixels;
    println!(
        "the two renders' images are {}",
        if same { "the same" } else { "different" }
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lmm_traces_fewer_shadow_segments_than_rrta_and_reuses_its_masks() {
        let dir = std::env::temp_dir().join(format!("lightmesh-lmm-stats-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("lmm_stats.png");
        let Renders { first, again } = run(160, &out).unwrap();
        assert!(out.exists());

        // RRTA at the same size, for its segment count.
        let mut scene = lightmesh_scene::builtin("many").unwrap();
        scene.camera.width = first.film.width;
        scene.camera.height = first.film.height;
        let accel = SceneAccel::build(&scene);
        let settings = RenderSettings::new(Method::Rrta, 1);
        let rrta = render(&scene, &accel, &settings).unwrap();

        // Both shade the same points; the mesh answered most (shading
        // point, light) pairs from its masks, so fewer than half needed a
        // shadow segment of their own.
        assert_eq!(first.lmm.shading_points, rrta.rays.shading_points);
        assert!(first.lmm.mesh.computed > 0 && first.rays.mask > 0);
        assert!(
            2 * first.rays.shadow < rrta.rays.shadow,
            "LMM {:?} against RRTA {:?}",
            first.rays,
            rrta.rays
        );
        // The second render found every mask in the mesh: no mask segment,
        // the same image, and fewer segments to lights in all than RRTA.
        assert_eq!(again.rays.mask, 0);
        assert_eq!(again.lmm.mesh.computed, first.lmm.mesh.computed);
        assert!(again.film.pixels == first.film.pixels);
        assert!(again.rays.to_lights() < rrta.rays.to_lights());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
