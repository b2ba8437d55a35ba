//! Non-keyframes held out for the end-of-run evaluation (MonoGS's protocol): mapping never
//! optimises on them, so their PSNR measures the map on views it has not fitted, where
//! keyframe PSNR measures how well it fits its own training images.
//!
//! The images are kept on the host as the run goes (the sequence is a stream and cannot be
//! re-read at the end). Memory is bounded: past [`HELD_OUT_MAX`] images, every other one is
//! dropped and only every `2k`-th frame is kept from then on, so the frames evaluated stay
//! evenly spread over the run (all of them on short sequences such as TUM fr1/xyz).

use super::mapper::Mapper;
use super::prepared_frame::{Exposure, unit_rgb};
use crate::eval::image::{mean_psnr, psnr, ssim};
use crate::io::trajectory::Trajectory;
use crate::{Error, Result};

/// At most this many held-out images (≈ 0.9 MB each at 640×480).
pub const HELD_OUT_MAX: usize = 200;

/// One held-out frame.
pub struct HeldOutFrame {
    pub frame: usize,
    pub rgb: image::RgbImage,
    /// The tracker's exposure fit for this frame; `None` for frames re-read on resume (fitted
    /// at evaluation instead, the same closed form).
    pub exposure: Option<Exposure>,
}

/// The held-out frames of a run, evenly thinned past a cap.
pub struct HeldOut {
    frames: Vec<HeldOutFrame>,
    /// Only frames whose index is a multiple of this are kept.
    every: usize,
    cap: usize,
}

impl Default for HeldOut {
    fn default() -> Self {
        HeldOut::with_cap(HELD_OUT_MAX)
    }
}

/// Mean scores over the held-out frames.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HeldOutScores {
    /// Mean PSNR over the finite values (see [`mean_psnr`]).
    pub psnr: Option<f64>,
    pub ssim: Option<f64>,
    pub evaluated: usize,
    /// Frames rendered exactly (PSNR +∞), outside `psnr`'s mean.
    pub exact: usize,
}

impl HeldOut {
    pub fn with_cap(cap: usize) -> HeldOut {
        HeldOut {
            frames: Vec::new(),
            every: 1,
            cap: cap.max(1),
        }
    }

    /// Keeps `rgb` of `frame` if the thinning keeps that frame.
    pub fn offer(&mut self, frame: usize, rgb: image::RgbImage, exposure: Option<Exposure>) {
        if !frame.is_multiple_of(self.every) {
            return;
        }
        self.frames.push(HeldOutFrame {
            frame,
            rgb,
            exposure,
        });
        while self.frames.len() > self.cap {
            self.every *= 2;
            let every = self.every;
            self.frames.retain(|f| f.frame.is_multiple_of(every));
        }
    }

    pub fn frames(&self) -> impl Iterator<Item = usize> + '_ {
        self.frames.iter().map(|f| f.frame)
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Renders every held-out frame at its pose in `trajectory` from the final map, applies its
    /// exposure (`a · rendered + b`, as the keyframe evaluation does) and scores it against
    /// its image. `alpha_threshold` masks the exposure fit of frames without one.
    pub fn evaluate(
        &self,
        mapper: &mut Mapper,
        trajectory: &Trajectory,
        alpha_threshold: f32,
    ) -> Result<HeldOutScores> {
        let (mut psnrs, mut sum_s) = (Vec::new(), 0.0);
        for f in &self.frames {
            let pose = trajectory.poses.get(f.frame).ok_or_else(|| {
                Error::Invariant(format!(
                    "held-out frame {} has no pose ({} tracked)",
                    f.frame,
                    trajectory.poses.len()
                ))
            })?;
            let Some(r) = mapper.render_pose(pose)? else {
                continue;
            };
            let gt = unit_rgb(&f.rgb);
            let e = f
                .exposure
                .unwrap_or_else(|| Exposure::fit_opaque(&r.rgb, &r.alpha, &gt, alpha_threshold));
            let rendered: Vec<[f32; 3]> = r
                .rgb
                .iter()
                .map(|c| c.map(|v| (e.a * v + e.b).clamp(0.0, 1.0)))
                .collect();
            psnrs.push(psnr(&rendered, &gt, r.width, r.height, None)?);
            sum_s += ssim(&rendered, &gt, r.width, r.height)?;
        }
        let (psnr, exact) = mean_psnr(&psnrs)?;
        let n = psnrs.len();
        Ok(HeldOutScores {
            psnr,
            ssim: (n > 0).then(|| sum_s / n as f64),
            evaluated: n,
            exact,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img() -> image::RgbImage {
        image::RgbImage::new(2, 2)
    }

    #[test]
    fn keeps_everything_under_the_cap() {
        let mut h = HeldOut::with_cap(10);
        for f in 0..10 {
            h.offer(f, img(), None);
        }
        assert_eq!(h.frames().collect::<Vec<_>>(), (0..10).collect::<Vec<_>>());
    }

    #[test]
    fn thins_evenly_past_the_cap() {
        let mut h = HeldOut::with_cap(4);
        for f in 0..20 {
            h.offer(f, img(), Some(Exposure::default()));
            assert!(h.len() <= 4, "frame {f}: {} kept", h.len());
        }
        // 0..20 with a cap of 4: every 8th frame survives.
        assert_eq!(h.frames().collect::<Vec<_>>(), vec![0, 8, 16]);
        // Skipped frames (keyframes) leave gaps but never break the spacing.
        let mut h = HeldOut::with_cap(3);
        for f in (0..12).filter(|f| f % 3 != 0) {
            h.offer(f, img(), None);
        }
        let kept: Vec<usize> = h.frames().collect();
        assert!(kept.len() <= 3 && !kept.is_empty(), "{kept:?}");
        assert!(kept.iter().all(|f| f % 4 == 0), "{kept:?}");
    }
}
