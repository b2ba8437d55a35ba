//! Tracking: each frame's camera pose against a frozen map snapshot.
//!
//! Two methods (`tracking.method`):
//! - **Gauss–Newton** (default): the map is rendered once, at the predicted pose, and the
//!   frame is aligned to that render by dense RGB-D odometry on the GPU
//!   ([`xgs_raster::odometry`]: photometric + point-to-plane residuals, coarse to fine, all
//!   steps in one submission). The same render gives what the frame decisions need: touched
//!   counts (covisibility, lost test), the median depth and the exposure sums, copied back in
//!   the odometry's one readback. Optionally a few Adam iterations follow
//!   (`refine_iterations`).
//! - **Adam**: analysis-by-synthesis through the rasterizer's backward. The pose lives in a GPU
//!   buffer; every iteration renders from it, takes the pose-only backward and an Adam step on
//!   τ, and `pose_update` composes `exp(τ)` in place, so nothing is read back until the
//!   convergence check (every [`CHECK_EVERY`] iterations). One exact render at the converged
//!   pose then gives touched counts, depth and colour.
//!
//! This file holds the tracker's state and the choice between the methods; the passes live
//! beside it (`gauss_newton`, `adam`) and so does the lost test they share (`lost`), each a
//! separate `impl Tracker` so that one method reads without the other.

use std::collections::VecDeque;
use std::sync::Arc;

use xgs_raster::kernels::loss_rgbd::LossRgbdConfig;
use xgs_raster::odometry::Odometry;
use xgs_raster::optim::{Optimizer, Target};
use xgs_raster::{GpuContext, Renderer};

use crate::Result;
use crate::camera::Intrinsics;
use crate::perceiver::config::Mode;
use crate::perceiver::config::{TrackingConfig, TrackingMethod};
use crate::perceiver::files::metrics::Metrics;
use crate::perceiver::frame::exposure::Exposure;
use crate::perceiver::frame::prepared_frame::{PreparedFrame, loss_weights};
use crate::perceiver::mapping::snapshot::MapSnapshot;
use crate::se3::Pose;

/// Iterations between convergence checks (each is a small blocking readback).
pub const CHECK_EVERY: u32 = 5;
/// Frames in the divergence test's running median.
pub(super) const RECENT: usize = 16;

/// The outcome of tracking one frame.
#[derive(Clone, Debug)]
pub struct Tracked {
    /// Camera-to-world; the initial guess when the frame is lost.
    pub pose: Pose,
    pub iterations: u32,
    pub converged: bool,
    pub lost: bool,
    /// Why the frame counts as lost (empty when it is not).
    pub lost_reason: String,
    /// The tracking loss of the last iteration.
    pub loss: f32,
    /// Gauss–Newton: the fraction of the reference pixels whose residual ended an inlier
    /// ([`xgs_raster::odometry::OdometryResult::inlier_ratio`]); `None` for Adam.
    pub inlier_ratio: Option<f32>,
    /// Per-Gaussian touched counts of the render at `pose` (indices of the snapshot's map).
    pub touched: Vec<u32>,
    pub visible: usize,
    pub median_depth: f64,
    pub exposure: Exposure,
    /// GPU time of the last iteration's forward / backward, when the adapter has timestamps.
    pub fwd_ms: Option<f64>,
    pub bwd_ms: Option<f64>,
}

pub struct Tracker {
    pub(super) gpu: GpuContext,
    pub(super) intrinsics: Intrinsics,
    pub(super) cfg: TrackingConfig,
    pub(super) mode: Mode,
    pub(super) opt: Option<Optimizer>,
    /// The map version `opt` is sized for.
    pub(super) sized_for: u64,
    /// The frame's target, rewritten in place every frame.
    pub(super) target: Option<Target>,
    /// Recent final losses of the frame's method, for the divergence test; Adam's refinement
    /// after Gauss–Newton keeps its own (an L1 loss is not on the odometry's robust-cost
    /// scale, and comparing the two marked good frames lost).
    pub(super) recent_losses: VecDeque<f32>,
    pub(super) refine_losses: VecDeque<f32>,
    /// Gauss–Newton's inlier ratios of the recent frames, for the same test.
    pub(super) recent_inliers: VecDeque<f32>,
    /// Gauss–Newton: the reference render's renderer, the odometry and the observed frame's
    /// staging (reused: no allocation per frame).
    pub(super) renderer: Option<Renderer>,
    pub(super) odometry: Option<Odometry>,
    pub(super) observed: Vec<[f32; 4]>,
    /// The snapshot the renderer's GPU-driven capacity was sized for.
    pub(super) reference_for: Option<Arc<MapSnapshot>>,
    /// Wall milliseconds of the tracker's steps (Gauss–Newton, the refinement's Adam steps,
    /// its closing render), for `metrics.json`: the frame loop takes them after each frame.
    pub timings: Metrics,
}

