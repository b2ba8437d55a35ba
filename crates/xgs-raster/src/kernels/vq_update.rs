//! Host side of `shaders/vq_update.wgsl`: the EMA update with dead-code restarts (two entry
//! points, dispatched in order in one pass).

use super::layout::{ROW_WORKGROUP_SIZE, WORKGROUP_SIZE};
use super::pipeline::{bind, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/vq_update.wgsl`.
pub struct VqUpdate {
    codewords: wgpu::ComputePipeline,
    counts: wgpu::ComputePipeline,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/vq_update.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct VqUpdateBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub partial_count: &'a wgpu::Buffer,
    pub partial_sum: &'a wgpu::Buffer,
    pub reservoir: &'a wgpu::Buffer,
    pub reservoir_row_from_codeword: &'a wgpu::Buffer,
    pub ema_count: &'a wgpu::Buffer,
    pub ema_sum: &'a wgpu::Buffer,
    pub codebook: &'a wgpu::Buffer,
    pub codebook_t: &'a wgpu::Buffer,
}

impl VqUpdate {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "vq_update", shader_source!("vq_update"));
        VqUpdate {
            codewords: pipeline(gpu, &module, "codewords"),
            counts: pipeline(gpu, &module, "counts"),
        }
    }

    /// Bind groups of the two entry points (same resources; each layout keeps what it uses).
    pub fn bind(
        &self,
        gpu: &GpuContext,
        b: VqUpdateBindings,
    ) -> (wgpu::BindGroup, wgpu::BindGroup) {
        let all = [
            b.params,
            b.partial_count.as_entire_binding(),
            b.partial_sum.as_entire_binding(),
            b.reservoir.as_entire_binding(),
            b.reservoir_row_from_codeword.as_entire_binding(),
            b.ema_count.as_entire_binding(),
            b.ema_sum.as_entire_binding(),
            b.codebook.as_entire_binding(),
            b.codebook_t.as_entire_binding(),
        ];
        let numbered: Vec<(u32, wgpu::BindingResource)> = all
            .iter()
            .enumerate()
            .map(|(i, r)| (i as u32, r.clone()))
            .collect();
        let counts: Vec<(u32, wgpu::BindingResource)> = numbered
            .iter()
            .filter(|(i, _)| [0, 1, 4, 5].contains(i))
            .cloned()
            .collect();
        (
            bind(gpu, &self.codewords, &all),
            super::pipeline::bind_numbered(gpu, &self.counts, &counts),
        )
    }

    /// `codewords` over L·D threads, then `counts` over L.
    pub fn dispatch(
        &self,
        pass: &mut wgpu::ComputePass,
        bgs: &(wgpu::BindGroup, wgpu::BindGroup),
        codewords: u32,
        dim: u32,
    ) {
        dispatch(
            pass,
            &self.codewords,
            &bgs.0,
            (codewords * dim).div_ceil(WORKGROUP_SIZE),
        );
        dispatch(
            pass,
            &self.counts,
            &bgs.1,
            codewords.div_ceil(ROW_WORKGROUP_SIZE),
        );
    }
}
