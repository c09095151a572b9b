//! What the CLI writes: regions (`--crop`), exposure and tone mapping,
//! alpha, and EXR layers.

use crate::common;
use common::{SCENE_TOML, TempDir, assert_input_error, assert_success, read_exr, read_png};

/// `--crop` renders a region whose pixels are those of the whole render,
/// with every method; a region outside the image is refused up front.
#[test]
fn a_crop_is_the_same_pixels_as_the_whole_render() {
    let dir = TempDir::new("crop");
    for method in ["rrta", "lmm", "lmm1", "reference"] {
        let base = [
            "render",
            "base",
            "--width",
            "64",
            "--spp",
            "4",
            "--light-samples",
            "4",
            "--method",
            method,
        ];
        let whole = format!("{method}-whole.png");
        let crop = format!("{method}-crop.png");
        assert_success(&dir.run(&[&base[..], &["-o", &whole]].concat()));
        let o = dir.run(&[&base[..], &["-o", &crop, "--crop", "10,7,41,30"]].concat());
        assert_success(&o);
        let w = image::open(dir.path(&whole)).unwrap().into_rgb8();
        let c = image::open(dir.path(&crop)).unwrap().into_rgb8();
        assert_eq!(c.dimensions(), (31, 23));
        for (x, y, p) in c.enumerate_pixels() {
            assert_eq!(p, w.get_pixel(x + 10, y + 7), "{method} at {x},{y}");
        }
    }
    for bad in ["0,0,65,10", "5,5,5,9", "1,2,3", "a,b,c,d"] {
        let o = dir.run(&[
            "render", "base", "--width", "64", "--crop", bad, "-o", "x.png",
        ]);
        assert_input_error(&o, &["--crop"]);
    }
}

/// `--exposure` scales radiance by 2^stops in every format; `--tonemap aces`
/// rolls a PNG's highlights off where clamping clips them.
#[test]
fn exposure_and_tone_mapping_develop_the_image() {
    let dir = TempDir::new("develop");
    let r = |extra: &[&str]| {
        let o = dir.run(&[&["render", "base", "--width", "32"][..], extra].concat());
        assert_success(&o);
    };
    r(&["-o", "a.exr"]);
    r(&["-o", "b.exr", "--exposure", "1"]);
    let (_, _, a) = read_exr(&dir.path("a.exr"));
    let (_, _, b) = read_exr(&dir.path("b.exr"));
    assert!(a.iter().zip(&b).all(|(x, y)| *y == 2.0 * *x));
    r(&["-o", "clamp.png", "--exposure", "3"]);
    r(&["-o", "aces.png", "--exposure", "3", "--tonemap", "aces"]);
    let white = |p: &str| {
        read_png(&dir.path(p))
            .pixels()
            .filter(|p| p.0 == [255; 3])
            .count()
    };
    assert!(white("clamp.png") > 0, "the exposure clips somewhere");
    assert!(white("aces.png") < white("clamp.png"));
    for bad in [
        &["--exposure", "nan"][..],
        &["--exposure", "100"],
        &["--tonemap", "agx"],
    ] {
        let o = dir.run(&[&["render", "base", "--width", "8", "-o", "x.png"][..], bad].concat());
        assert_eq!(o.status.code(), Some(2), "{bad:?}");
        assert!(!dir.path("x.png").exists());
    }
}

