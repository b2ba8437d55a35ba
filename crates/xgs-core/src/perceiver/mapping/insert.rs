//! Map growth and pruning rules on the CPU: back-projecting new Gaussians from a depth map
//! where the map is thin, and the masks that remove occluders, near-transparent and oversized
//! Gaussians, with [`compact`] to apply them to every array of a [`Gaussians`].
//!
//! Pixels follow [`Intrinsics`]' OpenCV convention (integer coordinates are pixel centres); a
//! pixel `(u, v)` at depth `z` is `z · ((u − cx)/fx, (v − cy)/fy, 1)` in the camera frame. New
//! Gaussians start as MonoGS/SplaTAM initialise them: isotropic, one pixel footprint at their
//! depth times the downsample factor, opacity 0.5, colour the pixel's RGB as degree-0 SH.

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand::seq::index::sample;
use xgs_raster::{Gaussians, SH_C0};

use crate::camera::Intrinsics;
use crate::depth::DepthImage;
use crate::error::Source;
use crate::perceiver::config::{MappingConfig, Sampling};
use crate::se3::Pose;
use crate::{Error, Result};

/// The observation one insertion works from.
#[derive(Clone, Copy, Debug)]
pub struct InsertInput<'a> {
    /// The keyframe's image.
    pub rgb: &'a image::RgbImage,
    /// Sensor or prior depth in metres, 0 = invalid; same size as `rgb`.
    pub depth: &'a DepthImage,
    /// Pinhole intrinsics of this size (the frame is undistorted already).
    pub intrinsics: &'a Intrinsics,
    /// The keyframe's pose.
    pub camera_to_world: &'a Pose,
    /// Rendered `(alpha, depth)` of the current map from this pose, full resolution, as
    /// `RenderOutput` gives them: depth is the expected depth Σwᵢzᵢ, *not* divided by alpha.
    /// `None` for an empty map (every valid pixel is thin).
    pub rendered: Option<(&'a [f32], &'a [f32])>,
    /// Named in errors (the frame's file).
    pub source: &'a Source,
}

impl InsertInput<'_> {
    fn check(&self) -> Result<(usize, usize)> {
        let (w, h) = (self.depth.width, self.depth.height);
        let n = w as usize * h as usize;
        if self.rgb.width() != w || self.rgb.height() != h {
            return Err(Error::mismatch(
                self.source,
                format!(
                    "RGB is {}×{}, depth {w}×{h}",
                    self.rgb.width(),
                    self.rgb.height()
                ),
            ));
        }
        if self.intrinsics.width != w || self.intrinsics.height != h {
            return Err(Error::mismatch(
                self.source,
                format!(
                    "intrinsics are for {}×{}, depth is {w}×{h}",
                    self.intrinsics.width, self.intrinsics.height
                ),
            ));
        }
        if self.depth.data.len() != n {
            return Err(Error::mismatch(
                self.source,
                format!("depth has {} values for {w}×{h}", self.depth.data.len()),
            ));
        }
        if let Some((a, d)) = self.rendered
            && (a.len() != n || d.len() != n)
        {
            return Err(Error::mismatch(
                self.source,
                format!(
                    "rendered alpha/depth have {}/{} values for {w}×{h}",
                    a.len(),
                    d.len()
                ),
            ));
        }
        self.intrinsics.validate(self.source)?;
        Ok((w as usize, h as usize))
    }
}

fn valid_depth(z: f32) -> bool {
    z.is_finite() && z > 0.0
}

