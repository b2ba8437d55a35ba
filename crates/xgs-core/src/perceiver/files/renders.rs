//! Keyframe render images for a run's `renders/` folder: one PNG per keyframe with three
//! panels side by side — ground truth | render | depth — so a person can see at a glance where
//! the map is wrong.
//!
//! The depth panel shows the rasterizer's expected depth divided by its alpha (the depth of the
//! surface seen, not the alpha-weighted sum), coloured with the turbo colormap over the 2nd–98th
//! percentile of valid depths so that a few stray far pixels do not wash the panel out. Pixels
//! with too little alpha, or whose depth is not a positive finite number, are black.

use std::io::Cursor;
use std::path::Path;

use crate::io::write_atomic;
use crate::{Error, Result};

/// Below this alpha the pixel is treated as empty: the division would amplify noise.
pub const MIN_ALPHA: f32 = 1e-3;

/// The percentiles that bound the depth colour range.
pub const DEPTH_PERCENTILES: (f64, f64) = (0.02, 0.98);

/// Turbo colormap (Mikhailov 2019, polynomial fit) at `t` in [0, 1] (clamped), as 8-bit RGB.
pub fn turbo(t: f32) -> [u8; 3] {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    } as f64;
    let poly = |c: [f64; 6]| c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))));
    let r = poly([
        0.13572138,
        4.61539260,
        -42.66032258,
        132.13108234,
        -152.94239396,
        59.28637943,
    ]);
    let g = poly([
        0.09140261,
        2.19418839,
        4.84296658,
        -14.18503333,
        4.27729857,
        2.82956604,
    ]);
    let b = poly([
        0.10667330,
        12.64194608,
        -60.58204836,
        110.36276771,
        -89.90310912,
        27.34824973,
    ]);
    [r, g, b].map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8)
}

/// Surface depth of each pixel (`depth / alpha`), `None` where it is not usable.
pub fn surface_depth(render_depth: &[f32], alpha: &[f32]) -> Vec<Option<f32>> {
    render_depth
        .iter()
        .zip(alpha)
        .map(|(&d, &a)| {
            let z = d / a;
            (a.is_finite() && a >= MIN_ALPHA && z.is_finite() && z > 0.0).then_some(z)
        })
        .collect()
}

/// The (lo, hi) colour range: the [`DEPTH_PERCENTILES`] of the valid depths (nearest rank).
pub fn depth_range(depths: &[Option<f32>]) -> Option<(f32, f32)> {
    let mut v: Vec<f32> = depths.iter().flatten().copied().collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f32::total_cmp);
    let at = |p: f64| {
        let i = (p * (v.len() - 1) as f64).round() as usize;
        v.get(i.min(v.len() - 1)).copied()
    };
    Some((at(DEPTH_PERCENTILES.0)?, at(DEPTH_PERCENTILES.1)?))
}

/// The colour of depth `z` in the range `(lo, hi)`; a flat range maps to the middle colour.
pub fn depth_colour(z: f32, (lo, hi): (f32, f32)) -> [u8; 3] {
    let t = if hi > lo { (z - lo) / (hi - lo) } else { 0.5 };
    turbo(t)
}

/// A rendered colour in [0, 1] as 8 bits (NaN → 0).
fn to_u8(c: f32) -> u8 {
    if c.is_finite() {
        (c.clamp(0.0, 1.0) * 255.0).round() as u8
    } else {
        0
    }
}

