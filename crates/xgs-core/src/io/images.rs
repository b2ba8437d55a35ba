//! Image decoding shared by the readers: 8-bit RGB, 16-bit single-channel PNG (depth, region
//! ids) and float EXR, each failure a typed error naming the file.

use std::path::Path;

use image::DynamicImage;

use crate::depth::DepthImage;
use crate::{Error, Result};

fn read_image(path: &Path) -> Result<DynamicImage> {
    let reader = image::ImageReader::open(path).map_err(|e| Error::io(path, e))?;
    let reader = reader
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?;
    reader
        .decode()
        .map_err(|e| Error::corrupt(path, format!("cannot decode image: {e}")))
}

/// Any decodable colour image, as 8-bit RGB.
pub fn read_rgb(path: &Path) -> Result<image::RgbImage> {
    Ok(read_image(path)?.into_rgb8())
}

/// A 16-bit single-channel image as `(width, height, values)`.
pub fn read_u16(path: &Path) -> Result<(u32, u32, Vec<u16>)> {
    match read_image(path)? {
        DynamicImage::ImageLuma16(img) => Ok((img.width(), img.height(), img.into_raw())),
        other => Err(Error::invalid(
            path,
            format!(
                "expected a 16-bit single-channel PNG, found {:?}",
                other.color()
            ),
        )),
    }
}

/// A 16-bit depth PNG at `scale` units per metre; 0 stays 0 (invalid).
pub fn read_depth_png(path: &Path, scale: f64) -> Result<DepthImage> {
    let (width, height, raw) = read_u16(path)?;
    let inv = 1.0 / scale;
    Ok(DepthImage {
        width,
        height,
        data: raw
            .into_iter()
            .map(|v| (f64::from(v) * inv) as f32)
            .collect(),
    })
}

/// The width and height of an image from its header, without decoding it.
pub fn dimensions(path: &Path) -> Result<(u32, u32)> {
    let reader = image::ImageReader::open(path).map_err(|e| Error::io(path, e))?;
    let reader = reader
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?;
    reader
        .into_dimensions()
        .map_err(|e| Error::corrupt(path, format!("cannot read image header: {e}")))
}

/// Channel names taken as "the" value of a multi-channel EXR, in order of preference.
const EXR_VALUE_CHANNELS: [&str; 4] = ["Y", "Z", "R", "depth"];

/// A single-channel float EXR (first layer) as `(width, height, values)`. A file with several
/// channels is accepted when one is named Y, Z, R or depth (tools often write depth as RGB).
pub fn read_exr(path: &Path) -> Result<(u32, u32, Vec<f32>)> {
    use exr::prelude::traits::*;
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .non_parallel()
        .from_file(path)
        .map_err(|e| match e {
            exr::error::Error::Io(io) if io.kind() == std::io::ErrorKind::NotFound => {
                Error::missing(path, "")
            }
            other => Error::corrupt(path, format!("cannot decode EXR: {other}")),
        })?;
    let layer = img.layer_data;
    let list = &layer.channel_data.list;
    let channel = if list.len() == 1 {
        list.first()
    } else {
        EXR_VALUE_CHANNELS.iter().find_map(|want| {
            list.iter()
                .find(|c| c.name.to_string().eq_ignore_ascii_case(want))
        })
    };
    let Some(channel) = channel else {
        let names: Vec<String> = list.iter().map(|c| c.name.to_string()).collect();
        return Err(Error::invalid(
            path,
            format!("expected one channel (or one named Y/Z/R/depth), found {names:?}"),
        ));
    };
    let (w, h) = (layer.size.width(), layer.size.height());
    let values: Vec<f32> = channel.sample_data.values_as_f32().collect();
    if values.len() != w * h {
        return Err(Error::corrupt(
            path,
            format!("{} samples for {w}×{h}", values.len()),
        ));
    }
    let (w, h) = (u32::try_from(w), u32::try_from(h));
    match (w, h) {
        (Ok(w), Ok(h)) => Ok((w, h, values)),
        _ => Err(Error::invalid(path, "image too large")),
    }
}

#[cfg(test)]
pub(crate) mod test_util {
    //! Writers for the test fixtures of every reader.
    use std::path::Path;

    pub fn write_rgb(path: &Path, w: u32, h: u32) {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        image::RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([(x * 7 % 256) as u8, (y * 5 % 256) as u8, 99])
        })
        .save(path)
        .unwrap();
    }

    pub fn write_u16(path: &Path, w: u32, h: u32, f: impl Fn(u32, u32) -> u16) {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(w, h, |x, y| {
            image::Luma([f(x, y)])
        })
        .save(path)
        .unwrap();
    }

    pub fn write_exr(path: &Path, w: usize, h: usize, f: impl Fn(usize, usize) -> f32) {
        use exr::prelude::*;
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        let values: Vec<f32> = (0..w * h).map(|i| f(i % w, i / w)).collect();
        let ch = AnyChannel::new("Y", FlatSamples::F32(values));
        let layer = Layer::new(
            (w, h),
            LayerAttributes::default(),
            Encoding::default(),
            AnyChannels::sort(SmallVec::from_vec(vec![ch])),
        );
        Image::from_layer(layer).write().to_file(path).unwrap();
    }

    pub fn write_garbage(path: &Path) {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, b"\x89PNG\r\n\x1a\n this is not really a png").unwrap();
    }
}
