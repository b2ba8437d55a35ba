//! Tracking: each frame's camera pose by analysis-by-synthesis against a frozen map snapshot.
//!
//! The pose lives in a GPU buffer; every iteration renders from it, takes the pose-only
//! backward and an Adam step on τ, and `pose_update` composes `exp(τ)` in place, so nothing is
//! read back until the convergence check (every [`CHECK_EVERY`] iterations, 4 bytes: the
//! norm of the last step). One exact render at the converged pose then gives what the frame
//! decisions need: touched counts (covisibility), rendered depth (median depth), colour
//! (exposure fit) and the visible-Gaussian count (lost-frame test).

use std::collections::VecDeque;
use std::sync::Arc;

use xgs_raster::kernels::loss_rgbd::LossRgbdConfig;
use xgs_raster::optim::{Optimizer, Target};
use xgs_raster::{GpuContext, RenderOptions};

use super::prepared_frame::{Exposure, PreparedFrame, loss_weights};
use super::{MapSnapshot, gpu_camera};
use crate::Result;
use crate::camera::Intrinsics;
use crate::se3::{Pose, from_gpu_extrinsics};
use crate::slam::Mode;
use crate::slam::config::TrackingConfig;
use crate::slam::keyframes::median_depth;

/// Iterations between convergence checks (each is a small blocking readback).
pub const CHECK_EVERY: u32 = 5;
/// A frame whose final loss exceeds this many times the median of recent frames' is lost.
const DIVERGENCE_FACTOR: f32 = 4.0;
/// A frame that sees fewer than this fraction of the Gaussians the newest keyframe saw is lost.
const MIN_VISIBLE_FRACTION: f64 = 0.15;
/// Frames in the divergence test's running median.
const RECENT: usize = 16;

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
    recent_losses: VecDeque<f32>,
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

    /// Refines `init` (camera-to-world) for `frame` against `map`.
    pub fn track(
        &mut self,
        map: &Arc<MapSnapshot>,
        frame: &PreparedFrame,
        init: &Pose,
        exposure: Exposure,
    ) -> Result<Tracked> {
        let g = &map.gaussians;
        let cam = gpu_camera(init, &self.intrinsics);
        let s = self.cfg.stride.max(1);
        // A centred grid: the same pixels every iteration, so Adam sees one loss.
        let opts = RenderOptions::grid(s, s / 2, s / 2);
        match &mut self.opt {
            None => self.opt = Some(Optimizer::new(&self.gpu, g, &cam, &opts)?),
            Some(o) if self.sized_for != map.version => o.resize(g, &cam, &opts)?,
            Some(_) => {}
        }
        self.sized_for = map.version;
        let loss = self.loss_config();
        let opt = self.opt.as_mut().expect("created above");
        let (rgb, depth) = frame.target_data(&exposure);
        let (rgb, depth, tw, th) = on_grid(rgb, depth, &opts, &cam);
        let target = match self.target.take() {
            Some(t) if (t.width, t.height) == (tw, th) => {
                t.write(&self.gpu, &rgb, &depth)?;
                t
            }
            _ => Target::upload(&self.gpu, tw, th, &rgb, &depth)?,
        };
        let target = &*self.target.insert(target);
        let lr = self.cfg.lr_translation as f32;
        opt.reset_pose_state((self.cfg.lr_rotation / self.cfg.lr_translation) as f32);
        let pose_buf = opt.pose_buffer(&cam);
        let (mut iterations, mut converged) = (0, false);
        while iterations < self.cfg.iterations {
            opt.step_pose(g, &cam, &opts, &pose_buf, target, &loss, lr)?;
            iterations += 1;
            if iterations % CHECK_EVERY == 0 && opt.last_pose_step()? < self.cfg.convergence as f32
            {
                converged = true;
                break;
            }
        }
        let losses = opt.sync()?;
        let last_loss = losses.last().copied().unwrap_or(f32::NAN);
        let times = opt.renderer.last_gpu_times()?;
        let (fwd_ms, bwd_ms) = (times.map(|t| t.0), times.map(|t| t.1));
        let (r, t) = opt.read_pose(&pose_buf)?;
        let mut pose = from_gpu_extrinsics(&r, &t);

        let final_cam = gpu_camera(&pose, &self.intrinsics);
        // Exactly sized: the optimiser's GPU-driven capacity fits its (grid) renders only.
        let out = opt.renderer.render_exact(
            g,
            &final_cam,
            &RenderOptions {
                count_touched: true,
                ..RenderOptions::default()
            },
        )?;
        let visible = out.touched.iter().filter(|&&c| c > 0).count();
        let mask: Vec<bool> = out
            .alpha
            .iter()
            .map(|&a| a > self.cfg.alpha_threshold as f32)
            .collect();
        let exposure = if self.cfg.exposure {
            Exposure::fit(&out.rgb, &frame.colour, &mask, frame.colour.len() / 10)
        } else {
            Exposure::default()
        };

        let mut lost_reason = String::new();
        let kf_visible = map.newest().touched.iter().filter(|&&c| c > 0).count();
        if !pose_finite(&pose) || !last_loss.is_finite() {
            lost_reason = "non-finite pose or loss".into();
        } else if (visible as f64) < MIN_VISIBLE_FRACTION * kf_visible as f64 {
            lost_reason = format!("sees {visible} Gaussians, the newest keyframe {kf_visible}");
        } else if let Some(m) = median(&self.recent_losses)
            && self.recent_losses.len() >= 4
            && last_loss > DIVERGENCE_FACTOR * m
        {
            lost_reason = format!("loss {last_loss:.4} vs recent median {m:.4}");
        }
        let lost = !lost_reason.is_empty();
        if lost {
            pose = *init;
        } else {
            self.recent_losses.push_back(last_loss);
            if self.recent_losses.len() > RECENT {
                self.recent_losses.pop_front();
            }
        }
        Ok(Tracked {
            pose,
            iterations,
            converged,
            lost,
            lost_reason,
            loss: last_loss,
            median_depth: median_depth(&out.depth, &out.alpha, 0.95).unwrap_or(f64::NAN),
            touched: out.touched,
            visible,
            exposure: if lost { Exposure::default() } else { exposure },
            fwd_ms,
            bwd_ms,
        })
    }
}

fn pose_finite(p: &Pose) -> bool {
    p.translation.vector.iter().all(|v| v.is_finite())
        && p.rotation.coords.iter().all(|v| v.is_finite())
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
