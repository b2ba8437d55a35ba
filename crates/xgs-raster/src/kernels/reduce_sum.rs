//! Host side of `shaders/reduce_sum.wgsl`: the fixed-order sum of a loss kernel's per-workgroup
//! partials into one slot of a [`LossHistory`], so the loss value stays on the GPU and the
//! optimiser reads it back only every few iterations. No float atomics anywhere: the same input
//! gives a bit-identical loss on one device.

use super::buffers::storage;
use super::layout::{LossParams, ReduceParams, WORKGROUP_SIZE};
use super::pipeline::{bind, dispatch, pipeline, shader, shader_source};
use crate::arena::UniformArena;
use crate::gpu::{GpuContext, GpuError};

/// The pipelines of `shaders/reduce_sum.wgsl`.
pub struct ReduceSum {
    pipeline: wgpu::ComputePipeline,
}

impl ReduceSum {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "reduce_sum", shader_source!("reduce_sum"));
        ReduceSum {
            pipeline: pipeline(gpu, &module, "main"),
        }
    }

    /// `params` holds a [`ReduceParams`] (count, slot, accumulate).
    pub fn bind(
        &self,
        gpu: &GpuContext,
        params: wgpu::BindingResource,
        loss_partial_from_workgroup: &wgpu::Buffer,
        history: &LossHistory,
    ) -> wgpu::BindGroup {
        bind(
            gpu,
            &self.pipeline,
            &[
                params,
                loss_partial_from_workgroup.as_entire_binding(),
                history.buffer.as_entire_binding(),
            ],
        )
    }

    /// One workgroup, whatever the count.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup) {
        dispatch(pass, &self.pipeline, bg, 1);
    }
}

/// Uniforms summing `count` partials into the history slot of `iteration`; `accumulate` adds
/// to the slot (a second loss term of the same iteration) instead of overwriting it.
pub fn reduce_params(count: u32, iteration: u64, accumulate: bool) -> ReduceParams {
    ReduceParams {
        count,
        slot: LossHistory::slot(iteration),
        accumulate: u32::from(accumulate),
        _pad: 0,
    }
}

/// A ring of loss values on the GPU: iteration `i` writes slot `i % SLOTS`.
pub struct LossHistory {
    /// `SLOTS` f32s.
    pub buffer: wgpu::Buffer,
}

impl LossHistory {
    /// Length of the ring: how many iterations may pass between readbacks.
    pub const SLOTS: u32 = 64;

    /// A zeroed history.
    pub fn new(gpu: &GpuContext) -> Self {
        LossHistory {
            buffer: storage(gpu, "loss_history", u64::from(Self::SLOTS) * 4),
        }
    }

    /// The slot iteration `iteration` writes.
    pub fn slot(iteration: u64) -> u32 {
        (iteration % u64::from(Self::SLOTS)) as u32
    }

    /// Every slot (blocking readback; call every few iterations, not every one).
    pub fn read(&self, gpu: &GpuContext) -> Result<Vec<f32>, GpuError> {
        gpu.read::<f32>(&self.buffer, Self::SLOTS as usize)
    }
}

/// Workgroups (hence partials) of a loss kernel over `pixels` pixels.
pub fn partial_count(pixels: u32) -> u32 {
    pixels.div_ceil(WORKGROUP_SIZE).max(1)
}

/// One loss kernel over `pixels` pixels, then `reduce_sum` of its partials into a fresh
/// [`LossHistory`], submitted and read back: the one-shot loss functions' common part.
/// `bind_loss` makes the loss kernel's bind group from its uniform (`params`, in an arena
/// here) and the partials buffer; `dispatch_loss` records it.
pub(crate) fn loss_once(
    gpu: &GpuContext,
    params: &LossParams,
    pixels: u32,
    bind_loss: impl FnOnce(wgpu::BindingResource, &wgpu::Buffer) -> wgpu::BindGroup,
    dispatch_loss: impl FnOnce(&mut wgpu::ComputePass, &wgpu::BindGroup),
) -> Result<f32, GpuError> {
    let reduce = ReduceSum::new(gpu);
    let history = LossHistory::new(gpu);
    let mut arena = UniformArena::new(gpu, 2);
    let partials = storage(
        gpu,
        "loss_partial_from_workgroup",
        u64::from(partial_count(pixels)) * 4,
    );
    let loss_slot = arena.push(params);
    let reduce_slot = arena.push(&reduce_params(partial_count(pixels), 0, false));
    let bg = bind_loss(arena.binding(loss_slot), &partials);
    let reduce_bg = reduce.bind(gpu, arena.binding(reduce_slot), &partials, &history);
    arena.upload(gpu);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        dispatch_loss(&mut pass, &bg);
        reduce.dispatch(&mut pass, &reduce_bg);
    }
    gpu.submit([enc.finish()]);
    Ok(history.read(gpu)?[0])
}
