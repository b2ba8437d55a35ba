//! Tracking: steps on the camera pose in a GPU buffer with the Gaussians fixed, and the pose
//! buffers' reads and writes.

use super::inputs::Target;
use super::optimizer::Optimizer;
use crate::gpu::GpuError;
use crate::kernels::adam::ParamGroup;
use crate::kernels::gaussians::GpuGaussians;
use crate::kernels::layout::CameraPose;
use crate::kernels::loss_rgbd::LossRgbdConfig;
use crate::kernels::params::camera_pose;
use crate::scene::{Camera, RenderOptions};

pub(super) fn pose_parts(p: &CameraPose) -> ([[f32; 3]; 3], [f32; 3]) {
    let v = p.view;
    let r = [
        [v[0][0], v[1][0], v[2][0]],
        [v[0][1], v[1][1], v[2][1]],
        [v[0][2], v[1][2], v[2][2]],
    ];
    (r, [v[3][0], v[3][1], v[3][2]])
}

impl Optimizer {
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