impl Tracker {
    pub fn new(
        gpu: &GpuContext,
        intrinsics: &Intrinsics,
        cfg: &TrackingConfig,
        mode: Mode,
    ) -> Self {
        Tracker {
            gpu: gpu.clone(),
            intrinsics: *intrinsics,
            cfg: cfg.clone(),
            mode,
            opt: None,
            sized_for: u64::MAX,
            target: None,
            recent_losses: VecDeque::new(),
            refine_losses: VecDeque::new(),
            timings: Metrics::default(),
            recent_inliers: VecDeque::new(),
            renderer: None,
            odometry: None,
            observed: Vec::new(),
            reference_for: None,
        }
    }

    /// The recent final losses of the divergence test, oldest first (checkpoints keep them).
    pub fn recent_losses(&self) -> Vec<f32> {
        self.recent_losses.iter().copied().collect()
    }

    /// Restores [`Tracker::recent_losses`] after a resume (keeping the newest, as many as the divergence test uses).
    pub fn restore_losses(&mut self, losses: &[f32]) {
        let skip = losses.len().saturating_sub(RECENT);
        self.recent_losses = losses[skip..].iter().copied().collect();
    }

    /// The tracking loss of this mode (the weights; masks on rendered alpha).
    pub fn loss_config(&self) -> LossRgbdConfig {
        let (lambda_rgb, lambda_depth) = loss_weights(&self.cfg, self.mode);
        LossRgbdConfig {
            lambda_rgb,
            lambda_depth,
            alpha_threshold: self.cfg.alpha_threshold,
            rgb_uses_depth_mask: true,
        }
    }

    /// Refines `init` (camera-to-world) for `frame` against `map`. When Gauss–Newton fails
    /// from `init` (a motion-model guess), it tries again from `fallback` (the last good pose)
    /// with more steps on the coarse levels before the frame counts as lost.
    pub fn track(
        &mut self,
        map: &Arc<MapSnapshot>,
        frame: &PreparedFrame,
        init: &Pose,
        fallback: Option<&Pose>,
        exposure: Exposure,
    ) -> Result<Tracked> {
        // Gauss–Newton aligns against the render's depth; in RGB-only mode that depth starts
        // as a guess and photometric alignment alone proved unreliable on the small test
        // scenes (Sim(3) ATE 8 cm vs Adam's within bounds), so RGB-only tracks with Adam.
        let method = if self.mode == Mode::Rgb {
            TrackingMethod::Adam
        } else {
            self.cfg.method
        };
        match method {
            TrackingMethod::Adam => self.track_adam(
                map,
                frame,
                init,
                exposure,
                self.cfg.iterations,
                History::Main,
            ),
            TrackingMethod::GaussNewton => {
                let t0 = std::time::Instant::now();
                let t = self.track_gauss_newton_passes(map, frame, init, fallback, exposure)?;
                let ms = t0.elapsed().as_secs_f64() * 1e3;
                self.timings.add_time("tracking_gauss_newton", ms);
                if self.cfg.refine_iterations == 0 || t.lost {
                    return Ok(t);
                }
                let r = self.refine(map, frame, &t)?;
                // Refinement only refines: a refinement that fails keeps the aligned pose.
                Ok(if r.lost { t } else { r })
            }
        }
    }
}

/// One tracking pass's estimate, before the lost test.
pub(super) struct Candidate {
    pub(super) pose: Pose,
    pub(super) iterations: u32,
    pub(super) converged: bool,
    /// The pass's final loss (its method's scale).
    pub(super) loss: f32,
    /// Gauss–Newton's inlier ratio.
    pub(super) inlier_ratio: Option<f32>,
    pub(super) median_depth: f64,
    /// Per-Gaussian touched counts of the render at (or near) `pose`.
    pub(super) touched: Vec<u32>,
    pub(super) exposure: Exposure,
    /// GPU milliseconds of the last forward and backward, when the adapter times them.
    pub(super) gpu_ms: (Option<f64>, Option<f64>),
}

/// Which divergence-test history a tracking pass reads and extends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum History {
    /// The frame's tracking method.
    Main,
    /// Adam's refinement after Gauss–Newton.
    Refine,
}
