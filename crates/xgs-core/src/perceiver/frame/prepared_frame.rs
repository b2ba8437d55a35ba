//! What one frame gives the optimisers: linear RGB in [0, 1], the depth that drives geometry in
//! this mode (sensor, prior, or none), and the exposure correction that maps the camera's
//! colours onto the map's.
//! ([`Exposure`], from [`super::exposure`], is applied to the target, never the render.)

use std::sync::Arc;

use super::exposure::Exposure;

use crate::depth::DepthImage;
use crate::io::Frame;
use crate::perceiver::config::Mode;
use crate::{Error, Result};

/// An 8-bit image as row-major colours in [0, 1].
pub fn unit_rgb(img: &image::RgbImage) -> Vec<[f32; 3]> {
    img.pixels()
        .map(|p| p.0.map(|c| c as f32 / 255.0))
        .collect()
}

/// `(λ_rgb, λ_depth)` of the tracking and mapping losses in `mode`: the RGB-D weights, or
/// photometric + the prior-depth weight, or photometric alone.
pub fn loss_weights(cfg: &crate::perceiver::config::TrackingConfig, mode: Mode) -> (f64, f64) {
    match mode {
        Mode::Rgbd => (cfg.rgb_weight, cfg.depth_weight),
        Mode::RgbPrior => (1.0, cfg.prior_depth_weight),
        Mode::Rgb => (1.0, 0.0),
    }
}

/// A frame as the optimisers see it.
pub struct PreparedFrame {
    /// Position in the stream (0-based).
    pub index: usize,
    /// Timestamp (seconds).
    pub stamp: f64,
    /// The 8-bit image (kept for keyframes and held-out evaluation).
    pub rgb: image::RgbImage,
    /// The observed colours in [0, 1], before exposure correction.
    pub colour: Vec<[f32; 3]>,
    /// Geometry depth of this mode: sensor (RGB-D), prior (RGB + prior), none (RGB).
    pub depth: Option<DepthImage>,
    /// The prior's camera-to-world pose, when it has one.
    pub prior_pose: Option<crate::se3::Pose>,
    /// Ground-truth camera-to-world pose, when the dataset has one.
    pub gt_pose: Option<crate::se3::Pose>,
    /// The frame's semantic input, for the semantic phase when it becomes a keyframe.
    pub semantic: Option<crate::io::frame::SemanticInput>,
    /// Pixels that hold an observation ([`Frame::observed`]); `None`: all of them.
    pub observed: Option<Arc<[bool]>>,
    /// Why the frame cannot be tracked (bad depth values, set to 0 here), if it cannot.
    pub unusable: Option<String>,
}

impl PreparedFrame {
    /// Checks the frame against the sequence's size and picks the depth for `mode`.
    pub fn new(frame: Frame, width: u32, height: u32, mode: Mode) -> Result<PreparedFrame> {
        check_sizes(&frame, width, height)?;
        let mut depth = mode_depth(&frame, mode)?;
        // A sensor glitch in one frame should not end a run: the frame is not tracked or
        // mapped (the Perceiver marks it lost, naming why), and nothing non-finite goes on.
        let mut unusable = None;
        if let Some(d) = &mut depth
            && d.data.iter().any(|z| !z.is_finite() || *z < 0.0)
        {
            unusable = Some(format!(
                "{}: depth has NaN, infinite or negative values",
                frame.source.display()
            ));
            d.data.iter_mut().for_each(|z| {
                if !(z.is_finite() && *z > 0.0) {
                    *z = 0.0;
                }
            });
        }
        let colour = unit_rgb(&frame.rgb);
        Ok(PreparedFrame {
            index: frame.index,
            stamp: frame.timestamp,
            colour,
            depth,
            prior_pose: frame.prior.as_ref().and_then(|p| p.pose),
            gt_pose: frame.gt_pose,
            semantic: frame.semantic,
            rgb: frame.rgb,
            observed: frame.observed,
            unusable,
        })
    }

    /// The GPU target: exposure-corrected colour and depth (0 = invalid). In RGB-only mode the
    /// depth channel is 1 everywhere so the loss's depth mask reduces to the alpha mask (its
    /// weight is 0 there).
    pub fn target_data(&self, exposure: &Exposure) -> (Vec<[f32; 3]>, Vec<f32>) {
        let rgb = self.colour.iter().map(|&c| exposure.correct(c)).collect();
        let depth = match &self.depth {
            Some(d) => d.data.clone(),
            None => vec![1.0; self.colour.len()],
        };
        (rgb, depth)
    }
}

