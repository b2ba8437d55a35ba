//! Non-keyframes held out for the end-of-run evaluation (MonoGS's protocol): mapping never
//! optimises on them, so their PSNR measures the map on views it has not fitted, where
//! keyframe PSNR measures how well it fits its own training images.
//!
//! The images are kept on the host as the run goes (the sequence is a stream and cannot be
//! re-read at the end). Memory is bounded: past [`HELD_OUT_MAX`] images, every other one is
//! dropped and only every `2k`-th frame is kept from then on, so the frames evaluated stay
//! evenly spread over the run (all of them on short sequences such as TUM fr1/xyz).

use super::score_pool::pipelined;
use crate::perceiver::frame::exposure::Exposure;
use crate::perceiver::frame::prepared_frame::unit_rgb;
use crate::perceiver::mapping::mapper::Mapper;
use std::sync::Arc;

use crate::eval::image::{mean_psnr, psnr, ssim_masked};
use crate::io::trajectory::Trajectory;
use crate::se3::Pose;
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
    /// Pixels the image observes; `None`: all.
    pub observed: Option<Arc<[bool]>>,
    /// The dataset's ground-truth pose (camera-to-world, its own frame), when it has one.
    pub gt_pose: Option<Pose>,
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

/// Mean scores over evaluated views (held-out frames or keyframes).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HeldOutScores {
    /// Mean PSNR over the finite values (see [`mean_psnr`]), over the pixels each image
    /// observes (an undistorted image's black borders hold no observation to score).
    pub psnr: Option<f64>,
    /// Mean SSIM over the windows inside the observed pixels.
    pub ssim: Option<f64>,
    /// Mean PSNR over every pixel, borders included (what builds before the observed-pixel
    /// mask reported).
    pub psnr_all_pixels: Option<f64>,
    pub evaluated: usize,
    /// Frames rendered exactly (PSNR +∞), outside `psnr`'s mean.
    pub exact: usize,
}

/// One view's scores: what [`Scorer`] accumulates (computed on any thread).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewScore {
    /// Over the observed pixels.
    pub psnr: f64,
    /// Over every pixel.
    pub psnr_all_pixels: f64,
    /// Over the windows inside the observed pixels.
    pub ssim: f64,
}

impl ViewScore {
    /// `rendered` (exposure applied) against `gt` over `observed`.
    pub fn of(
        rendered: &[[f32; 3]],
        gt: &[[f32; 3]],
        (w, h): (u32, u32),
        observed: Option<&[bool]>,
    ) -> Result<ViewScore> {
        Ok(ViewScore {
            psnr: psnr(rendered, gt, w, h, observed)?,
            psnr_all_pixels: psnr(rendered, gt, w, h, None)?,
            ssim: ssim_masked(rendered, gt, w, h, observed)?,
        })
    }
}

/// Accumulates [`HeldOutScores`] view by view.
#[derive(Default)]
pub struct Scorer {
    psnrs: Vec<f64>,
    psnrs_all: Vec<f64>,
    ssim_sum: f64,
}

impl Scorer {
    /// Adds one view's scores.
    pub fn push(&mut self, v: &ViewScore) {
        self.psnrs.push(v.psnr);
        self.psnrs_all.push(v.psnr_all_pixels);
        self.ssim_sum += v.ssim;
    }

