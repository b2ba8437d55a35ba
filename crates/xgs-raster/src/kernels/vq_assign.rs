//! Host side of `shaders/vq_assign.wgsl`: nearest codeword and confidence per feature.

use super::{ROW_WORKGROUP_SIZE, bind, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// Assignment of a masked (low-confidence) feature.
pub const NONE: u32 = u32::MAX;

/// The pipelines of `shaders/vq_assign.wgsl`.
pub struct VqAssign {
    pipeline: wgpu::ComputePipeline,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/vq_assign.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct VqAssignBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub features: &'a wgpu::Buffer,
    pub codebook: &'a wgpu::Buffer,
    pub codeword_from_feature: &'a wgpu::Buffer,
    pub confidence_from_feature: &'a wgpu::Buffer,
}

impl VqAssign {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "vq_assign", shader_source!("vq_assign"));
        VqAssign {
            pipeline: pipeline(gpu, &module, "main"),
        }
    }

    /// A bind group of these buffers for the kernel.
    pub fn bind(&self, gpu: &GpuContext, b: VqAssignBindings) -> wgpu::BindGroup {
        bind(
            gpu,
            &self.pipeline,
            &[
                b.params,
                b.features.as_entire_binding(),
                b.codebook.as_entire_binding(),
                b.codeword_from_feature.as_entire_binding(),
                b.confidence_from_feature.as_entire_binding(),
            ],
        )
    }

    /// One thread per feature.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, count: u32) {
        dispatch(pass, &self.pipeline, bg, count.div_ceil(ROW_WORKGROUP_SIZE));
    }
}
