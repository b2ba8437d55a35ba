//! Adam tracking through the rasterizer's backward, as the tracker (the Adam method, and
//! always in RGB-only mode) or as the short refinement after Gauss–Newton. The pose stays on
//! the GPU between iterations and only a grid of every `stride`-th pixel is rendered, so that
//! an iteration costs a fraction of a full render and nothing is read back until the
//! convergence check; one exact full render at the end gives what the frame decisions need.

use std::sync::Arc;

use xgs_raster::optim::{Optimizer, Target};
use xgs_raster::{Camera, RenderOptions};

use super::tracker::{CHECK_EVERY, Candidate, History, Tracked, Tracker};
use crate::Result;
use crate::perceiver::frame::exposure::Exposure;
use crate::perceiver::frame::keyframes::median_depth;
use crate::perceiver::frame::prepared_frame::PreparedFrame;
use crate::perceiver::mapping::snapshot::{MapSnapshot, gpu_camera};
use crate::se3::{Pose, from_gpu_extrinsics};

impl Tracker {
    /// The Adam tracker: up to `max_iterations` iterations from `init`, checking for
    /// convergence every [`CHECK_EVERY`]; one exact render at the pose it ends on gives the
    /// touched counts, median depth and exposure.
    pub(super) fn track_adam(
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
    pub(super) fn refine(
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
        let t0 = std::time::Instant::now();
        let run = self.adam_steps(map, frame, &gn.pose, gn.exposure, &steps)?;
        let t1 = std::time::Instant::now();
        let mut c = self.adam_outcome(map, frame, run.pose)?;
        let ms = |a: std::time::Instant, b: std::time::Instant| (b - a).as_secs_f64() * 1e3;
        self.timings.add_time("tracking_refine_steps", ms(t0, t1));
        self.timings
            .add_time("tracking_refine_outcome", ms(t1, std::time::Instant::now()));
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
