//! Texture images (PNG, JPEG) decoded into the core's linear
//! [`Texture`]s, with limits on their size checked before decoding.

use std::io::Cursor;
use std::path::Path;

use image::{ImageReader, Limits};
use lightmesh_core::glam::Vec3;
use lightmesh_core::scene::{Filter, MAX_TEXTURE_SIDE, Texture, Wrap};

/// The sRGB transfer function undone, for an 8-bit channel.
fn srgb_to_linear(c: u8) -> f32 {
    let c = c as f32 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Decodes an image file's bytes (PNG or JPEG, told apart by their
/// content) into a texture of sRGB-encoded colour made linear. Images larger
/// than [`MAX_TEXTURE_SIDE`] on a side are refused from their header, before
/// anything is allocated for their pixels.
pub fn decode_texture(
    bytes: &[u8],
    name: &str,
    wrap: [Wrap; 2],
    filter: Filter,
) -> Result<Texture, String> {
    let mut reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| format!("cannot read the image: {e}"))?;
    if reader.format().is_none() {
        return Err("not a PNG or JPEG image".into());
    }
    let mut limits = Limits::default();
    limits.max_image_width = Some(MAX_TEXTURE_SIDE);
    limits.max_image_height = Some(MAX_TEXTURE_SIDE);
    limits.max_alloc = Some(1 << 30);
    reader.limits(limits);
    let img = reader
        .decode()
        .map_err(|e| format!("cannot decode the image: {e}"))?
        .into_rgb8();
    let table: Vec<f32> = (0..=255).map(srgb_to_linear).collect();
    let texels = img
        .pixels()
        .map(|p| {
            Vec3::new(
                table[p[0] as usize],
                table[p[1] as usize],
                table[p[2] as usize],
            )
        })
        .collect();
    Ok(Texture {
        name: name.to_string(),
        width: img.width(),
        height: img.height(),
        texels,
        wrap_u: wrap[0],
        wrap_v: wrap[1],
        filter,
    })
}

/// [`decode_texture`] of a file; a missing file says so.
pub fn read_texture(
    path: &Path,
    name: &str,
    wrap: [Wrap; 2],
    filter: Filter,
) -> Result<Texture, String> {
    let bytes = std::fs::read(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => format!("{}: file not found", path.display()),
        _ => format!("{}: cannot read the file: {e}", path.display()),
    })?;
    decode_texture(&bytes, name, wrap, filter).map_err(|e| format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png(w: u32, h: u32, rgb: [u8; 3]) -> Vec<u8> {
        let img = image::RgbImage::from_pixel(w, h, image::Rgb(rgb));
        let mut out = Vec::new();
        img.write_to(&mut Cursor::new(&mut out), image::ImageFormat::Png)
            .unwrap();
        out
    }

    #[test]
    fn decodes_srgb_to_linear() {
        let t = decode_texture(
            &png(3, 2, [255, 188, 0]),
            "t",
            [Wrap::Repeat; 2],
            Filter::Linear,
        )
        .unwrap();
        assert_eq!((t.width, t.height, t.texels.len()), (3, 2, 6));
        assert!((t.texels[0].x - 1.0).abs() < 1e-6);
        // sRGB 188 is about 0.5 linear.
        assert!((t.texels[0].y - 0.5).abs() < 0.01);
        assert_eq!(t.texels[0].z, 0.0);
    }

    #[test]
    fn refuses_garbage_and_truncated_images() {
        assert!(decode_texture(b"not an image", "t", [Wrap::Repeat; 2], Filter::Linear).is_err());
        let p = png(8, 8, [1, 2, 3]);
        for len in [8, 20, p.len() / 2] {
            assert!(
                decode_texture(&p[..len], "t", [Wrap::Repeat; 2], Filter::Linear).is_err(),
                "{len}"
            );
        }
    }

    #[test]
    fn refuses_huge_declared_sizes_from_the_header() {
        // A PNG header declaring 100000 x 100000 pixels, and nothing else.
        let mut p = png(1, 1, [0, 0, 0]);
        p[16..20].copy_from_slice(&100_000u32.to_be_bytes());
        p[20..24].copy_from_slice(&100_000u32.to_be_bytes());
        let e = decode_texture(&p, "t", [Wrap::Repeat; 2], Filter::Linear).unwrap_err();
        assert!(e.contains("decode"), "{e}");
    }
}
