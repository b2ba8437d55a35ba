//! Host side of `shaders/vq_accumulate.wgsl`: per-codeword counts and sums as one reduction
//! over the assignments, in partials per chunk of features, in a fixed order.

use super::pipeline::{bind, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// Components of D per workgroup (its threads).
const BLOCK: u32 = 64;

/// Most chunks a batch is cut into: enough workgroups to fill a GPU, few enough partials
/// (`chunks × L × D` floats) to keep the buffer and vq_update's adds small.
pub const MAX_CHUNKS: u32 = 64;

/// Smallest chunk: below it a workgroup's walk is shorter than its setup, and each chunk
/// more is one more partial for every (l, d) thread of vq_update to add (4800 features: 5
/// chunks × ⌈D/64⌉ workgroups, enough for a CPU's cores).
pub const MIN_CHUNK_FEATURES: u32 = 1024;

/// `(chunk_features, chunks)` for a batch of `count` features.
pub fn chunking(count: u32) -> (u32, u32) {
    let per = count.div_ceil(MAX_CHUNKS).max(MIN_CHUNK_FEATURES);
    (per, count.div_ceil(per))
}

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
    pub partial_count: &'a wgpu::Buffer,
    pub partial_sum: &'a wgpu::Buffer,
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
                b.partial_count.as_entire_binding(),
                b.partial_sum.as_entire_binding(),
            ],
        )
    }

    /// One 64-thread workgroup per (chunk, 64 components of D).
    pub fn dispatch(
        &self,
        pass: &mut wgpu::ComputePass,
        bg: &wgpu::BindGroup,
        chunks: u32,
        dim: u32,
    ) {
        dispatch(pass, &self.pipeline, bg, chunks * dim.div_ceil(BLOCK));
    }
}
