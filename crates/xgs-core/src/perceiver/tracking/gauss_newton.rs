//! Gauss–Newton tracking: one render of the map at the pose a pass starts from, then dense
//! RGB-D odometry of the frame against it. A pass linearises around the view it rendered, so
//! what it cannot trust is repaired with more passes rather than more steps: after a large
//! move (a jump) it renders again where it ended, after a failure it retries from the last
//! good pose with more coarse steps, and `gn_passes` re-renders at the result to finish on
//! the two finest levels. Renders are sized once per snapshot to keep the whole pass in one
//! submission.

use std::sync::Arc;

use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};
use xgs_raster::odometry::{Odometry, OdometryConfig, OdometryResult};
use xgs_raster::{Camera, RenderOptions, Renderer};

use super::tracker::{Candidate, History, Tracked, Tracker};
use crate::Result;
use crate::perceiver::config::Mode;
use crate::perceiver::frame::exposure::Exposure;
use crate::perceiver::frame::prepared_frame::PreparedFrame;
use crate::perceiver::mapping::snapshot::{MapSnapshot, gpu_camera};
use crate::se3::Pose;

/// A Gauss–Newton pass moving this far from the pose it rendered at (a fraction of the median
/// depth; degrees) is followed by another from where it ended: the view changed as much as
/// one that makes a keyframe (`keyframes.translation_factor`, 0.08).
const JUMP_DEPTHS: f64 = 0.1;
const JUMP_DEG: f64 = 5.0;
/// Most passes [`Tracker::follow_jump`] adds.
const JUMP_PASSES: usize = 2;

impl Tracker {
    /// Gauss–Newton from `init` (again from `fallback` with more coarse steps when that
    /// fails), then `gn_passes − 1` more passes, each rendering at the pose the last one
    /// found. The divergence test judges the frame once, on the pass it ends with: a first
    /// pass linearised far from the truth ends on a higher cost than the frames before.
    pub(super) fn track_gauss_newton_passes(
        &mut self,
        map: &Arc<MapSnapshot>,
        frame: &PreparedFrame,
        init: &Pose,
        fallback: Option<&Pose>,
        exposure: Exposure,
    ) -> Result<Tracked> {
        let cfg = self.odometry_config();
        let one_pass = self.cfg.gn_passes <= 1;
        let t = self.track_gauss_newton(map, frame, init, exposure, &cfg)?;
        let mut t = self.follow_jump(map, frame, t, init, &cfg)?;
        if one_pass {
            t = self.judge(t, init, History::Main);
        }
        if t.lost
            && let Some(fb) = fallback.filter(|fb| *fb != init)
        {
            let retry_cfg = retry(&cfg);
            let r = self.track_gauss_newton(map, frame, fb, exposure, &retry_cfg)?;
            let mut retry = self.follow_jump(map, frame, r, fb, &retry_cfg)?;
            if one_pass {
                retry = self.judge(retry, init, History::Main);
            }
            let spent = t.iterations;
            if !retry.lost {
                t = retry;
            }
            t.iterations += spent;
        }
        for _ in 1..self.cfg.gn_passes {
            if t.lost {
                break;
            }
            let fine = refine_pass(&cfg);
            let again = self.track_gauss_newton(map, frame, &t.pose, t.exposure, &fine)?;
            let spent = t.iterations;
            if !again.lost {
                t = again;
            }
            t.iterations += spent;
        }
        if !one_pass && !t.lost {
            t = self.judge(t, init, History::Main);
        }
        Ok(t)
    }