/// The three-panel image (3·w × h) without writing it.
pub fn keyframe_panels(
    path: &Path,
    gt: &image::RgbImage,
    render_rgb: &[[f32; 3]],
    render_depth: &[f32],
    alpha: &[f32],
) -> Result<image::RgbImage> {
    let (w, h) = gt.dimensions();
    if w == 0 || h == 0 {
        return Err(Error::invalid(path, "ground-truth image is empty"));
    }
    let n = w as usize * h as usize;
    for (what, len) in [
        ("render colour", render_rgb.len()),
        ("render depth", render_depth.len()),
        ("alpha", alpha.len()),
    ] {
        if len != n {
            return Err(Error::mismatch(
                path,
                format!("{what} has {len} pixels, the ground truth is {w}×{h} = {n}"),
            ));
        }
    }
    let Some(out_w) = w.checked_mul(3) else {
        return Err(Error::invalid(path, format!("image {w}×{h} too wide")));
    };
    let depth = surface_depth(render_depth, alpha);
    let range = depth_range(&depth).unwrap_or((0.0, 1.0));
    let mut out = image::RgbImage::new(out_w, h);
    for (i, ((c, z), g)) in render_rgb.iter().zip(&depth).zip(gt.pixels()).enumerate() {
        let (x, y) = ((i % w as usize) as u32, (i / w as usize) as u32);
        out.put_pixel(x, y, *g);
        out.put_pixel(w + x, y, image::Rgb(c.map(to_u8)));
        let d = z.map_or([0, 0, 0], |z| depth_colour(z, range));
        out.put_pixel(2 * w + x, y, image::Rgb(d));
    }
    Ok(out)
}

/// Writes the ground truth | render | depth PNG of one keyframe to `path` (atomically; the
/// parent folder is created). `render_*` and `alpha` are row-major at the ground truth's size.
pub fn write_keyframe_render(
    path: &Path,
    gt: &image::RgbImage,
    render_rgb: &[[f32; 3]],
    render_depth: &[f32],
    alpha: &[f32],
) -> Result<()> {
    let img = keyframe_panels(path, gt, render_rgb, render_depth, alpha)?;
    write_png_atomic(path, &img)
}

/// Gain of the error panel: an absolute error of 1/4 (mean over R, G, B) is full scale.
pub const ERROR_GAIN: f32 = 4.0;

/// A held-out frame's three panels (3·w × h): ground truth | render | error, the error being
/// the mean absolute colour difference × [`ERROR_GAIN`] in the turbo colormap; pixels the
/// image does not observe (`observed` false) are black in the error panel.
pub fn heldout_panels(
    path: &Path,
    gt: &image::RgbImage,
    render_rgb: &[[f32; 3]],
    observed: Option<&[bool]>,
) -> Result<image::RgbImage> {
    let (w, h) = gt.dimensions();
    let n = w as usize * h as usize;
    if n == 0 {
        return Err(Error::invalid(path, "ground-truth image is empty"));
    }
    if render_rgb.len() != n || observed.is_some_and(|m| m.len() != n) {
        return Err(Error::mismatch(
            path,
            format!(
                "render has {} pixels, mask {}, the ground truth is {w}×{h} = {n}",
                render_rgb.len(),
                observed.map_or(n, <[bool]>::len)
            ),
        ));
    }
    let Some(out_w) = w.checked_mul(3) else {
        return Err(Error::invalid(path, format!("image {w}×{h} too wide")));
    };
    let mut out = image::RgbImage::new(out_w, h);
    for (i, (c, g)) in render_rgb.iter().zip(gt.pixels()).enumerate() {
        let (x, y) = ((i % w as usize) as u32, (i / w as usize) as u32);
        out.put_pixel(x, y, *g);
        let r = c.map(to_u8);
        out.put_pixel(w + x, y, image::Rgb(r));
        let e = if observed.is_none_or(|m| m[i]) {
            let err: f32 = (0..3)
                .map(|k| (f32::from(r[k]) - f32::from(g.0[k])).abs() / 255.0)
                .sum::<f32>()
                / 3.0;
            turbo(err * ERROR_GAIN)
        } else {
            [0, 0, 0]
        };
        out.put_pixel(2 * w + x, y, image::Rgb(e));
    }
    Ok(out)
}

/// Encodes `img` as PNG and writes it atomically (the parent folder is created).
pub fn write_png_atomic(path: &Path, img: &image::RgbImage) -> Result<()> {
    let mut buf = Cursor::new(Vec::new());
    img.write_to(&mut buf, image::ImageFormat::Png)
        .map_err(|e| Error::invalid(path, format!("PNG encoding: {e}")))?;
    if let Some(dir) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    write_atomic(path, &buf.into_inner())
}

#[cfg(test)]
#[path = "renders_tests.rs"]
mod tests;