    pub fn finish(self) -> Result<HeldOutScores> {
        let (psnr, exact) = mean_psnr(&self.psnrs)?;
        let (psnr_all_pixels, _) = mean_psnr(&self.psnrs_all)?;
        let n = self.psnrs.len();
        Ok(HeldOutScores {
            psnr,
            ssim: (n > 0).then(|| self.ssim_sum / n as f64),
            psnr_all_pixels,
            evaluated: n,
            exact,
        })
    }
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
    pub fn offer(&mut self, f: HeldOutFrame) {
        if !f.frame.is_multiple_of(self.every) {
            return;
        }
        self.frames.push(f);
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
    /// its image. `alpha_threshold` masks the exposure fit of frames without one. With
    /// `map_from_gt` (the trajectory alignment, ground truth → the run's frame), the frames
    /// with a ground-truth pose are scored again rendered there: pose error against map error.
    pub fn evaluate(
        &self,
        mapper: &mut Mapper,
        trajectory: &Trajectory,
        alpha_threshold: f32,
        map_from_gt: Option<&Pose>,
    ) -> Result<HeldOutEval> {
        // Renders stay on this thread (the GPU); the scores run on the pool meanwhile.
        let views = pipelined(
            |send| {
                for f in &self.frames {
                    let pose = tracked_pose(trajectory, f)?;
                    let Some((rendered, e)) =
                        self.render(mapper, f, pose, None, alpha_threshold)?
                    else {
                        continue;
                    };
                    let at_gt = match (map_from_gt, &f.gt_pose) {
                        (Some(t), Some(g)) => self
                            .render(mapper, f, &(t * g), Some(e), alpha_threshold)?
                            .map(|(r, _)| r),
                        _ => None,
                    };
                    send((f, rendered, at_gt))?;
                }
                Ok(())
            },
            |(f, rendered, at_gt): HeldOutView| {
                let gt = unit_rgb(&f.rgb);
                let size = (f.rgb.width(), f.rgb.height());
                let seen = f.observed.as_deref();
                let tracked = ViewScore::of(&rendered, &gt, size, seen)?;
                let at_gt = at_gt
                    .map(|r| ViewScore::of(&r, &gt, size, seen))
                    .transpose()?;
                Ok((f.frame, tracked, at_gt))
            },
        )?;
        let (mut scores, mut at_gt) = (Scorer::default(), Scorer::default());
        for (_, tracked, at) in &views {
            scores.push(tracked);
            if let Some(v) = at {
                at_gt.push(v);
            }
        }
        Ok(HeldOutEval {
            scores: scores.finish()?,
            at_ground_truth: map_from_gt.map(|_| at_gt.finish()).transpose()?,
            per_frame: views.iter().map(|(f, v, _)| (*f, v.psnr)).collect(),
        })
    }

    /// Writes `frame`'s ground truth | render | error panels (see
    /// [`heldout_panels`](crate::perceiver::files::renders::heldout_panels)) to `path`.
    pub fn write_panels(
        &self,
        mapper: &mut Mapper,
        trajectory: &Trajectory,
        frame: usize,
        alpha_threshold: f32,
        path: &std::path::Path,
    ) -> Result<()> {
        let Some(f) = self.frames.iter().find(|f| f.frame == frame) else {
            return Err(Error::Invariant(format!("frame {frame} is not held out")));
        };
        let pose = tracked_pose(trajectory, f)?;
        if let Some((rendered, _)) = self.render(mapper, f, pose, None, alpha_threshold)? {
            let img = crate::perceiver::files::renders::heldout_panels(
                path,
                &f.rgb,
                &rendered,
                f.observed.as_deref(),
            )?;
            crate::perceiver::files::renders::write_png_atomic(path, &img)?;
        }
        Ok(())
    }

    /// `f` rendered at `pose` with its exposure (`exposure`, else the tracker's, else fitted).
    fn render(
        &self,
        mapper: &mut Mapper,
        f: &HeldOutFrame,
        pose: &Pose,
        exposure: Option<Exposure>,
        alpha_threshold: f32,
    ) -> Result<Option<(Vec<[f32; 3]>, Exposure)>> {
        let Some(r) = mapper.render_pose(pose)? else {
            return Ok(None);
        };
        let seen = f.observed.as_deref();
        let e = exposure.or(f.exposure).unwrap_or_else(|| {
            Exposure::fit_opaque(&r.rgb, &r.alpha, &unit_rgb(&f.rgb), alpha_threshold, seen)
        });
        let rendered = r.rgb.iter().map(|&c| e.apply(c)).collect();
        Ok(Some((rendered, e)))
    }
}

/// A held-out frame's renders (tracked pose; ground-truth pose) for a scoring worker.
type HeldOutView<'a> = (&'a HeldOutFrame, Vec<[f32; 3]>, Option<Vec<[f32; 3]>>);

fn tracked_pose<'a>(trajectory: &'a Trajectory, f: &HeldOutFrame) -> Result<&'a Pose> {
    trajectory.poses.get(f.frame).ok_or_else(|| {
        Error::Invariant(format!(
            "held-out frame {} has no pose ({} tracked)",
            f.frame,
            trajectory.poses.len()
        ))
    })
}

/// What [`HeldOut::evaluate`] measured.
pub struct HeldOutEval {
    /// At the tracked poses.
    pub scores: HeldOutScores,
    /// At the ground-truth poses (aligned), when there is ground truth.
    pub at_ground_truth: Option<HeldOutScores>,
    /// Each evaluated frame's PSNR at its tracked pose.
    pub per_frame: Vec<(usize, f64)>,
}

impl HeldOutEval {
    /// The frame with the median PSNR (the one the report shows), if any was evaluated.
    pub fn median_frame(&self) -> Option<usize> {
        let mut v = self.per_frame.clone();
        v.sort_by(|a, b| a.1.total_cmp(&b.1));
        v.get(v.len() / 2).map(|p| p.0)
    }
}