/// Shrinks a frame by an integer factor `f` (the camera shrinks with
/// [`Intrinsics::scaled_to`](crate::camera::Intrinsics::scaled_to)): RGB by box averaging,
/// depths (sensor and prior) by the median of each block's valid values, so no depth is
/// invented between a foreground and a background surface.
pub fn downscale(mut frame: Frame, f: u32) -> Frame {
    if f <= 1 {
        return frame;
    }
    let (w, h) = (frame.rgb.width() / f, frame.rgb.height() / f);
    let src_w = frame.rgb.width();
    let src = &frame.rgb;
    frame.rgb = image::RgbImage::from_fn(w, h, |x, y| {
        let mut acc = [0u32; 3];
        for dy in 0..f {
            for dx in 0..f {
                let p = src.get_pixel(x * f + dx, y * f + dy).0;
                for c in 0..3 {
                    acc[c] += p[c] as u32;
                }
            }
        }
        let n = f * f;
        image::Rgb(acc.map(|v| ((v + n / 2) / n) as u8))
    });
    frame.depth = frame.depth.map(|d| downscale_depth(&d, f));
    // A block is observed only whole: a partly unobserved one averaged in black.
    frame.observed = frame.observed.map(|m| {
        let sw = src_w as usize;
        (0..h as usize)
            .flat_map(|y| (0..w as usize).map(move |x| (x, y)))
            .map(|(x, y)| {
                (0..f as usize).all(|dy| {
                    (0..f as usize).all(|dx| m[(y * f as usize + dy) * sw + x * f as usize + dx])
                })
            })
            .collect()
    });
    if let Some(p) = &mut frame.prior {
        p.depth = p.depth.take().map(|d| downscale_depth(&d, f));
        p.confidence = p.confidence.take().map(|d| downscale_depth(&d, f));
    }
    // Region ids shrink by nearest sampling (ids cannot be averaged); dense maps are
    // already coarse and stay as they are.
    if let Some(crate::io::frame::SemanticInput::Regions {
        width,
        height,
        region_ids,
        ..
    }) = &mut frame.semantic
    {
        let (w, h) = (*width / f, *height / f);
        let src = std::mem::take(region_ids);
        *region_ids = (0..h)
            .flat_map(|y| {
                let src = &src;
                let row = (y * f) as usize * *width as usize;
                (0..w).map(move |x| src[row + (x * f) as usize])
            })
            .collect();
        (*width, *height) = (w, h);
    }
    frame
}

fn downscale_depth(d: &DepthImage, f: u32) -> DepthImage {
    let (w, h) = (d.width / f, d.height / f);
    let mut data = Vec::with_capacity((w * h) as usize);
    let mut block = Vec::with_capacity((f * f) as usize);
    for y in 0..h {
        for x in 0..w {
            block.clear();
            for dy in 0..f {
                for dx in 0..f {
                    let z = d.get(x * f + dx, y * f + dy);
                    if z > 0.0 && z.is_finite() {
                        block.push(z);
                    }
                }
            }
            data.push(if block.is_empty() {
                0.0
            } else {
                let mid = (block.len() - 1) / 2;
                *block.select_nth_unstable_by(mid, f32::total_cmp).1
            });
        }
    }
    DepthImage {
        width: w,
        height: h,
        data,
    }
}

/// Every array of the frame must match its size, on every frame (a reader, a downscale or a
/// caller with arrays can get one wrong after the first frame).
fn check_sizes(frame: &Frame, width: u32, height: u32) -> Result<()> {
    let src = &frame.source;
    if frame.rgb.width() != width || frame.rgb.height() != height {
        return Err(Error::mismatch(
            src,
            format!(
                "frame is {}×{}, the sequence's camera {width}×{height}",
                frame.rgb.width(),
                frame.rgb.height()
            ),
        ));
    }
    let prior = frame.prior.as_ref();
    for (name, d) in [
        ("sensor depth", frame.depth.as_ref()),
        ("prior depth", prior.and_then(|p| p.depth.as_ref())),
        (
            "prior confidence",
            prior.and_then(|p| p.confidence.as_ref()),
        ),
    ] {
        if let Some(d) = d
            && (d.width != width
                || d.height != height
                || d.data.len() != d.width as usize * d.height as usize)
        {
            return Err(Error::mismatch(
                src,
                format!("{name} is {}×{}, RGB {width}×{height}", d.width, d.height),
            ));
        }
    }
    if let Some(crate::io::frame::SemanticInput::Regions {
        width: rw,
        height: rh,
        region_ids,
        ..
    }) = &frame.semantic
        && (*rw != width || *rh != height || region_ids.len() != (width * height) as usize)
    {
        return Err(Error::mismatch(
            src,
            format!("semantic region map is {rw}×{rh}, RGB {width}×{height}"),
        ));
    }
    if let Some(m) = &frame.observed
        && m.len() != (width * height) as usize
    {
        return Err(Error::mismatch(
            src,
            format!(
                "observed-pixel mask has {} entries, RGB {width}×{height}",
                m.len()
            ),
        ));
    }
    Ok(())
}

/// The depth that drives geometry in `mode` (sensor, prior, none); an error when the mode
/// needs an input the frame lacks.
fn mode_depth(frame: &Frame, mode: Mode) -> Result<Option<DepthImage>> {
    let prior = frame.prior.as_ref();
    let depth = match mode {
        Mode::Rgbd => Some(frame.depth.clone().ok_or_else(|| {
            Error::invalid(
                &frame.source,
                "this frame has no depth image, and mode rgbd needs one for every frame (use mode rgb_prior or rgb)",
            )
        })?),
        Mode::RgbPrior => prior.and_then(|p| p.depth.clone()),
        Mode::Rgb => None,
    };
    if mode == Mode::RgbPrior && depth.is_none() && prior.and_then(|p| p.pose).is_none() {
        return Err(Error::invalid(
            &frame.source,
            "this frame has no prior, and mode rgb_prior needs a prior (depth or pose) for every frame: prior/ beside the sequence, --prior-dir, or --simulate-prior",
        ));
    }
    Ok(depth)
}
