//! Optimisation on the GPU: iterations of render → loss → backward → Adam with no CPU readback
//! in between (the loss lands in a history ring the caller reads every few iterations).
//!
//! Two kinds of step, the two halves of SLAM:
//! - [`Optimizer::step_gaussians`]: the Gaussians' parameters, camera fixed (mapping);
//! - [`Optimizer::step_pose`]: the camera pose in a GPU [`CameraPose`] buffer, Gaussians fixed
//!   (tracking): pose-only backward, Adam on τ, then `pose_update` composes `exp(τ)` in place.
//!
//! Renders run GPU-driven (see [`Renderer::set_gpu_driven`]); the capacity is sized from one
//! exact render at construction and re-checked by [`Optimizer::sync`].

use crate::arena::UniformArena;
use crate::gpu::{GpuContext, GpuError};
use crate::kernels::adam::AdamConfig;
use crate::kernels::adam::{Adam, AdamState, ParamGroup};
use crate::kernels::buffers::storage;
use crate::kernels::densify_stats::DensifyStats;
use crate::kernels::gaussians::{GpuGaussians, GpuGradients};
use crate::kernels::isotropic::Isotropic;
use crate::kernels::layout::CameraPose;
use crate::kernels::loss_rgbd::LossRgbdConfig;
use crate::kernels::loss_rgbd::{LossRgbd, LossRgbdBindings, loss_params};
use crate::kernels::params::camera_pose;
use crate::kernels::pose_update::PoseUpdate;
use crate::kernels::reduce_sum::{LossHistory, ReduceSum, partial_count, reduce_params};
use crate::renderer::Renderer;
use crate::scene::{Camera, RenderOptions, sh_coeffs};

/// A target image on the GPU: RGB and depth (metres, ≤ 0 = invalid) per output pixel.
pub struct Target {
    /// Width of the output grid it is compared with.
    pub width: u32,
    /// Its height.
    pub height: u32,
    /// `vec4` (r, g, b, depth) per pixel, as the loss kernel reads it.
    pub rgbd: wgpu::Buffer,
    /// Per-pixel loss weight (`weight_from_pixel`); `None`: 1 everywhere.
    pub weight: Option<wgpu::Buffer>,
}

impl Target {
    /// Uploads a `width × height` target; lengths other than `width·height` are an `Err`.
    pub fn upload(
        gpu: &GpuContext,
        width: u32,
        height: u32,
        rgb: &[[f32; 3]],
        depth: &[f32],
    ) -> Result<Target, GpuError> {
        let t = Target {
            width,
            height,
            rgbd: storage(gpu, "target_rgbd_from_pixel", (width * height) as u64 * 16),
            weight: None,
        };
        t.write(gpu, rgb, depth)?;
        Ok(t)
    }

    /// Overwrites the target in place (a new frame of the same size: no new buffer).
    pub fn write(&self, gpu: &GpuContext, rgb: &[[f32; 3]], depth: &[f32]) -> Result<(), GpuError> {
        let px = (self.width * self.height) as usize;
        if rgb.len() != px || depth.len() != px {
            return Err(GpuError::Input(format!(
                "target {}×{}: {} colours and {} depths",
                self.width,
                self.height,
                rgb.len(),
                depth.len()
            )));
        }
        let data: Vec<[f32; 4]> = rgb
            .iter()
            .zip(depth)
            .map(|(c, d)| [c[0], c[1], c[2], *d])
            .collect();
        gpu.queue
            .write_buffer(&self.rgbd, 0, bytemuck::cast_slice(&data));
        Ok(())
    }

    /// Weights every pixel's loss terms (0 leaves a pixel out: one the image does not
    /// observe); lengths other than `width·height` are an `Err`.
    pub fn set_weight(&mut self, gpu: &GpuContext, weight: &[f32]) -> Result<(), GpuError> {
        let px = (self.width * self.height) as usize;
        if weight.len() != px {
            return Err(GpuError::Input(format!(
                "target {}×{}: {} weights",
                self.width,
                self.height,
                weight.len()
            )));
        }
        let buf = self
            .weight
            .get_or_insert_with(|| storage(gpu, "weight_from_pixel", px as u64 * 4));
        gpu.queue.write_buffer(buf, 0, bytemuck::cast_slice(weight));
        Ok(())
    }
}

