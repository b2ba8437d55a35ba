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

use std::collections::VecDeque;
use std::sync::Arc;

use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};
use xgs_raster::kernels::loss_rgbd::LossRgbdConfig;
use xgs_raster::odometry::{Odometry, OdometryConfig, OdometryResult};
use xgs_raster::optim::{Optimizer, Target};
use xgs_raster::{Camera, GpuContext, RenderOptions, Renderer};

use crate::Result;
use crate::camera::Intrinsics;
use crate::perceiver::config::Mode;
use crate::perceiver::config::{TrackingConfig, TrackingMethod};
use crate::perceiver::frame::exposure::Exposure;
use crate::perceiver::frame::keyframes::median_depth;
use crate::perceiver::frame::prepared_frame::{PreparedFrame, loss_weights};
use crate::perceiver::mapping::snapshot::{MapSnapshot, gpu_camera};
use crate::se3::{Pose, from_gpu_extrinsics, pose_finite};

/// Iterations between convergence checks (each is a small blocking readback).
pub const CHECK_EVERY: u32 = 5;
/// A frame whose final loss exceeds this many times the median of recent frames' is lost.
const DIVERGENCE_FACTOR: f32 = 4.0;
/// A frame that sees fewer than this fraction of the Gaussians the newest keyframe saw is lost.
const MIN_VISIBLE_FRACTION: f64 = 0.15;
/// Frames in the divergence test's running median.
const RECENT: usize = 16;
/// A Gauss–Newton frame keeping fewer inliers than this fraction of the recent frames' median
/// is lost: a robust cost judges only the pairs the alignment kept, and a frame of another
/// place keeps few (measured at 48×36: 0.34–0.43 tracked, 0.0 for another scene's frames).
const INLIER_DROP: f32 = 0.3;
/// A Gauss–Newton pass moving this far from the pose it rendered at (a fraction of the median
/// depth; degrees) is followed by another from where it ended: the view changed as much as
/// one that makes a keyframe (`keyframes.translation_factor`, 0.08).
const JUMP_DEPTHS: f64 = 0.1;
const JUMP_DEG: f64 = 5.0;
/// Most passes [`Tracker::follow_jump`] adds.
const JUMP_PASSES: usize = 2;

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
    /// ([`OdometryResult::inlier_ratio`]); `None` for Adam.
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
    gpu: GpuContext,
    intrinsics: Intrinsics,
    cfg: TrackingConfig,
    mode: Mode,
    opt: Option<Optimizer>,
    /// The map version `opt` is sized for.
    sized_for: u64,
    /// The frame's target, rewritten in place every frame.
    target: Option<Target>,
    /// Recent final losses of the frame's method, for the divergence test; Adam's refinement
    /// after Gauss–Newton keeps its own (an L1 loss is not on the odometry's robust-cost
    /// scale, and comparing the two marked good frames lost).
    recent_losses: VecDeque<f32>,
    refine_losses: VecDeque<f32>,
    /// Gauss–Newton's inlier ratios of the recent frames, for the same test.
    recent_inliers: VecDeque<f32>,
    /// Gauss–Newton: the reference render's renderer, the odometry and the observed frame's
    /// staging (reused: no allocation per frame).
    renderer: Option<Renderer>,
    odometry: Option<Odometry>,
    observed: Vec<[f32; 4]>,
    /// The snapshot the renderer's GPU-driven capacity was sized for.
    reference_for: Option<Arc<MapSnapshot>>,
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
                let t = self.track_gauss_newton_passes(map, frame, init, fallback, exposure)?;
                if self.cfg.refine_iterations == 0 || t.lost {
                    return Ok(t);
                }
                let r = self.refine(map, frame, &t)?;
                // Refinement only refines: a refinement that fails keeps the aligned pose.
                Ok(if r.lost { t } else { r })
            }
        }
    }

    /// Gauss–Newton from `init` (again from `fallback` with more coarse steps when that
    /// fails), then `gn_passes − 1` more passes, each rendering at the pose the last one
    /// found. The divergence test judges the frame once, on the pass it ends with: a first
    /// pass linearised far from the truth ends on a higher cost than the frames before.
    fn track_gauss_newton_passes(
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

    /// A pass's result as [`Tracked`]: lost (back to `init`, identity exposure) when its pose
    /// or loss is not finite or it sees too little of the map. The divergence test is
    /// [`Tracker::judge`]'s, once per frame.
    fn conclude(&mut self, c: Candidate, init: &Pose, map: &MapSnapshot) -> Tracked {
        let visible = c.touched.iter().filter(|&&n| n > 0).count();
        let lost_reason = self.hard_lost_reason(&c.pose, c.loss, visible, map);
        let t = Tracked {
            pose: c.pose,
            iterations: c.iterations,
            converged: c.converged,
            lost: false,
            lost_reason: String::new(),
            loss: c.loss,
            inlier_ratio: c.inlier_ratio,
            touched: c.touched,
            visible,
            median_depth: c.median_depth,
            exposure: c.exposure,
            fwd_ms: c.gpu_ms.0,
            bwd_ms: c.gpu_ms.1,
        };
        if lost_reason.is_empty() {
            t
        } else {
            mark_lost(t, init, lost_reason)
        }
    }

    /// The divergence test of a frame's final pass: lost (back to `init`) when its loss is
    /// far above the recent frames' in `history`; else its loss joins `history`.
    fn judge(&mut self, t: Tracked, init: &Pose, history: History) -> Tracked {
        if t.lost {
            return t;
        }
        let recent = self.history(history);
        if let Some(m) = median(recent)
            && recent.len() >= 4
            && t.loss > DIVERGENCE_FACTOR * m
        {
            let why = format!("loss {:.4} vs recent median {m:.4}", t.loss);
            return mark_lost(t, init, why);
        }
        if let (Some(r), Some(m)) = (t.inlier_ratio, median(&self.recent_inliers))
            && self.recent_inliers.len() >= 4
            && r < INLIER_DROP * m
        {
            let why = format!("inliers {r:.3} of the pixels vs recent median {m:.3}");
            return mark_lost(t, init, why);
        }
        self.remember_loss(t.loss, history);
        if let Some(r) = t.inlier_ratio {
            self.recent_inliers.push_back(r);
            if self.recent_inliers.len() > RECENT {
                self.recent_inliers.pop_front();
            }
        }
        t
    }

    /// Why a pass's result cannot be a pose (empty when it can).
    fn hard_lost_reason(
        &self,
        pose: &Pose,
        last_loss: f32,
        visible: usize,
        map: &MapSnapshot,
    ) -> String {
        let kf_visible = map.newest().touched.iter().filter(|&&c| c > 0).count();
        if !pose_finite(pose) || !last_loss.is_finite() {
            "non-finite pose or loss".into()
        } else if (visible as f64) < MIN_VISIBLE_FRACTION * kf_visible as f64 {
            format!("sees {visible} Gaussians, the newest keyframe {kf_visible}")
        } else {
            String::new()
        }
    }

    fn history(&self, h: History) -> &VecDeque<f32> {
        match h {
            History::Main => &self.recent_losses,
            History::Refine => &self.refine_losses,
        }
    }

    fn remember_loss(&mut self, loss: f32, h: History) {
        let recent = match h {
            History::Main => &mut self.recent_losses,
            History::Refine => &mut self.refine_losses,
        };
        recent.push_back(loss);
        if recent.len() > RECENT {
            recent.pop_front();
        }
    }

    /// The Adam tracker: up to `max_iterations` iterations from `init`, checking for
    /// convergence every [`CHECK_EVERY`]; one exact render at the pose it ends on gives the
    /// touched counts, median depth and exposure.
    fn track_adam(
        &mut self,
        map: &Arc<MapSnapshot>,
        frame: &PreparedFrame,
        init: &Pose,
        exposure: Exposure,
        max_iterations: u32,
        history: History,
    ) -> Result<Tracked> {
        let steps = AdamSteps {
            max: max_iterations,
            stride: self.cfg.stride,
            check: true,
        };
        let run = self.adam_steps(map, frame, init, exposure, &steps)?;
        let mut c = self.adam_outcome(map, frame, run.pose)?;
        c.iterations = run.iterations;
        c.converged = run.converged;
        c.loss = run.loss;
        c.gpu_ms = run.gpu_ms;
        let t = self.conclude(c, init, map);
        Ok(self.judge(t, init, history))
    }

    /// Adam's refinement of Gauss–Newton's result `gn`: `refine_iterations` steps on every
    /// `refine_stride`-th pixel, with nothing read back before the pose (no convergence
    /// checks: a short, fixed run), then one exact render at the refined pose for the touched
    /// counts, median depth and exposure (a frame after a jump sees another part of the map
    /// than the render Gauss–Newton aligned against).
    fn refine(
        &mut self,
        map: &Arc<MapSnapshot>,
        frame: &PreparedFrame,
        gn: &Tracked,
    ) -> Result<Tracked> {
        let steps = AdamSteps {
            max: self.cfg.refine_iterations,
            stride: self.cfg.refine_stride,
            check: false,
        };
        let run = self.adam_steps(map, frame, &gn.pose, gn.exposure, &steps)?;
        let mut c = self.adam_outcome(map, frame, run.pose)?;
        c.iterations = gn.iterations + run.iterations;
        c.converged = gn.converged;
        c.loss = run.loss;
        c.gpu_ms = run.gpu_ms;
        let t = self.conclude(c, &gn.pose, map);
        Ok(self.judge(t, &gn.pose, History::Refine))
    }

    /// Adam on the pose from `init`: `steps.max` iterations (fewer when `steps.check` finds the
    /// step below `convergence`), then the pose and the last loss read back.
    fn adam_steps(
        &mut self,
        map: &Arc<MapSnapshot>,
        frame: &PreparedFrame,
        init: &Pose,
        exposure: Exposure,
        steps: &AdamSteps,
    ) -> Result<AdamRun> {
        let g = &map.gaussians;
        let cam = gpu_camera(init, &self.intrinsics);
        let s = steps.stride.max(1);
        // A centred grid: the same pixels every iteration, so Adam sees one loss.
        let opts = RenderOptions::grid(s, s / 2, s / 2);
        match &mut self.opt {
            None => self.opt = Some(Optimizer::new(&self.gpu, g, &cam, &opts)?),
            Some(o) if self.sized_for != map.version => o.resize(g, &cam, &opts)?,
            Some(_) => {}
        }
        self.sized_for = map.version;
        self.upload_target(frame, exposure, &opts, &cam)?;
        let loss = self.loss_config();
        let opt = self.opt.as_mut().expect("created above");
        let target = self.target.as_ref().expect("uploaded above");
        let lr = self.cfg.lr_translation as f32;
        opt.reset_pose_state((self.cfg.lr_rotation / self.cfg.lr_translation) as f32);
        let pose_buf = opt.pose_buffer(&cam);
        let (mut iterations, mut converged) = (0, false);
        while iterations < steps.max {
            opt.step_pose(g, &cam, &opts, &pose_buf, target, &loss, lr)?;
            iterations += 1;
            if steps.check
                && iterations % CHECK_EVERY == 0
                && opt.last_pose_step()? < self.cfg.convergence as f32
            {
                converged = true;
                break;
            }
        }
        let losses = opt.sync()?;
        let times = opt.renderer.last_gpu_times()?;
        let (r, t) = opt.read_pose(&pose_buf)?;
        Ok(AdamRun {
            pose: from_gpu_extrinsics(&r, &t),
            iterations,
            converged,
            loss: losses.last().copied().unwrap_or(f32::NAN),
            gpu_ms: (times.map(|t| t.0), times.map(|t| t.1)),
        })
    }

    /// The frame's target on Adam's grid, rewritten in place when the size allows.
    fn upload_target(
        &mut self,
        frame: &PreparedFrame,
        exposure: Exposure,
        opts: &RenderOptions,
        cam: &Camera,
    ) -> Result<()> {
        let (rgb, depth) = frame.target_data(&exposure);
        let (rgb, depth, tw, th) = on_grid(rgb, depth, opts, cam);
        let target = match self.target.take() {
            Some(t) if (t.width, t.height) == (tw, th) => {
                t.write(&self.gpu, &rgb, &depth)?;
                t
            }
            _ => Target::upload(&self.gpu, tw, th, &rgb, &depth)?,
        };
        self.target = Some(target);
        Ok(())
    }

    /// A full render at Adam's final `pose`: its touched counts, median depth and exposure
    /// fit (over covered, observed pixels).
    fn adam_outcome(
        &mut self,
        map: &MapSnapshot,
        frame: &PreparedFrame,
        pose: Pose,
    ) -> Result<Candidate> {
        let opt = self.opt.as_mut().expect("created by the caller");
        let final_cam = gpu_camera(&pose, &self.intrinsics);
        // Exactly sized: the optimiser's GPU-driven capacity fits its (grid) renders only.
        let out = opt.renderer.render_exact(
            &map.gaussians,
            &final_cam,
            &RenderOptions {
                count_touched: true,
                ..RenderOptions::default()
            },
        )?;
        let exposure = if self.cfg.exposure {
            let threshold = self.cfg.alpha_threshold as f32;
            let seen = frame.observed.as_deref();
            Exposure::fit_opaque(&out.rgb, &out.alpha, &frame.colour, threshold, seen)
        } else {
            Exposure::default()
        };
        Ok(Candidate {
            pose,
            iterations: 0,
            converged: false,
            loss: f32::NAN,
            inlier_ratio: None,
            median_depth: median_depth(&out.depth, &out.alpha, 0.95).unwrap_or(f64::NAN),
            touched: out.touched,
            exposure,
            gpu_ms: (None, None),
        })
    }
}

