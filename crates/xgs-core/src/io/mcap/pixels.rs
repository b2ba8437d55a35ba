//! Turns decoded ROS image messages into xgs pixels: 8-bit RGB for colour, metres for depth.
//!
//! Raw `Image`s honour `step` (rows may be padded) and `is_bigendian`; `CompressedImage`s go
//! through the image crate with size limits, so a forged header cannot ask for gigabytes.

use std::io::Cursor;

use image::{DynamicImage, ImageReader, Limits, RgbImage};

use crate::depth::DepthImage;
use crate::io::cdr::{RosCompressedImage, RosImage};

/// Largest side accepted from any image message.
const MAX_SIDE: u32 = 16384;

/// Whether an image topic carries colour or depth, judged from its first message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageRole {
    Color,
    Depth,
}

/// Role of a raw image from its `encoding`.
pub fn raw_role(encoding: &str) -> ImageRole {
    match encoding.to_ascii_lowercase().as_str() {
        "16uc1" | "mono16" | "32fc1" => ImageRole::Depth,
        _ => ImageRole::Color,
    }
}

const PNG_MAGIC: &[u8] = b"\x89PNG\r\n\x1a\n";

/// The PNG inside a compressed message: image_transport's `compressedDepth` puts a 12-byte
/// config header before it.
fn png_payload(data: &[u8]) -> Option<&[u8]> {
    if data.starts_with(PNG_MAGIC) {
        Some(data)
    } else {
        data.get(12..).filter(|d| d.starts_with(PNG_MAGIC))
    }
}

/// Role of a compressed image from its `format`, or, for a bare "png", from the PNG header
/// (16-bit grey is depth).
pub fn compressed_role(format: &str, data: &[u8]) -> ImageRole {
    let f = format.to_ascii_lowercase();
    if ["16uc1", "32fc1", "mono16", "compresseddepth"]
        .iter()
        .any(|k| f.contains(k))
    {
        return ImageRole::Depth;
    }
    // IHDR: bit depth at byte 24, colour type at 25 (0 = grey).
    match png_payload(data) {
        Some(p) if p.get(24) == Some(&16) && p.get(25) == Some(&0) => ImageRole::Depth,
        _ => ImageRole::Color,
    }
}

fn checked_rows(img: &RosImage, bpp: u32) -> Result<(usize, usize, usize), String> {
    let (w, h) = (img.width, img.height);
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(format!("image size {w}x{h} out of range"));
    }
    let row = w as u64 * bpp as u64;
    let step = img.step as u64;
    if step < row {
        return Err(format!("step {step} smaller than width {w} x {bpp} bytes"));
    }
    let need = step * (h as u64 - 1) + row;
    if (img.data.len() as u64) < need {
        return Err(format!(
            "{} data bytes, {w}x{h} with step {step} needs {need}",
            img.data.len()
        ));
    }
    Ok((row as usize, step as usize, h as usize))
}

fn rows<'a>(img: &'a RosImage, bpp: u32) -> Result<impl Iterator<Item = &'a [u8]> + 'a, String> {
    let (row, step, h) = checked_rows(img, bpp)?;
    let data = img.data;
    Ok((0..h).filter_map(move |y| data.get(y * step..y * step + row)))
}

/// A raw colour image as 8-bit RGB.
pub fn raw_to_rgb(img: &RosImage) -> Result<RgbImage, String> {
    let enc = img.encoding.to_ascii_lowercase();
    // (bytes per pixel, byte offsets of r, g, b)
    let (bpp, r, g, b) = match enc.as_str() {
        "rgb8" => (3, 0, 1, 2),
        "bgr8" => (3, 2, 1, 0),
        "rgba8" => (4, 0, 1, 2),
        "bgra8" => (4, 2, 1, 0),
        "mono8" | "8uc1" => (1, 0, 0, 0),
        other => {
            return Err(format!(
                "unsupported colour encoding '{other}' (want rgb8, bgr8, rgba8, bgra8, mono8)"
            ));
        }
    };
    // Sized only after `rows` has checked the dimensions against the data actually there.
    let rows = rows(img, bpp as u32)?;
    let mut out = Vec::with_capacity(img.width as usize * img.height as usize * 3);
    for row in rows {
        for px in row.chunks_exact(bpp) {
            out.extend_from_slice(&[px[r], px[g], px[b]]);
        }
    }
    RgbImage::from_raw(img.width, img.height, out).ok_or_else(|| "pixel count".to_string())
}

/// A raw depth image in metres: `16UC1`/`mono16` are millimetres, `32FC1` metres; zero,
/// negative and non-finite values become 0 (invalid).
pub fn raw_to_depth(img: &RosImage) -> Result<DepthImage, String> {
    let enc = img.encoding.to_ascii_lowercase();
    let be = img.is_bigendian;
    let mut data = Vec::new();
    match enc.as_str() {
        "16uc1" | "mono16" => {
            for row in rows(img, 2)? {
                for px in row.chunks_exact(2) {
                    let b = [px[0], px[1]];
                    let mm = if be {
                        u16::from_be_bytes(b)
                    } else {
                        u16::from_le_bytes(b)
                    };
                    data.push(mm as f32 * 1e-3);
                }
            }
        }
        "32fc1" => {
            for row in rows(img, 4)? {
                for px in row.chunks_exact(4) {
                    let b = [px[0], px[1], px[2], px[3]];
                    let m = if be {
                        f32::from_be_bytes(b)
                    } else {
                        f32::from_le_bytes(b)
                    };
                    data.push(if m.is_finite() && m > 0.0 { m } else { 0.0 });
                }
            }
        }
        other => {
            return Err(format!(
                "unsupported depth encoding '{other}' (want 16UC1, mono16, 32FC1)"
            ));
        }
    }
    Ok(DepthImage {
        width: img.width,
        height: img.height,
        data,
    })
}

fn decode_bytes(data: &[u8]) -> Result<DynamicImage, String> {
    let mut reader = ImageReader::new(Cursor::new(data))
        .with_guessed_format()
        .map_err(|e| e.to_string())?;
    let mut limits = Limits::default();
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    // Room for an 8K RGB frame; a forged header must not make every decode a 512 MiB one.
    limits.max_alloc = Some(128 << 20);
    reader.limits(limits);
    reader.decode().map_err(|e| format!("image decode: {e}"))
}

pub fn compressed_to_rgb(img: &RosCompressedImage) -> Result<RgbImage, String> {
    Ok(decode_bytes(img.data)?.to_rgb8())
}

/// A compressed depth image: a 16-bit grey PNG in millimetres (plain or `compressedDepth`).
pub fn compressed_to_depth(img: &RosCompressedImage) -> Result<DepthImage, String> {
    let png = png_payload(img.data)
        .ok_or_else(|| format!("depth format '{}' is not a PNG", img.format))?;
    match decode_bytes(png)? {
        DynamicImage::ImageLuma16(g) => Ok(DepthImage {
            width: g.width(),
            height: g.height(),
            data: g.as_raw().iter().map(|&mm| mm as f32 * 1e-3).collect(),
        }),
        other => Err(format!(
            "depth PNG is {:?}, want 16-bit grey",
            other.color()
        )),
    }
}