/// Per-group learning rates; `None` freezes the group.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LearningRates {
    /// Rate of [`Gaussians::means`](crate::Gaussians::means).
    pub means: Option<f32>,
    /// Rate of the raw quaternions.
    pub quats: Option<f32>,
    /// Rate of the log-scales.
    pub log_scales: Option<f32>,
    /// Rate of the opacity logits.
    pub opacity_logits: Option<f32>,
    /// Rate of every SH coefficient.
    pub sh: Option<f32>,
    /// Rate of the feature channels.
    pub features: Option<f32>,
}

impl Default for LearningRates {
    /// 3DGS's rates (position at MonoGS's SLAM scale), features frozen.
    fn default() -> Self {
        LearningRates {
            means: Some(1.6e-4),
            quats: Some(1e-3),
            log_scales: Some(5e-3),
            opacity_logits: Some(5e-2),
            sh: Some(2.5e-3),
            features: None,
        }
    }
}

/// A camera pose optimised jointly with the map ([`Optimizer::step_gaussians_and_pose`]): its
/// GPU [`CameraPose`] buffer, its own Adam moments and step count (a keyframe joins the
/// optimisation later than the map's parameters), and its rates.
pub struct PoseVariable {
    /// The world-to-camera pose the renders read and `pose_update` composes steps into.
    pub pose: wgpu::Buffer,
    state: AdamState,
    steps: u32,
    /// Adam's learning rate: the translation's step (metres).
    pub lr: f32,
    /// The rotation's step is `rotation_scale × lr` radians.
    pub rotation_scale: f32,
}

impl PoseVariable {
    /// A variable starting at `cam`'s pose, moments zeroed.
    pub fn new(gpu: &GpuContext, cam: &Camera, lr: f32, rotation_scale: f32) -> PoseVariable {
        PoseVariable {
            pose: crate::kernels::params::pose_buffer(gpu, cam),
            state: AdamState::new(gpu, 6),
            steps: 0,
            lr,
            rotation_scale,
        }
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// Reads the pose back as (row-major rotation, translation) of world-to-camera.
    pub fn read(&self, gpu: &GpuContext) -> Result<([[f32; 3]; 3], [f32; 3]), GpuError> {
        let p = gpu.read::<CameraPose>(&self.pose, 1)?[0];
        Ok(pose_parts(&p))
    }
}

fn pose_parts(p: &CameraPose) -> ([[f32; 3]; 3], [f32; 3]) {
    let v = p.view;
    let r = [
        [v[0][0], v[1][0], v[2][0]],
        [v[0][1], v[1][1], v[2][1]],
        [v[0][2], v[1][2], v[2][2]],
    ];
    (r, [v[3][0], v[3][1], v[3][2]])
}

/// Adam over the Gaussians or the pose, with the renderer, gradients, loss and moments it needs
/// kept on the GPU between steps.
pub struct Optimizer {
    /// The renderer it steps through (GPU-driven; see the module docs).
    pub renderer: Renderer,
    grads: GpuGradients,
    /// Adam moments of means, quats, log_scales, opacity_logits, sh, features.
    states: [AdamState; 6],
    pose_state: AdamState,
    /// The pose moments are to be cleared by the next pose step's submission.
    pose_reset_pending: bool,
    /// The buffer [`Optimizer::pose_buffer`] hands out, made on first use.
    pose: Option<wgpu::Buffer>,
    tau: wgpu::Buffer,
    loss: LossRgbd,
    reduce: ReduceSum,
    adam: Adam,
    isotropic: Isotropic,
    isotropic_weight: f32,
    densify: DensifyStats,
    /// Mapping steps accumulate densification statistics (off: nothing dispatched).
    collect_densify_stats: bool,
    /// `(Σ‖dL/d xy_ndc‖, views)` per Gaussian over the mapping steps since the last resize
    /// (or [`Optimizer::reset_densify_stats`]).
    densify_stats_from_gaussian: wgpu::Buffer,
    pose_update: PoseUpdate,
    history: LossHistory,
    partials: wgpu::Buffer,
    arena: UniformArena,
    adam_cfg: AdamConfig,
    gaussian_steps: u32,
    pose_steps: u32,
    iteration: u64,
}

impl Optimizer {
    /// An optimiser for `g` seen by `cam` with `opts` (the render used to size buffers).
    pub fn new(
        gpu: &GpuContext,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
    ) -> Result<Optimizer, GpuError> {
        let mut renderer = Renderer::new(gpu);
        let isects = renderer.render_gpu(g, cam, opts)?.intersections;
        renderer.set_gpu_driven(Some(isects * 2 + 4096));
        let (w, h) = opts.output_size(cam);
        let n = g.len;
        let fv = g.feature_vec4s();
        Ok(Optimizer {
            grads: GpuGradients::new(gpu, g),
            states: [
                AdamState::new(gpu, n * 4),
                AdamState::new(gpu, n * 4),
                AdamState::new(gpu, n * 4),
                AdamState::new(gpu, n),
                AdamState::new(gpu, n * sh_coeffs(g.sh_degree) as u32 * 3),
                AdamState::new(gpu, n * fv * 4),
            ],
            pose_state: AdamState::new(gpu, 6),
            pose_reset_pending: false,
            pose: None,
            tau: storage(gpu, "tau", 32),
            loss: LossRgbd::new(gpu),
            reduce: ReduceSum::new(gpu),
            adam: Adam::new(gpu),
            isotropic: Isotropic::new(gpu),
            isotropic_weight: 0.0,
            densify: DensifyStats::new(gpu),
            collect_densify_stats: false,
            densify_stats_from_gaussian: storage(
                gpu,
                "densify_stats_from_gaussian",
                u64::from(n.max(1)) * 8,
            ),
            pose_update: PoseUpdate::new(gpu),
            history: LossHistory::new(gpu),
            partials: storage(
                gpu,
                "loss_partial_from_workgroup",
                partial_count(w * h) as u64 * 4,
            ),
            arena: UniformArena::new(gpu, 16),
            adam_cfg: AdamConfig::default(),
            gaussian_steps: 0,
            pose_steps: 0,
            iteration: 0,
            renderer,
        })
    }

