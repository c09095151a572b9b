//! Build a scene in code with the core API alone, render it with soft
//! shadows (LMM) and write a PNG.
//!
//! ```sh
//! cargo run --release -p lightmesh-scene --example build_scene [WIDTH] [OUT.png]
//! ```
//!
//! A ground quad, a sphere and a box, lit by two point lights, seen by one
//! camera. Units are metres, `y` is up, and every position is in world space
//! unless it belongs to a shape (object space, placed by the object's
//! `world_from_object`).

use std::error::Error;
use std::path::Path;
use std::sync::Arc;

use lightmesh_core::glam::Quat;
use lightmesh_core::prelude::*;

/// The ground: a square of side `2 * half` at y = 0, as two triangles.
fn ground(half: f32) -> TriangleMesh {
    TriangleMesh::new(
        vec![
            Vec3::new(-half, 0.0, -half),
            Vec3::new(-half, 0.0, half),
            Vec3::new(half, 0.0, half),
            Vec3::new(half, 0.0, -half),
        ],
        vec![[0, 1, 2], [0, 2, 3]],
    )
}

/// A unit cube centred on the origin (object space): 8 corners, 12
/// triangles. Triangles are two-sided, so the winding does not matter.
fn unit_cube() -> TriangleMesh {
    let corners = (0..8)
        .map(|k| {
            let bit = |b: u32| if k & (1 << b) != 0 { 0.5 } else { -0.5 };
            Vec3::new(bit(0), bit(1), bit(2))
        })
        .collect();
    // Each face as a quad of corner indices (bit 0 = x, 1 = y, 2 = z).
    let faces = [
        [0, 2, 6, 4], // x = -0.5
        [1, 5, 7, 3], // x = +0.5
        [0, 4, 5, 1], // y = -0.5
        [2, 3, 7, 6], // y = +0.5
        [0, 1, 3, 2], // z = -0.5
        [4, 6, 7, 5], // z = +0.5
    ];
    let triangles = faces
        .iter()
        .flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]])
        .collect();
    TriangleMesh::new(corners, triangles)
}

/// The scene: three objects, three materials, two lights and a camera.
fn scene(width: u32, height: u32) -> Scene {
    // Materials are referred to by index; `diffuse` is Lambertian with no
    // highlight or mirror term.
    let materials = vec![
        Material::diffuse("floor", Vec3::splat(0.8)),
        Material::diffuse("red", Vec3::new(0.8, 0.2, 0.15)),
        Material::diffuse("blue", Vec3::new(0.2, 0.3, 0.8)),
    ];
    let objects = vec![
        Object {
            name: "ground".into(),
            // Meshes are shared through an `Arc`: one mesh can be placed by
            // many objects and is built into one BVH.
            shape: Shape::Mesh(Arc::new(ground(10.0))),
            material: 0,
            world_from_object: Affine3A::IDENTITY,
        },
        Object {
            name: "ball".into(),
            shape: Shape::Sphere(Sphere {
                center: Vec3::ZERO,
                radius: 0.6,
            }),
            material: 1,
            world_from_object: Affine3A::from_translation(Vec3::new(-0.8, 0.6, 0.0)),
        },
        Object {
            name: "box".into(),
            shape: Shape::Mesh(Arc::new(unit_cube())),
            material: 2,
            // Scale, then turn 30 degrees about y, then move onto the ground.
            world_from_object: Affine3A::from_scale_rotation_translation(
                Vec3::new(0.8, 1.2, 0.8),
                Quat::from_rotation_y(30f32.to_radians()),
                Vec3::new(0.9, 0.6, -0.3),
            ),
        },
    ];
    // Point lights: radiant intensity in W/sr and an RGB colour. Their size
    // (for soft shadows) defaults to a share of the scene's extent; set
    // `radius` to choose it.
    let lights = vec![
        Light {
            radius: Some(0.4),
            ..Light::point(Vec3::new(-3.0, 4.0, 3.0), Vec3::new(1.0, 0.9, 0.8), 40.0)
        },
        Light {
            radius: Some(0.2),
            ..Light::point(Vec3::new(3.0, 3.0, 2.0), Vec3::new(0.6, 0.7, 1.0), 20.0)
        },
    ];
    Scene {
        name: "built in code".into(),
        camera: Camera {
            position: Vec3::new(0.0, 2.5, 6.0),
            look_at: Vec3::new(0.0, 0.5, 0.0),
            up: Vec3::Y,
            hfov_deg: 50.0,
            width,
            height,
        },
        background: Vec3::new(0.05, 0.05, 0.08),
        max_depth: 5,
        materials,
        objects,
        lights,
        soft_light_radius: None,
        // The light mesh's lattice step and interpolation radius, derived
        // from the scene's size by default.
        light_mesh: Default::default(),
    }
}

/// Renders the scene at `width x (3/4 width)` with LMM and writes it to
/// `out` as an 8-bit sRGB PNG.
fn run(width: u32, out: &Path) -> Result<Film, Box<dyn Error>> {
    let scene = scene(width, (width * 3 / 4).max(1));
    // Catch mistakes (a material index out of range, a NaN position, a
    // light inside nothing...) with an error that names the field.
    scene.validate()?;
    let accel = SceneAccel::build(&scene);
    let settings = RenderSettings::new(Method::Lmm, 4);
    // `render` builds a fresh light mesh for LMM; `render_with` takes one
    // to reuse across renders, a progress counter, or a region.
    let output = render(&scene, &accel, &settings)?;
    let film = output.film;
    image::save_buffer(
        out,
        &film.to_srgb8(),
        film.width,
        film.height,
        image::ColorType::Rgb8,
    )?;
    println!(
        "wrote {} ({}x{}, {} rays)",
        out.display(),
        film.width,
        film.height,
        output.rays.total()
    );
    Ok(film)
}

fn main() -> Result<(), Box<dyn Error>> {
    let mut args = std::env::args().skip(1);
    let width = args.next().map_or(Ok(640), |w| w.parse())?;
    let out = args.next().unwrap_or_else(|| "build_scene.png".into());
    run(width, Path::new(&out))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_the_objects_lit_and_shadowed() {
        let dir =
            std::env::temp_dir().join(format!("lightmesh-build-scene-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("build_scene.png");
        let film = run(64, &out).unwrap();
        let png = image::open(&out).unwrap().to_rgb8();
        assert_eq!(png.dimensions(), (64, 48));
        assert_eq!(png.as_raw(), &film.to_srgb8());

        // The ball (red) and the box (blue) are both in view, lit.
        let [red, blue] = [(0, 2), (2, 0)].map(|(hue, other)| {
            png.pixels()
                .filter(|p| p[hue] > 60 && p[hue] / 2 > p[other])
                .count()
        });
        assert!(red > 20 && blue > 20, "{red} red, {blue} blue pixels");
        // Lit and shadowed: below the horizon (the lower half), the ground
        // is bright in the open and nearly black in the ball's shadow.
        let below: Vec<f32> = (24..48)
            .flat_map(|y| (0..64).map(move |x| (x, y)))
            .map(|(x, y)| film.get(x, y).max_element())
            .collect();
        let lo = below.iter().copied().fold(f32::INFINITY, f32::min);
        let hi = below.iter().copied().fold(0.0, f32::max);
        assert!(hi > 0.3 && lo < 0.25 * hi, "lower half from {lo} to {hi}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
