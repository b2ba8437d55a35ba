//! Host side of `shaders/vq_accumulate.wgsl`: per-codeword counts and sums, in a fixed order.

use super::{ROW_WORKGROUP_SIZE, bind, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/vq_accumulate.wgsl`.
pub struct VqAccumulate {
    pipeline: wgpu::ComputePipeline,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/vq_accumulate.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct VqAccumulateBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub features: &'a wgpu::Buffer,
    pub codeword_from_feature: &'a wgpu::Buffer,
    pub count_from_codeword: &'a wgpu::Buffer,
    pub sum_from_codeword: &'a wgpu::Buffer,
}

impl VqAccumulate {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "vq_accumulate", shader_source!("vq_accumulate"));
        VqAccumulate {
            pipeline: pipeline(gpu, &module, "main"),
        }
    }

    /// A bind group of these buffers for the kernel.
    pub fn bind(&self, gpu: &GpuContext, b: VqAccumulateBindings) -> wgpu::BindGroup {
        bind(
            gpu,
            &self.pipeline,
            &[
                b.params,
                b.features.as_entire_binding(),
                b.codeword_from_feature.as_entire_binding(),
                b.count_from_codeword.as_entire_binding(),
                b.sum_from_codeword.as_entire_binding(),
            ],
        )
    }

    /// One 64-thread workgroup per (codeword, 64 components of D).
    pub fn dispatch(
        &self,
        pass: &mut wgpu::ComputePass,
        bg: &wgpu::BindGroup,
        codewords: u32,
        dim: u32,
    ) {
        dispatch(
            pass,
            &self.pipeline,
            bg,
            codewords * dim.div_ceil(ROW_WORKGROUP_SIZE),
        );
    }
}