/// The rigid transform taking ground-truth poses into the run's frame, fitted on whole poses
/// (rotations averaged, then translations): the ATE's alignment uses positions alone, which
/// leaves the roll about a straight path free. `None` without frames in both.
pub fn map_from_ground_truth(gt: &Trajectory, est: &Trajectory) -> Option<Pose> {
    use nalgebra::{Quaternion, UnitQuaternion, Vector3};
    // Both trajectories hold the run's own frames: the same stamps.
    let by_stamp: std::collections::HashMap<u64, usize> = est
        .stamps
        .iter()
        .enumerate()
        .map(|(i, s)| (s.to_bits(), i))
        .collect();
    let pairs: Vec<(&Pose, &Pose)> = gt
        .stamps
        .iter()
        .zip(&gt.poses)
        .filter_map(|(s, g)| Some((&est.poses[*by_stamp.get(&s.to_bits())?], g)))
        .collect();
    let first = pairs.first()?;
    let q0 = (first.0 * first.1.inverse()).rotation;
    let mut sum = Quaternion::new(0.0, 0.0, 0.0, 0.0);
    for (e, g) in &pairs {
        let q = (*e * g.inverse()).rotation;
        // q and −q are one rotation: sum them on one hemisphere.
        sum += if q.coords.dot(&q0.coords) < 0.0 {
            -q.into_inner()
        } else {
            q.into_inner()
        };
    }
    let rotation = UnitQuaternion::try_new(sum, 1e-12)?;
    let translation = pairs
        .iter()
        .map(|(e, g)| e.translation.vector - rotation * g.translation.vector)
        .sum::<Vector3<f64>>()
        / pairs.len() as f64;
    Some(Pose::from_parts(translation.into(), rotation))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn held(frame: usize, exposure: Option<Exposure>) -> HeldOutFrame {
        HeldOutFrame {
            frame,
            rgb: image::RgbImage::new(2, 2),
            exposure,
            observed: None,
            gt_pose: None,
        }
    }

    #[test]
    fn keeps_everything_under_the_cap() {
        let mut h = HeldOut::with_cap(10);
        for f in 0..10 {
            h.offer(held(f, None));
        }
        assert_eq!(h.frames().collect::<Vec<_>>(), (0..10).collect::<Vec<_>>());
    }

    #[test]
    fn thins_evenly_past_the_cap() {
        let mut h = HeldOut::with_cap(4);
        for f in 0..20 {
            h.offer(held(f, Some(Exposure::default())));
            assert!(h.len() <= 4, "frame {f}: {} kept", h.len());
        }
        // 0..20 with a cap of 4: every 8th frame survives.
        assert_eq!(h.frames().collect::<Vec<_>>(), vec![0, 8, 16]);
        // Skipped frames (keyframes) leave gaps but never break the spacing.
        let mut h = HeldOut::with_cap(3);
        for f in (0..12).filter(|f| f % 3 != 0) {
            h.offer(held(f, None));
        }
        let kept: Vec<usize> = h.frames().collect();
        assert!(kept.len() <= 3 && !kept.is_empty(), "{kept:?}");
        assert!(kept.iter().all(|f| f % 4 == 0), "{kept:?}");
    }

    #[test]
    fn the_ground_truth_maps_into_the_run_by_whole_poses() {
        // A straight path (as the start of fr1/xyz): positions alone leave the roll about it free.
        let map_from_gt = Pose::new(
            nalgebra::Vector3::new(0.3, -0.2, 1.0),
            nalgebra::Vector3::new(0.1, 0.5, -0.3),
        );
        let gt = Trajectory {
            stamps: (0..10).map(f64::from).collect(),
            poses: (0..10)
                .map(|i| {
                    Pose::new(
                        nalgebra::Vector3::new(0.01 * f64::from(i), 0.0, 0.0),
                        nalgebra::Vector3::new(0.0, 0.02 * f64::from(i), 0.0),
                    )
                })
                .collect(),
        };
        let mut est = Trajectory {
            stamps: gt.stamps.clone(),
            poses: gt.poses.iter().map(|g| map_from_gt * g).collect(),
        };
        // The run has one frame without ground truth; stamps pair them.
        est.stamps.insert(3, 2.5);
        est.poses.insert(3, Pose::identity());
        let got = map_from_ground_truth(&gt, &est).unwrap();
        let d = got.inverse() * map_from_gt;
        assert!(
            d.translation.vector.norm() < 1e-9 && d.rotation.angle() < 1e-9,
            "{got:?}"
        );
        assert!(map_from_ground_truth(&gt, &Trajectory::default()).is_none());
    }
}
