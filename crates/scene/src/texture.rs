//! Texture images (PNG, JPEG) decoded into the core's linear
//! [`Texture`]s, with limits on their size checked before decoding.

use std::path::Path;

use lightmesh_core::glam::Vec3;
use lightmesh_core::scene::{Filter, MAX_TEXTURE_SIDE, Texture, Wrap};

use crate::input::{Budget, Decoded};

/// Most texels of one texture (8192 x 8192), checked before decoding.
pub const MAX_TEXELS: u64 = 1 << 26;

/// Why an image was not decoded.
pub enum DecodeError {
    /// Its texels (the number given) exceed what the scene has left.
    OverBudget(u64),
    /// Not PNG or JPEG, too large, or corrupt: a message.
    Other(String),
}

/// Decodes a PNG or JPEG image of sRGB colour into linear texels, refusing
/// images over [`MAX_TEXTURE_SIDE`] a side or [`MAX_TEXELS`] in all before
/// decoding them. Errors are messages for the caller to place.
pub fn decode_srgb(bytes: &[u8]) -> Result<(u32, u32, Vec<Vec3>), String> {
    decode_srgb_within(bytes, MAX_TEXELS).map_err(|e| match e {
        DecodeError::OverBudget(n) => format!("{n} texels is more than the limit of {MAX_TEXELS}"),
        DecodeError::Other(m) => m,
    })
}

/// [`decode_srgb`], also refusing (before decoding) an image of more than
/// `left` texels.
pub fn decode_srgb_within(bytes: &[u8], left: u64) -> Result<(u32, u32, Vec<Vec3>), DecodeError> {
    use image::{DynamicImage, ImageDecoder, ImageFormat, ImageReader, Limits};
    let other = |e: image::ImageError| DecodeError::Other(e.to_string());
    let mut reader = ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| DecodeError::Other(e.to_string()))?;
    if !matches!(reader.format(), Some(ImageFormat::Png | ImageFormat::Jpeg)) {
        return Err(DecodeError::Other(
            "is neither PNG nor JPEG (the formats lightmesh reads)".into(),
        ));
    }
    let mut limits = Limits::default();
    limits.max_image_width = Some(MAX_TEXTURE_SIDE);
    limits.max_image_height = Some(MAX_TEXTURE_SIDE);
    reader.limits(limits);
    let decoder = reader.into_decoder().map_err(other)?;
    let (w, h) = decoder.dimensions();
    let n = w as u64 * h as u64;
    if n == 0 || n > MAX_TEXELS {
        return Err(DecodeError::Other(format!(
            "{w}x{h} texels is empty or more than the limit of {MAX_TEXELS}"
        )));
    }
    if n > left {
        return Err(DecodeError::OverBudget(n));
    }
    let image = DynamicImage::from_decoder(decoder).map_err(other)?;
    let srgb = |c: f32| {
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    let texels = match image {
        DynamicImage::ImageLuma16(_)
        | DynamicImage::ImageLumaA16(_)
        | DynamicImage::ImageRgb16(_)
        | DynamicImage::ImageRgba16(_) => {
            let lut: Vec<f32> = (0..=u16::MAX).map(|v| srgb(v as f32 / 65535.0)).collect();
            image
                .to_rgb16()
                .pixels()
                .map(|p| Vec3::new(lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize]))
                .collect()
        }
        _ => {
            let lut: Vec<f32> = (0..=u8::MAX).map(|v| srgb(v as f32 / 255.0)).collect();
            image
                .to_rgb8()
                .pixels()
                .map(|p| Vec3::new(lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize]))
                .collect()
        }
    };
    Ok((w, h, texels))
}

/// A texture of the decoded image `image` with its sampler's settings.
pub fn texture(image: &Decoded, name: &str, wrap: [Wrap; 2], filter: Filter) -> Texture {
    Texture {
        name: name.to_string(),
        width: image.width,
        height: image.height,
        texels: image.texels.clone(),
        wrap_u: wrap[0],
        wrap_v: wrap[1],
        filter,
    }
}

/// Decodes an image file's bytes (PNG or JPEG, told apart by their
/// content) into a texture of sRGB-encoded colour made linear
/// ([`decode_srgb`]).
pub fn decode_texture(
    bytes: &[u8],
    name: &str,
    wrap: [Wrap; 2],
    filter: Filter,
) -> Result<Texture, String> {
    let (width, height, texels) = decode_srgb(bytes)?;
    let image = Decoded {
        width,
        height,
        texels: texels.into(),
    };
    Ok(texture(&image, name, wrap, filter))
}

/// The texture of an image file, read and decoded through the scene's
/// `budget` (each distinct image once); a missing file says so.
pub(crate) fn read_texture(
    budget: &Budget,
    path: &Path,
    name: &str,
    wrap: [Wrap; 2],
    filter: Filter,
) -> Result<Texture, String> {
    let bytes = budget.read(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => format!("{}: file not found", path.display()),
        _ => format!("{}: cannot read the file: {e}", path.display()),
    })?;
    let image = budget
        .image(&bytes)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(texture(&image, name, wrap, filter))
}

#[cfg(test)]
mod tests {
    use super::*;

    use std::io::Cursor;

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
        assert!(decode_texture(&p, "t", [Wrap::Repeat; 2], Filter::Linear).is_err());
    }
}
