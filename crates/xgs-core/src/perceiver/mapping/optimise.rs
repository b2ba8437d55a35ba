//! The optimisation iterations that spend a keyframe's owed work over the window, and the
//! end-of-run colour refinement. Every iteration is one GPU submission, so the online loop can
//! interleave tracking between them; targets are uploaded on first use and bundle-adjusted
//! poses are read back once per chunk, not per iteration.

use xgs_raster::RenderOptions;
use xgs_raster::kernels::loss_rgbd::LossRgbdConfig;
use xgs_raster::optim::{LearningRates, PoseVariable, Target};

use super::mapper::Mapper;
use crate::error::Source;
use crate::{Error, Result};

/// Base learning rate of Gaussian positions (metres per step) before `position_lr_scale`.
const POSITION_LR: f32 = 1.6e-3;

impl Mapper {
    fn learning_rates(&self) -> LearningRates {
        LearningRates {
            means: Some(POSITION_LR * self.cfg.mapping.position_lr_scale as f32),
            ..LearningRates::default()
        }
    }

    /// Runs up to `max` of the owed iterations (each its own submission, waited for, so a
    /// tracking submission never queues behind more than one) and returns how many are left.
    pub fn optimise_chunk(&mut self, max: u32) -> Result<u32> {
        let Some(w) = self.budget.work.as_ref() else {
            return Ok(0);
        };
        let n = max.min(w.remaining);
        if n == 0 {
            return Ok(0);
        }
        let start = self.stats.epoch.elapsed().as_secs_f64() * 1e3;
        let (newest, others, done) = (w.newest, w.others.clone(), w.done);
        let loss = self.loss_config();
        let lr = self.learning_rates();
        for i in done as usize..(done + n) as usize {
            let f = if i % 2 == 0 || others.is_empty() {
                newest
            } else {
                others[(i / 2) % others.len()]
            };
            self.step(f, &loss, &lr)?;
            if max != u32::MAX {
                self.gpu.wait_own();
            }
        }
        self.sync()?;
        self.pull_poses()?;
        self.record_chunk(newest, n, start)?;
        let w = self.budget.work.as_mut().expect("checked above");
        w.done += n;
        w.remaining -= n;
        Ok(w.remaining)
    }

    /// A chunk's GPU times, iteration count, running cost per iteration and timeline span.
    fn record_chunk(&mut self, newest: usize, n: u32, start: f64) -> Result<()> {
        let stats = &mut self.stats;
        if let Some(opt) = &self.gpu_map.opt
            && let Some((f, b)) = opt.renderer.last_gpu_times()?
        {
            // The chunk's last iteration, for each of its n (one timer readback a chunk).
            for _ in 0..n {
                stats.timings.add_time("mapping_fwd", f);
                stats.timings.add_time("mapping_bwd", b);
            }
        }
        stats.iterations_done += u64::from(n);
        let per = (stats.epoch.elapsed().as_secs_f64() * 1e3 - start) / f64::from(n);
        self.budget.iteration_ms = Some(match self.budget.iteration_ms {
            Some(m) => 0.8 * m + 0.2 * per,
            None => per,
        });
        stats
            .timeline
            .push(crate::perceiver::files::metrics::TimelineEvent {
                thread: "mapping".into(),
                what: format!("keyframe {newest}: {n} iterations"),
                start_ms: start,
                end_ms: stats.epoch.elapsed().as_secs_f64() * 1e3,
            });
        Ok(())
    }

