//! The small writers every synthetic layout shares: PNG bytes of a view's colour or of 16-bit
//! data, and folders.

use std::io::Cursor;
use std::path::Path;

use super::room::View;
use crate::{Error, Result};

pub(crate) fn png_rgb(view: &View, w: u32, h: u32, path: &Path) -> Result<Vec<u8>> {
    let raw: Vec<u8> = view
        .rgb
        .iter()
        .flat_map(|p| p.map(|c| (c * 255.0).round().clamp(0.0, 255.0) as u8))
        .collect();
    let img =
        image::RgbImage::from_raw(w, h, raw).ok_or_else(|| Error::invalid(path, "image size"))?;
    encode(img, path)
}

pub(crate) fn png_u16(data: Vec<u16>, w: u32, h: u32, path: &Path) -> Result<Vec<u8>> {
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(w, h, data)
        .ok_or_else(|| Error::invalid(path, "image size"))?;
    encode(img, path)
}

fn encode<P, C>(img: image::ImageBuffer<P, C>, path: &Path) -> Result<Vec<u8>>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
    C: std::ops::Deref<Target = [P::Subpixel]>,
{
    let mut buf = Cursor::new(Vec::new());
    img.write_to(&mut buf, image::ImageFormat::Png)
        .map_err(|e| Error::invalid(path, format!("PNG encoding: {e}")))?;
    Ok(buf.into_inner())
}

pub(crate) fn mkdir(p: &Path) -> Result<()> {
    std::fs::create_dir_all(p).map_err(|e| Error::io(p, e))
}
