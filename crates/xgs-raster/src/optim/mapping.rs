//! Mapping: steps on the Gaussians' parameters, and bundle adjustment, the same steps with a
//! keyframe's pose (a [`PoseVariable`]) moving beside them.

use super::inputs::{LearningRates, Target};
use super::optimizer::Optimizer;
use super::tracking::pose_parts;
use crate::gpu::{GpuContext, GpuError};
use crate::kernels::adam::{AdamState, ParamGroup};
use crate::kernels::gaussians::GpuGaussians;
use crate::kernels::layout::CameraPose;
use crate::kernels::loss_rgbd::LossRgbdConfig;
use crate::scene::{Camera, RenderOptions};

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

impl Optimizer {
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
}
