//! Host side of `shaders/prefix_sum.wgsl`: an exclusive scan of any length, as a recursion of
//! 1024-value block scans.

use super::buffers::storage;
use super::pipeline::{bind, dispatch, pipeline, shader, shader_source};
use crate::arena::UniformArena;
use crate::gpu::GpuContext;
use crate::kernels::layout::SortParams;

/// Values one workgroup scans (4 per thread).
pub const BLOCK: u32 = 1024;

/// The pipelines of `shaders/prefix_sum.wgsl`.
pub struct PrefixSum {
    scan: wgpu::ComputePipeline,
    add: wgpu::ComputePipeline,
}

/// Block-sum buffers for each level of the recursion, grown on demand.
#[derive(Default)]
pub struct ScanScratch {
    levels: Vec<(u32, wgpu::Buffer)>,
}

impl ScanScratch {
    fn ensure(&mut self, gpu: &GpuContext, count: u32) {
        let mut n = count;
        let mut level = 0;
        loop {
            let blocks = n.div_ceil(BLOCK).max(1);
            if self.levels.len() <= level || self.levels[level].0 < blocks {
                let buf = storage(gpu, "scan block sums", blocks as u64 * 4);
                if self.levels.len() <= level {
                    self.levels.push((blocks, buf));
                } else {
                    self.levels[level] = (blocks, buf);
                }
            }
            if blocks == 1 {
                break;
            }
            n = blocks;
            level += 1;
        }
    }
}

/// One recorded scan: bind groups per level, ready to dispatch.
pub struct ScanPlan {
    steps: Vec<(bool, wgpu::BindGroup, u32)>,
    total_level: usize,
}

impl PrefixSum {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "prefix_sum", shader_source!("prefix_sum"));
        PrefixSum {
            scan: pipeline(gpu, &module, "scan_blocks"),
            add: pipeline(gpu, &module, "add_block_offsets"),
        }
    }

    /// Plans an in-place exclusive scan of `data[..count]`. Bind groups are made here; the
    /// uniforms go into `arena`.
    pub fn plan(
        &self,
        gpu: &GpuContext,
        arena: &mut UniformArena,
        scratch: &mut ScanScratch,
        data: &wgpu::Buffer,
        count: u32,
    ) -> ScanPlan {
        scratch.ensure(gpu, count);
        let mut counts = vec![count];
        while *counts.last().unwrap_or(&1) > BLOCK {
            let c = counts.last().copied().unwrap_or(1).div_ceil(BLOCK);
            counts.push(c);
        }
        let mut slots = Vec::new();
        for &c in &counts {
            let p = SortParams {
                count: c,
                shift: 0,
                num_blocks: c.div_ceil(BLOCK).max(1),
                dynamic: 0,
            };
            slots.push((p.num_blocks, arena.push(&p)));
        }
        // Level l scans (or adds its block offsets back into) level l − 1's sums, `data` at 0.
        let step = |pipeline: &wgpu::ComputePipeline, level: usize| {
            let (blocks, slot) = slots[level];
            let input = if level == 0 {
                data
            } else {
                &scratch.levels[level - 1].1
            };
            let sums = &scratch.levels[level].1;
            let bg = bind(
                gpu,
                pipeline,
                &[
                    arena.binding(slot),
                    input.as_entire_binding(),
                    sums.as_entire_binding(),
                ],
            );
            (bg, blocks)
        };
        let mut steps = Vec::new();
        for level in 0..slots.len() {
            let (bg, blocks) = step(&self.scan, level);
            steps.push((true, bg, blocks));
        }
        for level in (0..slots.len().saturating_sub(1)).rev() {
            let (bg, blocks) = step(&self.add, level);
            steps.push((false, bg, blocks));
        }
        ScanPlan {
            steps,
            total_level: slots.len() - 1,
        }
    }

    /// Records the kernel's dispatch into `pass`.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, plan: &ScanPlan) {
        for (is_scan, bg, blocks) in &plan.steps {
            dispatch(
                pass,
                if *is_scan { &self.scan } else { &self.add },
                bg,
                *blocks,
            );
        }
    }

    /// The buffer whose first u32 holds the scan's total once `plan` has run.
    pub fn total<'a>(&self, scratch: &'a ScanScratch, plan: &ScanPlan) -> &'a wgpu::Buffer {
        &scratch.levels[plan.total_level].1
    }
}

/// Uploads `values`, scans them on the GPU and reads the exclusive scan and total back.
/// For tests and one-off use; the renderer plans scans into its own submissions.
pub fn exclusive_scan(
    gpu: &GpuContext,
    values: &[u32],
) -> Result<(Vec<u32>, u32), crate::GpuError> {
    let n = u32::try_from(values.len())
        .map_err(|_| crate::GpuError::Input("too many values".into()))?;
    let prefix = PrefixSum::new(gpu);
    let mut arena = UniformArena::new(gpu, 64);
    let mut scratch = ScanScratch::default();
    let data = storage(gpu, "scan data", values.len() as u64 * 4);
    gpu.queue
        .write_buffer(&data, 0, bytemuck::cast_slice(values));
    let plan = prefix.plan(gpu, &mut arena, &mut scratch, &data, n);
    arena.upload(gpu);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        prefix.dispatch(&mut pass, &plan);
    }
    gpu.submit([enc.finish()]);
    let out = gpu.read::<u32>(&data, values.len())?;
    let total = gpu.read::<u32>(prefix.total(&scratch, &plan), 1)?[0];
    Ok((out, total))
}