/// One tracking pass's estimate, before the lost test.
struct Candidate {
    pose: Pose,
    iterations: u32,
    converged: bool,
    /// The pass's final loss (its method's scale).
    loss: f32,
    /// Gauss–Newton's inlier ratio.
    inlier_ratio: Option<f32>,
    median_depth: f64,
    /// Per-Gaussian touched counts of the render at (or near) `pose`.
    touched: Vec<u32>,
    exposure: Exposure,
    /// GPU milliseconds of the last forward and backward, when the adapter times them.
    gpu_ms: (Option<f64>, Option<f64>),
}

/// How [`Tracker::adam_steps`] runs.
struct AdamSteps {
    /// Most iterations.
    max: u32,
    /// Every k-th pixel of every k-th row.
    stride: u32,
    /// Stop early when the step falls below `convergence` (a readback every few steps).
    check: bool,
}

/// What [`Tracker::adam_steps`] ends with.
struct AdamRun {
    pose: Pose,
    iterations: u32,
    converged: bool,
    /// The last iteration's loss.
    loss: f32,
    /// GPU milliseconds of the last forward and backward, when the adapter times them.
    gpu_ms: (Option<f64>, Option<f64>),
}

/// Which divergence-test history a tracking pass reads and extends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum History {
    /// The frame's tracking method.
    Main,
    /// Adam's refinement after Gauss–Newton.
    Refine,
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

