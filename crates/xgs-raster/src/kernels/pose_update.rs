//! Host side of `shaders/pose_update.wgsl`.

use super::{bind, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

pub struct PoseUpdate {
    pipeline: wgpu::ComputePipeline,
}

impl PoseUpdate {
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "pose_update", shader_source!("pose_update"));
        PoseUpdate {
            pipeline: pipeline(gpu, &module, "main"),
        }
    }

    /// `camera`: a [`crate::layout::CameraPose`] buffer; `tau`: 8 floats, (ρ, θ) first.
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

    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, bg, &[]);
        pass.dispatch_workgroups(1, 1, 1);
    }
}