/// Per pixel: valid observed depth and the map is thin there — rendered alpha below
/// `cfg.thin_alpha`, or the rendered surface depth (Σwz / alpha) off the observed depth by
/// more than `cfg.insert_depth_error` × observed depth.
pub fn insertion_mask(input: &InsertInput, cfg: &MappingConfig) -> Result<Vec<bool>> {
    input.check()?;
    let thin = cfg.thin_alpha as f32;
    let rel = cfg.insert_depth_error as f32;
    Ok(input
        .depth
        .data
        .iter()
        .enumerate()
        .map(|(i, &z)| {
            if !valid_depth(z) {
                return false;
            }
            let Some((alpha, depth)) = input.rendered else {
                return true;
            };
            let (a, d) = (alpha[i], depth[i]);
            if !(a.is_finite() && d.is_finite()) || a < thin {
                return true;
            }
            (d / a - z).abs() > rel * z
        })
        .collect())
}

/// Pixel indices of `mask` kept by the downsampling: a stride grid (rows and columns that are
/// multiples of the factor), or a seeded random `1/factor²` of the selected pixels.
pub fn downsample(mask: &[bool], width: usize, cfg: &MappingConfig, seed: u64) -> Vec<usize> {
    let f = cfg.insert_downsample.max(1) as usize;
    let selected = mask.iter().enumerate().filter(|&(_, &m)| m).map(|(i, _)| i);
    match cfg.insert_sampling {
        Sampling::Stride => selected
            .filter(|&i| {
                width > 0 && (i % width).is_multiple_of(f) && (i / width).is_multiple_of(f)
            })
            .collect(),
        Sampling::Random => {
            let all: Vec<usize> = selected.collect();
            let k = all.len().div_ceil(f * f);
            let mut rng = StdRng::seed_from_u64(seed);
            let mut picked: Vec<usize> = sample(&mut rng, all.len(), k)
                .into_iter()
                .map(|j| all[j])
                .collect();
            picked.sort_unstable();
            picked
        }
    }
}

/// Back-projects new Gaussians where the map is thin ([`insertion_mask`], then
/// [`downsample`]) and appends them to `out` (whatever its SH degree and feature channels:
/// higher SH bands and features start at 0). Returns how many were added.
pub fn back_project(
    input: &InsertInput,
    cfg: &MappingConfig,
    seed: u64,
    out: &mut Gaussians,
) -> Result<usize> {
    let (w, _) = input.check()?;
    out.validate()
        .map_err(|e| Error::Invariant(format!("back_project: map arrays disagree: {e}")))?;
    let mask = insertion_mask(input, cfg)?;
    let pixels = downsample(&mask, w, cfg, seed);
    let k = input.intrinsics;
    let focal = 0.5 * (k.fx + k.fy);
    let factor = cfg.insert_downsample.max(1) as f64;
    let coeffs = out.sh_coeffs();
    let channels = out.channels as usize;
    for &i in &pixels {
        let (u, v) = ((i % w) as u32, (i / w) as u32);
        let z = input.depth.data[i] as f64;
        let p_c = nalgebra::Point3::new(
            (u as f64 - k.cx) / k.fx * z,
            (v as f64 - k.cy) / k.fy * z,
            z,
        );
        let p_w = input.camera_to_world * p_c;
        let rgb = input.rgb.get_pixel(u, v).0.map(|c| c as f32 / 255.0);
        let log_s = (z / focal * factor).ln() as f32;
        out.means.push([p_w.x as f32, p_w.y as f32, p_w.z as f32]);
        out.quats.push([1.0, 0.0, 0.0, 0.0]);
        out.log_scales.push([log_s; 3]);
        // logit(0.5) = 0: MonoGS's initial opacity.
        out.opacity_logits.push(0.0);
        out.sh.push(rgb.map(|c| (c - 0.5) / SH_C0));
        out.sh.extend(std::iter::repeat_n([0.0; 3], coeffs - 1));
        out.features.extend(std::iter::repeat_n(0.0, channels));
    }
    Ok(pixels.len())
}

