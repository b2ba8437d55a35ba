//! Host side of `shaders/semantic_softmax.wgsl`: per-Gaussian softmax of the codebook logits
//! (`forward`) and its backward (`backward`).

use super::layout::WORKGROUP_SIZE;
use super::pipeline::{bind_numbered, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/semantic_softmax.wgsl`.
pub struct SemanticSoftmax {
    forward: wgpu::ComputePipeline,
    backward: wgpu::ComputePipeline,
}

impl SemanticSoftmax {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "semantic_softmax", shader_source!("semantic_softmax"));
        SemanticSoftmax {
            forward: pipeline(gpu, &module, "forward"),
            backward: pipeline(gpu, &module, "backward"),
        }
    }

    /// `logits` → `weights`.
    pub fn bind_forward(
        &self,
        gpu: &GpuContext,
        params: wgpu::BindingResource,
        logits: &wgpu::Buffer,
        weights: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        bind_numbered(
            gpu,
            &self.forward,
            &[
                (0, params),
                (1, logits.as_entire_binding()),
                (2, weights.as_entire_binding()),
            ],
        )
    }

    /// `weights`, `v_weights` → `v_logits` (overwritten).
    pub fn bind_backward(
        &self,
        gpu: &GpuContext,
        params: wgpu::BindingResource,
        weights: &wgpu::Buffer,
        v_weights: &wgpu::Buffer,
        v_logits: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        bind_numbered(
            gpu,
            &self.backward,
            &[
                (0, params),
                (2, weights.as_entire_binding()),
                (3, v_weights.as_entire_binding()),
                (4, v_logits.as_entire_binding()),
            ],
        )
    }

    /// Records `w = softmax(z)` for `n` Gaussians.
    pub fn dispatch_forward(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, n: u32) {
        dispatch(pass, &self.forward, bg, n.div_ceil(WORKGROUP_SIZE));
    }

    /// Records dL/dz from dL/dw for `n` Gaussians.
    pub fn dispatch_backward(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, n: u32) {
        dispatch(pass, &self.backward, bg, n.div_ceil(WORKGROUP_SIZE));
    }
}
