//! Host side of `shaders/pose_update.wgsl`: `T_cw ← exp((ρ, k·θ))·T_cw` on the GPU.
//!
//! The τ buffer holds 8 floats: `(ρ, θ)` in `[0..6]` (zeroed by the kernel), the rotation scale
//! `k` in `[6]` (kept; 0 or negative means 1) and, written by the kernel, the applied step's
//! norm `‖(ρ, k·θ)‖` in `[7]` (see [`crate::reference::pose_update::pose_update_scaled`]).

use super::pipeline::{bind, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/pose_update.wgsl`.
pub struct PoseUpdate {
    pipeline: wgpu::ComputePipeline,
}

impl PoseUpdate {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "pose_update", shader_source!("pose_update"));
        PoseUpdate {
            pipeline: pipeline(gpu, &module, "main"),
        }
    }

    /// `camera`: a [`crate::kernels::layout::CameraPose`] buffer; `tau`: 8 floats, laid out as the
    /// module's header says.
    pub fn bind(
        &self,
        gpu: &GpuContext,
        camera: &wgpu::Buffer,
        tau: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        bind(
            gpu,
            &self.pipeline,
            &[camera.as_entire_binding(), tau.as_entire_binding()],
        )
    }

    /// Records the kernel's dispatch into `pass`.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup) {
        dispatch(pass, &self.pipeline, bg, 1);
    }
}