/// `t` as a lost frame: back at `init`, identity exposure, `why` its reason.
fn mark_lost(t: Tracked, init: &Pose, why: String) -> Tracked {
    Tracked {
        pose: *init,
        lost: true,
        lost_reason: why,
        exposure: Exposure::default(),
        ..t
    }
}

fn median(v: &VecDeque<f32>) -> Option<f32> {
    if v.is_empty() {
        return None;
    }
    let mut s: Vec<f32> = v.iter().copied().collect();
    s.sort_by(f32::total_cmp);
    Some(s[(s.len() - 1) / 2])
}

/// The target pixels a grid render of `opts` shades, compacted as the render is.
fn on_grid(
    rgb: Vec<[f32; 3]>,
    depth: Vec<f32>,
    opts: &RenderOptions,
    cam: &xgs_raster::Camera,
) -> (Vec<[f32; 3]>, Vec<f32>, u32, u32) {
    let (ow, oh) = opts.output_size(cam);
    if opts.stride <= 1 {
        return (rgb, depth, ow, oh);
    }
    let w = cam.width as usize;
    let s = opts.stride as usize;
    let (o_h, o_w) = (opts.offset[0] as usize, opts.offset[1] as usize);
    let idx: Vec<usize> = (0..oh as usize)
        .flat_map(|m| (0..ow as usize).map(move |n| (o_h + m * s) * w + o_w + n * s))
        .collect();
    (
        idx.iter().map(|&i| rgb[i]).collect(),
        idx.iter().map(|&i| depth[i]).collect(),
        ow,
        oh,
    )
}

/// A row-major rigid 4×4 as a pose (the rotation re-orthonormalised).
fn pose_of_matrix(m: &[[f64; 4]; 4]) -> Pose {
    let r = Matrix3::from_fn(|i, j| m[i][j]);
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&r));
    Pose::from_parts(Translation3::new(m[0][3], m[1][3], m[2][3]), q)
}