    /// A pass that moved far from the pose it rendered at (a jump: after a gap, lost frames,
    /// a retry) linearised around another view; up to [`JUMP_PASSES`] more passes, each
    /// rendering where the last one ended, until one moves little.
    fn follow_jump(
        &mut self,
        map: &Arc<MapSnapshot>,
        frame: &PreparedFrame,
        mut t: Tracked,
        start: &Pose,
        cfg: &OdometryConfig,
    ) -> Result<Tracked> {
        let mut from = *start;
        for _ in 0..JUMP_PASSES {
            let (dt, dr) = crate::se3::distance(&from, &t.pose);
            // A NaN median depth (an empty render) fails the comparison: no jump test.
            if t.lost || !(dt > JUMP_DEPTHS * t.median_depth || dr > JUMP_DEG) {
                break;
            }
            let again = self.track_gauss_newton(map, frame, &t.pose, t.exposure, cfg)?;
            from = t.pose;
            let spent = t.iterations;
            if !again.lost {
                t = again;
            }
            t.iterations += spent;
        }
        Ok(t)
    }

    /// The odometry's weights in this mode: point-to-plane against sensor depth, against the
    /// prior's at its relative weight, none without depth.
    fn odometry_config(&self) -> OdometryConfig {
        let geometric_weight = match self.mode {
            Mode::Rgbd => 1.0,
            // A VFM's depth carries a scale error: weighted as the paper weights it.
            Mode::RgbPrior => self.cfg.prior_depth_weight,
            Mode::Rgb => 0.0,
        };
        let c = &self.cfg;
        OdometryConfig {
            iterations: vec![c.gn_iterations; c.gn_levels as usize],
            photometric_sigma: c.photometric_sigma as f32,
            geometric_sigma: c.geometric_sigma as f32,
            geometric_weight: geometric_weight as f32,
            max_point_distance: c.max_point_distance as f32,
            alpha_threshold: c.alpha_threshold as f32,
            convergence: c.gn_convergence as f32,
            ..OdometryConfig::default()
        }
    }

    /// One render at `init`, then dense odometry of the frame against it.
    fn track_gauss_newton(
        &mut self,
        map: &Arc<MapSnapshot>,
        frame: &PreparedFrame,
        init: &Pose,
        exposure: Exposure,
        cfg: &OdometryConfig,
    ) -> Result<Tracked> {
        let cam = gpu_camera(init, &self.intrinsics);
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        self.upload_observed(frame, exposure)?;
        let r = self.align(map, &cam, cfg)?;
        let touched: Vec<u32> = bytemuck::pod_collect_to_vec(&r.extra[0]);
        let current_from_reference = pose_of_matrix(&r.current_from_reference);
        let mut depths: Vec<f32> = r
            .coarse_reference
            .iter()
            .map(|p| p[1])
            .filter(|&z| z > 0.0)
            .collect();
        let median_depth = if depths.is_empty() {
            f64::NAN
        } else {
            let mid = (depths.len() - 1) / 2;
            f64::from(*depths.select_nth_unstable_by(mid, f32::total_cmp).1)
        };
        let fitted = if self.cfg.exposure {
            exposure.refit_from_sums(&r.exposure_sums, (w * h) as f64 / 10.0)
        } else {
            Exposure::default()
        };
        // Camera-to-world: T_wc = T_wr · T_rc = init · T_cr⁻¹.
        let pose = init * current_from_reference.inverse();
        let candidate = Candidate {
            pose,
            iterations: r.steps,
            converged: r.converged,
            loss: r.mean_cost,
            inlier_ratio: Some(r.inlier_ratio),
            median_depth,
            touched,
            exposure: fitted,
            gpu_ms: (None, None),
        };
        Ok(self.conclude(candidate, init, map))
    }

    /// The observed frame (exposure-corrected colour, depth) into the odometry's input; a
    /// pixel the frame does not observe (an undistorted border) goes in with a negative colour
    /// and no depth, which the odometry leaves out, as mapping gives it no weight.
    fn upload_observed(&mut self, frame: &PreparedFrame, exposure: Exposure) -> Result<()> {
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        let odometry = match &mut self.odometry {
            Some(o) if o.size() == (w, h) => o,
            slot => slot.insert(Odometry::new(&self.gpu, w, h, self.cfg.gn_levels as usize)),
        };
        self.observed.clear();
        let depth = frame.depth.as_ref().map(|d| &d.data[..]);
        let seen = frame.observed.as_deref();
        self.observed
            .extend(frame.colour.iter().enumerate().map(|(i, &c)| {
                if seen.is_some_and(|m| !m[i]) {
                    return [-1.0, -1.0, -1.0, 0.0];
                }
                let c = exposure.correct(c);
                [c[0], c[1], c[2], depth.map_or(0.0, |d| d[i])]
            }));
        odometry.write_observed(&self.observed)?;
        Ok(())
    }