    fn target(&mut self, frame: usize) -> Result<&Target> {
        if !self.gpu_map.targets.contains_key(&frame) {
            let kf = self
                .keyframes
                .get(&frame)
                .ok_or_else(|| Error::Invariant(format!("keyframe {frame} is not stored")))?;
            let (rgb, depth) = kf.target_data();
            let mut t = Target::upload(
                &self.gpu,
                self.intrinsics.width,
                self.intrinsics.height,
                &rgb,
                &depth,
            )?;
            // Unobserved pixels (undistortion's black borders) are no evidence of anything.
            if let Some(m) = kf
                .observed
                .as_ref()
                .filter(|_| self.cfg.mapping.mask_unobserved)
            {
                let w: Vec<f32> = m.iter().map(|&o| f32::from(u8::from(o))).collect();
                t.set_weight(&self.gpu, &w)?;
            }
            self.gpu_map.targets.insert(frame, t);
        }
        Ok(&self.gpu_map.targets[&frame])
    }

    /// End-of-run colour refinement: every keyframe in turn, positions frozen (MonoGS refines
    /// colour only after the run), then a last semantic phase on the refined geometry.
    pub fn refine_colour(&mut self, iterations: u32) -> Result<()> {
        let all: Vec<usize> = self.keyframes.keys().copied().collect();
        if all.is_empty() || iterations == 0 {
            return Ok(());
        }
        let loss = self.loss_config();
        let lr = LearningRates {
            means: None,
            ..self.learning_rates()
        };
        for i in 0..iterations as usize {
            let f = all[i % all.len()];
            self.step(f, &loss, &lr)?;
            if all.len() > 16 {
                self.gpu_map.targets.remove(&f);
            }
        }
        self.sync()?;
        // Refinement moved opacities and scales under the logits: one more semantic phase
        // over the last window fits them to the final geometry.
        self.optimise_semantics()?;
        Ok(())
    }

    fn step(&mut self, frame: usize, loss: &LossRgbdConfig, lr: &LearningRates) -> Result<()> {
        let pose = self.keyframes[&frame].pose;
        let cam = self.camera(&pose);
        self.target(frame)?;
        let refine = lr.means.is_some() && self.refines_pose(frame);
        let (Some(g), Some(opt)) = (&self.gpu_map.gaussians, &mut self.gpu_map.opt) else {
            return Ok(());
        };
        let target = &self.gpu_map.targets[&frame];
        let opts = RenderOptions::default();
        if refine {
            let t = &self.terms;
            let scale = self.cfg.mapping.pose_lr_scale;
            let var = self.ba.poses.entry(frame).or_insert_with(|| {
                PoseVariable::new(
                    &self.gpu,
                    &cam,
                    (t.lr_translation * scale) as f32,
                    t.rotation_ratio as f32,
                )
            });
            opt.step_gaussians_and_pose(g, &cam, &opts, target, loss, lr, var)?;
        } else {
            opt.step_gaussians(g, &cam, &opts, target, loss, lr)?;
        }
        Ok(())
    }

    /// Whether window bundle adjustment moves `frame`'s pose: on with `refine_poses`, for the
    /// window's keyframes but the run's first (random older keyframes stay fixed, as in MonoGS).
    fn refines_pose(&self, frame: usize) -> bool {
        self.cfg.mapping.refine_poses
            && self.window.history().first() != Some(&frame)
            && self.window.keyframes().iter().any(|k| k.frame == frame)
    }

    /// Reads the bundle-adjusted poses back into the keyframes and the window (the next
    /// snapshot carries them to tracking and the trajectory).
    fn pull_poses(&mut self) -> Result<()> {
        for (&f, var) in &self.ba.poses {
            let (r, t) = var.read(&self.gpu)?;
            let pose = crate::se3::from_gpu_extrinsics(&r, &t);
            if !crate::se3::pose_finite(&pose) {
                // Caught here, where it is made: no render may ever see it.
                return Err(Error::invalid(
                    Source::Frame(f),
                    "window bundle adjustment made this keyframe's pose non-finite",
                ));
            }
            if let Some(kf) = self.keyframes.get_mut(&f) {
                kf.pose = pose;
            }
            self.window.set_pose(f, pose);
        }
        Ok(())
    }

    fn sync(&mut self) -> Result<()> {
        if let Some(opt) = &mut self.gpu_map.opt {
            opt.sync()?;
        }
        Ok(())
    }
}
