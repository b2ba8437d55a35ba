//! Host side of `shaders/odometry_solve.wgsl`: sums the system partials and takes one
//! Levenberg–Marquardt step on the [`OdometryState`](crate::kernels::layout::OdometryState)
//! buffer, on the GPU, so a frame's steps need no readback.

use super::pipeline::{bind, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// The kernel's source, before [`super::compose`].
pub fn source() -> String {
    super::odometry_system::with_system_sum(shader_source!("odometry_solve"))
}

/// The pipelines of `shaders/odometry_solve.wgsl`.
pub struct OdometrySolve {
    pipeline: wgpu::ComputePipeline,
}

impl OdometrySolve {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "odometry_solve", &source());
        OdometrySolve {
            pipeline: pipeline(gpu, &module, "main"),
        }
    }

    /// `params`: the step's [`OdometryParams`](crate::kernels::layout::OdometryParams)
    /// (`partials` = the system dispatch's workgroups).
    pub fn bind(
        &self,
        gpu: &GpuContext,
        params: wgpu::BindingResource,
        system_partial_from_workgroup: &wgpu::Buffer,
        state: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        bind(
            gpu,
            &self.pipeline,
            &[
                params,
                system_partial_from_workgroup.as_entire_binding(),
                state.as_entire_binding(),
            ],
        )
    }

    /// One workgroup.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup) {
        dispatch(pass, &self.pipeline, bg, 1);
    }
}