    /// Renders the reference at `cam` and aligns the uploaded frame to it; the touched counts
    /// and the intersection count come back with the odometry's readback (`extra`).
    ///
    /// Renders are GPU-driven (one submission, fixed buffer ranges, so cached bind groups stay
    /// valid), sized at twice one exact render per snapshot (a view moving into the newest
    /// keyframe's Gaussians sees more of them); an overflow re-renders exactly and aligns again.
    fn align(
        &mut self,
        map: &Arc<MapSnapshot>,
        cam: &Camera,
        cfg: &OdometryConfig,
    ) -> Result<OdometryResult> {
        let g = &map.gaussians;
        let fresh = !self
            .reference_for
            .as_ref()
            .is_some_and(|m| Arc::ptr_eq(m, map));
        let renderer = self
            .renderer
            .get_or_insert_with(|| Renderer::new(&self.gpu));
        let odometry = self.odometry.as_mut().expect("uploaded first");
        let opts = RenderOptions {
            count_touched: true,
            ..RenderOptions::default()
        };
        let identity = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        let n = u64::from(g.len);
        let mut exact = fresh;
        loop {
            if exact {
                renderer.set_gpu_driven(None);
                renderer.render_gpu(g, cam, &opts)?;
                let m = renderer.read_isect_count()?;
                // The first render of a snapshot has a floor: it may be a nearly empty view.
                let floor = if fresh { 4096 } else { 0 };
                renderer.set_gpu_driven(Some(m.saturating_mul(2).max(floor)));
            } else {
                renderer.render_gpu(g, cam, &opts)?;
            }
            let count = renderer
                .isect_count_buffer()
                .expect("rendered above")
                .clone();
            let extra = [(renderer.touched_buffer(), n * 4), (&count, 4)];
            let r = odometry.align(renderer, cam, &identity, cfg, &extra)?;
            let capacity = renderer.gpu_driven_capacity().unwrap_or(u32::MAX);
            if exact || bytemuck::pod_read_unaligned::<u32>(&r.extra[1]) <= capacity {
                if fresh {
                    self.reference_for = Some(map.clone());
                }
                return Ok(r);
            }
            exact = true;
        }
    }
}

/// The odometry of a second attempt from the last good pose: three times the steps on every
/// level but the finest (where a large motion is caught), pairs associated twice as far.
fn retry(cfg: &OdometryConfig) -> OdometryConfig {
    let n = cfg.iterations.len();
    OdometryConfig {
        iterations: cfg
            .iterations
            .iter()
            .enumerate()
            .map(|(l, &i)| if l + 1 < n { i * 3 } else { i })
            .collect(),
        max_point_distance: cfg.max_point_distance * 2.0,
        ..cfg.clone()
    }
}

/// The odometry of a pass after the first: the two finest levels only (the pose is close).
fn refine_pass(cfg: &OdometryConfig) -> OdometryConfig {
    let n = cfg.iterations.len();
    OdometryConfig {
        iterations: cfg.iterations[n.saturating_sub(2)..].to_vec(),
        ..cfg.clone()
    }
}

/// A row-major rigid 4×4 as a pose (the rotation re-orthonormalised).
fn pose_of_matrix(m: &[[f64; 4]; 4]) -> Pose {
    let r = Matrix3::from_fn(|i, j| m[i][j]);
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&r));
    Pose::from_parts(Translation3::new(m[0][3], m[1][3], m[2][3]), q)
}