    /// Re-sizes the optimiser for a map whose Gaussians changed (insertion, pruning): new
    /// gradient buffers and Adam moments (zeroed — indices no longer mean the same Gaussians,
    /// and MonoGS too restarts the moments of a densified map), and the intersection capacity
    /// re-measured with one exact render from `cam`.
    pub fn resize(
        &mut self,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
    ) -> Result<(), GpuError> {
        let gpu = self.renderer.gpu.clone();
        let n = g.len;
        self.renderer.set_gpu_driven(None);
        let isects = self.renderer.render_gpu(g, cam, opts)?.intersections;
        self.renderer.set_gpu_driven(Some(isects * 2 + 4096));
        // The old gradients and moments go now, not when their cached bind groups age out.
        let gr = &self.grads;
        let mut old = vec![
            &gr.means,
            &gr.quats,
            &gr.log_scales,
            &gr.opacity_logits,
            &gr.sh,
            &gr.features,
            &gr.pose,
        ];
        old.extend(self.states.iter().flat_map(|s| [&s.m, &s.v]));
        old.push(&self.densify_stats_from_gaussian);
        gpu.forget_bind_groups(&old);
        self.densify_stats_from_gaussian =
            storage(&gpu, "densify_stats_from_gaussian", u64::from(n.max(1)) * 8);
        self.grads = GpuGradients::new(&gpu, g);
        let fv = g.feature_vec4s();
        self.states = [
            AdamState::new(&gpu, n * 4),
            AdamState::new(&gpu, n * 4),
            AdamState::new(&gpu, n * 4),
            AdamState::new(&gpu, n),
            AdamState::new(&gpu, n * sh_coeffs(g.sh_degree) as u32 * 3),
            AdamState::new(&gpu, n * fv * 4),
        ];
        self.gaussian_steps = 0;
        Ok(())
    }

    /// Whether mapping steps that move the means accumulate densification statistics
    /// (default off).
    pub fn set_collect_densify_stats(&mut self, on: bool) {
        self.collect_densify_stats = on;
    }

    /// The densification statistics `(Σ‖dL/d xy_ndc‖, views)` per Gaussian, accumulated by
    /// every mapping step that moved the means since the last resize or reset while
    /// collection is on (a blocking readback of 8 bytes per Gaussian).
    pub fn read_densify_stats(&self) -> Result<Vec<[f32; 2]>, GpuError> {
        self.renderer
            .gpu
            .read::<[f32; 2]>(&self.densify_stats_from_gaussian, self.grads.len as usize)
    }