/// For each Gaussian: its camera-frame depth `z` and the observed depth at the pixel its
/// centre projects to (nearest pixel; 0 when behind the camera, outside the image or the
/// depth there is invalid). Feeds [`occluder_mask`].
pub fn centre_depths(
    means: &[[f32; 3]],
    intrinsics: &Intrinsics,
    camera_to_world: &Pose,
    depth: &DepthImage,
) -> (Vec<f32>, Vec<f32>) {
    let to_cam = camera_to_world.inverse();
    let (w, h) = (depth.width as i64, depth.height as i64);
    means
        .iter()
        .map(|m| {
            let p = to_cam * nalgebra::Point3::new(m[0] as f64, m[1] as f64, m[2] as f64);
            if p.z.is_nan() || p.z <= 0.0 {
                return (p.z as f32, 0.0);
            }
            let u = (intrinsics.fx * p.x / p.z + intrinsics.cx).round();
            let v = (intrinsics.fy * p.y / p.z + intrinsics.cy).round();
            let obs = if u >= 0.0 && v >= 0.0 && (u as i64) < w && (v as i64) < h {
                let z = depth
                    .data
                    .get(v as usize * w as usize + u as usize)
                    .copied()
                    .unwrap_or(0.0);
                if valid_depth(z) { z } else { 0.0 }
            } else {
                0.0
            };
            (p.z as f32, obs)
        })
        .unzip()
}

/// Occluder pruning (paper: 10% margin): `true` for a Gaussian in front of the camera whose
/// depth is less than `(1 − margin)` × the observed depth at its centre. A Gaussian with no
/// valid observation (0) is never an occluder. Callers usually AND this with "touched in this
/// keyframe" so only Gaussians that actually render there are judged.
pub fn occluder_mask(gaussian_depths: &[f32], observed: &[f32], margin: f32) -> Vec<bool> {
    gaussian_depths
        .iter()
        .zip(observed)
        .map(|(&g, &o)| valid_depth(o) && g > 0.0 && g < (1.0 - margin) * o)
        .collect()
}

/// `true` for a Gaussian to prune: opacity `sigmoid(logit)` below `min_opacity`, largest scale
/// above `max_scale` (metres: the config's fraction times the scene extent), or any
/// non-finite parameter.
pub fn prune_mask(
    opacity_logits: &[f32],
    log_scales: &[[f32; 3]],
    max_scale: f32,
    min_opacity: f32,
) -> Vec<bool> {
    let max_log = max_scale.ln();
    opacity_logits
        .iter()
        .zip(log_scales)
        .map(|(&o, s)| {
            let opacity = 1.0 / (1.0 + (-o).exp());
            let biggest = s[0].max(s[1]).max(s[2]);
            !(o.is_finite() && s.iter().all(|x| x.is_finite()))
                || opacity < min_opacity
                || biggest > max_log
        })
        .collect()
}

/// Keeps Gaussian `i` iff `keep[i]`, in every array (means, quats, scales, opacities, all SH
/// coefficients, features), preserving order. Errors when `keep` or the arrays disagree in
/// length, leaving `g` untouched.
pub fn compact(g: &mut Gaussians, keep: &[bool]) -> Result<()> {
    g.validate()
        .map_err(|e| Error::Invariant(format!("compact: map arrays disagree: {e}")))?;
    if keep.len() != g.len() {
        return Err(Error::Invariant(format!(
            "compact: keep mask has {} entries for {} Gaussians",
            keep.len(),
            g.len()
        )));
    }
    fn filter<T: Copy>(v: &mut Vec<T>, keep: &[bool], per: usize) {
        if per == 0 {
            return;
        }
        let old = std::mem::take(v);
        *v = old
            .chunks(per)
            .zip(keep)
            .filter(|&(_, &k)| k)
            .flat_map(|(c, _)| c.iter().copied())
            .collect();
    }
    let (coeffs, channels) = (g.sh_coeffs(), g.channels as usize);
    filter(&mut g.means, keep, 1);
    filter(&mut g.quats, keep, 1);
    filter(&mut g.log_scales, keep, 1);
    filter(&mut g.opacity_logits, keep, 1);
    filter(&mut g.sh, keep, coeffs);
    filter(&mut g.features, keep, channels);
    Ok(())
}