/// `--alpha`: where camera samples miss the scene the image is transparent
/// (EXR premultiplied RGBA, PNG RGBA), where they hit it is opaque, and the
/// colours of opaque pixels are those of the render without alpha.
#[test]
fn alpha_marks_where_the_scene_is() {
    let dir = TempDir::new("alpha");
    // The native scene with a grey background, seen so that some rays miss.
    let grey = SCENE_TOML.replacen("[camera]", "background = [0.2, 0.2, 0.2]\n\n[camera]", 1);
    assert_ne!(grey, SCENE_TOML);
    dir.write("s.toml", &grey);
    for out in ["a.png", "a.exr"] {
        assert_success(&dir.run(&["render", "s.toml", "--width", "40", "--alpha", "-o", out]));
    }
    assert_success(&dir.run(&["render", "s.toml", "--width", "40", "-o", "plain.png"]));
    let rgba = image::open(dir.path("a.png")).unwrap().into_rgba8();
    let plain = read_png(&dir.path("plain.png"));
    let (mut clear, mut opaque) = (0, 0);
    for (x, y, p) in rgba.enumerate_pixels() {
        match p[3] {
            0 => clear += 1,
            255 => {
                opaque += 1;
                assert_eq!(&p.0[..3], &plain.get_pixel(x, y).0[..], "at {x},{y}");
            }
            _ => {}
        }
    }
    assert!(
        clear > 0 && opaque > 0,
        "{clear} transparent, {opaque} opaque"
    );
    let img = exr::prelude::read_first_rgba_layer_from_file(
        dir.path("a.exr"),
        |size, _| (size.width(), vec![[0.0f32; 4]; size.area()]),
        |(w, px): &mut (usize, Vec<[f32; 4]>), pos, (r, g, b, a): (f32, f32, f32, f32)| {
            px[pos.y() * *w + pos.x()] = [r, g, b, a];
        },
    )
    .unwrap();
    let px = &img.layer_data.channel_data.pixels.1;
    // Premultiplied: a transparent pixel has no colour (the background is out).
    assert!(
        px.iter()
            .filter(|p| p[3] == 0.0)
            .all(|p| p[..3] == [0.0; 3])
    );
    assert!(px.iter().any(|p| p[3] == 1.0));
}

/// `--layers` adds albedo, normal and depth channels to an EXR: the colours
/// stay those of the plain render, the albedo is the materials', normals
/// are unit vectors and depth is finite where the scene was hit.
#[test]
fn exr_layers_hold_albedo_normal_and_depth() {
    let dir = TempDir::new("layers");
    let base = ["render", "base", "--width", "32", "--spp", "4"];
    assert_success(&dir.run(&[&base[..], &["-o", "plain.exr"]].concat()));
    assert_success(&dir.run(&[&base[..], &["-o", "l.exr", "--layers"]].concat()));
    let img = exr::prelude::read_all_flat_layers_from_file(dir.path("l.exr")).unwrap();
    let layer = &img.layer_data[0];
    let channel = |name: &str| -> Vec<f32> {
        let c = layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .unwrap_or_else(|| panic!("no channel {name}"));
        c.sample_data.values_as_f32().collect()
    };
    let (_, _, plain) = read_exr(&dir.path("plain.exr"));
    let (r, g, b) = (channel("R"), channel("G"), channel("B"));
    for k in 0..r.len() {
        assert_eq!([r[k], g[k], b[k]], plain[3 * k..3 * k + 3], "pixel {k}");
    }
    let (ar, z) = (channel("albedo.R"), channel("Z"));
    let (nx, ny, nz) = (channel("N.X"), channel("N.Y"), channel("N.Z"));
    // The bottom row sees the ground (albedo 0.75, normal up) everywhere.
    let w = 32;
    let last = r.len() - w;
    for k in last..r.len() {
        assert!((ar[k] - 0.75).abs() < 1e-5, "albedo {} at {k}", ar[k]);
        assert!((ny[k] - 1.0).abs() < 1e-4, "normal y {} at {k}", ny[k]);
        assert!(z[k].is_finite() && z[k] > 0.0);
    }
    // Means of unit vectors: never longer than 1, about 1 inside surfaces.
    let len: Vec<f32> = (0..r.len())
        .filter(|&k| z[k].is_finite())
        .map(|k| (nx[k].powi(2) + ny[k].powi(2) + nz[k].powi(2)).sqrt())
        .collect();
    assert!(len.iter().all(|&l| l <= 1.0001), "a normal longer than 1");
    let whole = len.iter().filter(|&&l| l > 0.99).count();
    assert!(
        whole * 10 > len.len() * 8,
        "{whole} of {} normals of unit length",
        len.len()
    );
    let o = dir.run(&[&base[..], &["-o", "l.png", "--layers"]].concat());
    assert_input_error(&o, &["--layers", ".exr"]);
}