    /// Zeroes the densification statistics.
    pub fn reset_densify_stats(&self) {
        let gpu = &self.renderer.gpu;
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&self.densify_stats_from_gaussian, 0, None);
        gpu.submit([enc.finish()]);
    }

    /// Weight of the isotropic scale regulariser mapping steps add (MonoGS: 10; default 0).
    pub fn set_isotropic_weight(&mut self, weight: f32) {
        self.isotropic_weight = weight;
    }

    /// Gaussians the optimiser is sized for.
    pub fn len(&self) -> u32 {
        self.grads.len
    }

    /// Whether it is sized for no Gaussians.
    pub fn is_empty(&self) -> bool {
        self.grads.len == 0
    }

    /// Loss → loss value into the history → (backward follows), recorded into `enc`; its
    /// uniforms are queued here.
    fn encode_loss(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        target: &Target,
        cfg: &LossRgbdConfig,
    ) -> Result<(), GpuError> {
        let gpu = self.renderer.gpu.clone();
        let stats = self.renderer.last_stats();
        if (stats.out_width, stats.out_height) != (target.width, target.height) {
            return Err(GpuError::Input(format!(
                "target is {}×{}, render is {}×{}",
                target.width, target.height, stats.out_width, stats.out_height
            )));
        }
        let px = target.width * target.height;
        self.arena.reset();
        let lp = self
            .arena
            .push(&loss_params(cfg, px, target.weight.is_some()));
        let rp = self
            .arena
            .push(&reduce_params(partial_count(px), self.iteration, false));
        let bufs = self.renderer.pixel_buffers();
        let loss_bg = self.loss.bind(
            &gpu,
            LossRgbdBindings {
                params: self.arena.binding(lp),
                rgbd_from_pixel: bufs.rgbd,
                t_from_pixel: bufs.t,
                target_rgbd_from_pixel: &target.rgbd,
                weight_from_pixel: target.weight.as_ref(),
                v_rgbd_from_pixel: bufs.v_rgbd,
                v_alpha_from_pixel: bufs.v_alpha,
                loss_partial_from_workgroup: &self.partials,
            },
        );
        let reduce_bg =
            self.reduce
                .bind(&gpu, self.arena.binding(rp), &self.partials, &self.history);
        self.arena.upload(&gpu);
        // An RGB-D loss leaves the feature channels untouched: their gradient is zero.
        enc.clear_buffer(bufs.v_features, 0, None);
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.loss.dispatch(&mut pass, &loss_bg, px);
            self.reduce.dispatch(&mut pass, &reduce_bg);
        }
        Ok(())
    }

    /// Render → loss → backward of one step, recorded into `enc` (the optimiser step follows
    /// in the same encoder: one submission per iteration).
    #[allow(clippy::too_many_arguments)]
    fn encode_render_loss_backward(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
        pose: Option<&wgpu::Buffer>,
        target: &Target,
        loss: &LossRgbdConfig,
        pose_only: bool,
    ) -> Result<(), GpuError> {
        let gpu = self.renderer.gpu.clone();
        let pose = match pose {
            Some(p) => p.clone(),
            None => {
                let own = self.renderer.own_pose().clone();
                gpu.queue
                    .write_buffer(&own, 0, bytemuck::bytes_of(&camera_pose(cam)));
                own
            }
        };
        let capacity = self.renderer.gpu_driven_capacity();
        self.renderer
            .encode_render(enc, g, cam, opts, &pose, capacity)?;
        self.encode_loss(enc, target, loss)?;
        self.renderer
            .encode_backward(enc, g, &self.grads, pose_only)?;
        Ok(())
    }

    /// One mapping iteration: every unfrozen Gaussian group takes an Adam step.
    pub fn step_gaussians(
        &mut self,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
        target: &Target,
        loss: &LossRgbdConfig,
        lr: &LearningRates,
    ) -> Result<(), GpuError> {
        self.step_map(g, cam, opts, target, loss, lr, None)
    }

    /// One bundle-adjustment iteration: as [`Optimizer::step_gaussians`], rendered from
    /// `pose`'s buffer, and the pose takes an Adam step on τ in the same submission (the full
    /// backward returns dL/dτ beside the Gaussians' gradients), composed by `pose_update`.
    /// `cam` gives the intrinsics and the culling pose (the pose buffer's, to within a step).
    #[allow(clippy::too_many_arguments)]
    pub fn step_gaussians_and_pose(
        &mut self,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
        target: &Target,
        loss: &LossRgbdConfig,
        lr: &LearningRates,
        pose: &mut PoseVariable,
    ) -> Result<(), GpuError> {
        self.step_map(g, cam, opts, target, loss, lr, Some(pose))
    }

    #[allow(clippy::too_many_arguments)]
    fn step_map(
        &mut self,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
        target: &Target,
        loss: &LossRgbdConfig,
        lr: &LearningRates,
        mut pose: Option<&mut PoseVariable>,
    ) -> Result<(), GpuError> {
        let gpu = self.renderer.gpu.clone();
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        let pose_buffer = pose.as_ref().map(|p| p.pose.clone());
        self.encode_render_loss_backward(
            &mut enc,
            g,
            cam,
            opts,
            pose_buffer.as_ref(),
            target,
            loss,
            false,
        )?;
        self.gaussian_steps += 1;
        let gr = &self.grads;
        let groups = [
            (&g.means, &gr.means, lr.means),
            (&g.quats, &gr.quats, lr.quats),
            (&g.log_scales, &gr.log_scales, lr.log_scales),
            (&g.opacity_logits, &gr.opacity_logits, lr.opacity_logits),
            (&g.sh, &gr.sh, lr.sh),
            (&g.features, &gr.features, lr.features),
        ];
        let mut groups: Vec<ParamGroup> = groups
            .iter()
            .zip(&self.states)
            .filter(|(_, s)| s.len > 0)
            .map(|(&(values, grads, lr), state)| ParamGroup {
                values,
                grads,
                state,
                lr: lr.unwrap_or(0.0),
                frozen: lr.is_none(),
            })
            .collect();
        let mut steps = vec![self.gaussian_steps; groups.len()];
        if let Some(p) = pose.as_deref_mut() {
            p.steps += 1;
        }
        if let Some(p) = pose.as_deref() {
            // τ's rotation scale (slot 6) is the variable's; `pose_update` zeroes ρ, θ.
            let t8 = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, p.rotation_scale, 0.0f32];
            gpu.queue
                .write_buffer(&self.tau, 0, bytemuck::cast_slice(&t8));
            groups.push(ParamGroup {
                values: &self.tau,
                grads: &gr.pose,
                state: &p.state,
                lr: p.lr,
                frozen: false,
            });
            steps.push(p.steps);
        }
        if lr.log_scales.is_some() {
            self.isotropic.encode(
                &gpu,
                &mut enc,
                &g.log_scales,
                &gr.log_scales,
                g.len,
                self.isotropic_weight,
            )?;
        }
        if self.collect_densify_stats && lr.means.is_some() {
            // Splat positions are in full-resolution pixels whatever the output grid.
            let (w, h) = (cam.width, cam.height);
            let (splats, v_splats) = self.renderer.splat_gradient_buffers();
            self.densify.encode(
                &gpu,
                &mut enc,
                splats,
                v_splats,
                &self.densify_stats_from_gaussian,
                g.len,
                (w, h),
            )?;
        }
        let timed: Vec<(&ParamGroup, u32)> = groups.iter().zip(steps).collect();
        self.adam
            .step_each(&gpu, &mut enc, &timed, &self.adam_cfg, false)?;
        if let Some(p) = &pose {
            let update_bg = self.pose_update.bind(&gpu, &p.pose, &self.tau);
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.pose_update.dispatch(&mut pass, &update_bg);
        }
        self.renderer.upload_uniforms();
        gpu.submit([enc.finish()]);
        self.iteration += 1;
        Ok(())
    }

    /// The optimiser's pose buffer, set to `cam`'s pose, for [`Optimizer::step_pose`]. One
    /// buffer serves every call (tracking needs no buffer per frame): a call overwrites the
    /// pose the last one returned.
    pub fn pose_buffer(&mut self, cam: &Camera) -> wgpu::Buffer {
        let gpu = &self.renderer.gpu;
        let b = self
            .pose
            .get_or_insert_with(|| crate::kernels::params::pose_buffer(gpu, cam));
        gpu.queue
            .write_buffer(b, 0, bytemuck::bytes_of(&camera_pose(cam)));
        b.clone()
    }

    /// Restarts the pose's Adam moments (a new frame to track) and sets the rotation step
    /// scale: Adam's learning rate moves the translation, `rotation_scale ×` it the rotation
    /// (`pose_update` reads the scale from τ's 7th float). Nothing is submitted: the moments
    /// are cleared at the start of the next [`Optimizer::step_pose`]'s submission.
    pub fn reset_pose_state(&mut self, rotation_scale: f32) {
        self.pose_reset_pending = true;
        self.pose_steps = 0;
        let t8 = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, rotation_scale, 0.0f32];
        self.renderer
            .gpu
            .queue
            .write_buffer(&self.tau, 0, bytemuck::cast_slice(&t8));
    }

    /// The norm of the last pose step `pose_update` applied (blocking readback of 4 bytes).
    pub fn last_pose_step(&self) -> Result<f32, GpuError> {
        Ok(self.renderer.gpu.read::<f32>(&self.tau, 8)?[7])
    }

    /// One tracking iteration: render from `pose`, pose-only backward, Adam on τ, compose.
    #[allow(clippy::too_many_arguments)]
    pub fn step_pose(
        &mut self,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
        pose: &wgpu::Buffer,
        target: &Target,
        loss: &LossRgbdConfig,
        lr: f32,
    ) -> Result<(), GpuError> {
        let gpu = self.renderer.gpu.clone();
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        if std::mem::take(&mut self.pose_reset_pending) {
            enc.clear_buffer(&self.pose_state.m, 0, None);
            enc.clear_buffer(&self.pose_state.v, 0, None);
        }
        self.encode_render_loss_backward(&mut enc, g, cam, opts, Some(pose), target, loss, true)?;
        self.pose_steps += 1;
        let group = ParamGroup {
            values: &self.tau,
            grads: &self.grads.pose,
            state: &self.pose_state,
            lr,
            frozen: false,
        };
        let update_bg = self.pose_update.bind(&gpu, pose, &self.tau);
        self.adam.step(
            &gpu,
            &mut enc,
            &[group],
            self.pose_steps,
            &self.adam_cfg,
            false,
        )?;
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.pose_update.dispatch(&mut pass, &update_bg);
        }
        self.renderer.upload_uniforms();
        gpu.submit([enc.finish()]);
        self.iteration += 1;
        Ok(())
    }

    /// Iterations run so far (the loss of iteration `i` is in history slot `i % 64`).
    pub fn iterations(&self) -> u64 {
        self.iteration
    }

    /// Reads the loss history back: the losses of the last `min(iterations, 64)` iterations,
    /// oldest first. Also grows the intersection capacity if a render overflowed it.
    pub fn sync(&mut self) -> Result<Vec<f32>, GpuError> {
        let gpu = self.renderer.gpu.clone();
        let ring = self.history.read(&gpu)?;
        let count = self.renderer.read_isect_count()?;
        let cap = self.renderer.gpu_driven_capacity().unwrap_or(u32::MAX);
        if count > cap {
            self.renderer.set_gpu_driven(Some(count * 2));
        }
        let n = self.iteration.min(LossHistory::SLOTS as u64);
        Ok((self.iteration - n..self.iteration)
            .map(|i| ring[LossHistory::slot(i) as usize])
            .collect())
    }

    /// Reads a pose buffer back as (row-major rotation, translation) of world-to-camera.
    pub fn read_pose(&self, pose: &wgpu::Buffer) -> Result<([[f32; 3]; 3], [f32; 3]), GpuError> {
        let p = self.renderer.gpu.read::<CameraPose>(pose, 1)?[0];
        Ok(pose_parts(&p))
    }

    /// Applies `T ← exp(τ)·T` to a pose buffer with the `pose_update` kernel and reads it back
    /// (for tests of that kernel; tracking never reads back).
    pub fn apply_pose_step(
        &self,
        pose: &wgpu::Buffer,
        tau: [f32; 6],
    ) -> Result<([[f32; 3]; 3], [f32; 3]), GpuError> {
        let gpu = &self.renderer.gpu;
        let mut t8 = [0.0f32; 8];
        t8[..6].copy_from_slice(&tau);
        gpu.queue
            .write_buffer(&self.tau, 0, bytemuck::cast_slice(&t8));
        let bg = self.pose_update.bind(gpu, pose, &self.tau);
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.pose_update.dispatch(&mut pass, &bg);
        }
        gpu.submit([enc.finish()]);
        self.read_pose(pose)
    }

    /// The camera pose as this module's kernels read it (for callers writing pose buffers).
    pub fn camera_pose(cam: &Camera) -> CameraPose {
        camera_pose(cam)
    }
}
