//! Host side of `shaders/radix_sort.wgsl`: a stable LSD sort of (key, value) pairs over the low
//! `bits` of the key, 4 bits per pass, ping-ponging between two buffer pairs.

use super::buffers::storage;
use super::pipeline::{bind, bind_numbered, dispatch, pipeline, shader, shader_source};
use super::prefix_sum::{PrefixSum, ScanPlan, ScanScratch};
use crate::arena::UniformArena;
use crate::gpu::GpuContext;
use crate::kernels::layout::SortParams;

/// Keys one workgroup histograms and scatters per pass.
pub const BLOCK: u32 = 1024;
/// Key bits per pass (16 buckets).
pub const BITS_PER_PASS: u32 = 4;

/// The pipelines of `shaders/radix_sort.wgsl`.
pub struct RadixSort {
    histogram: wgpu::ComputePipeline,
    scatter: wgpu::ComputePipeline,
}

/// Scratch for one sort: digit counts, later offsets (`16 × blocks` u32).
#[derive(Default)]
pub struct SortScratch {
    digit_offsets: Option<(u64, wgpu::Buffer)>,
    /// The prefix sum's scratch, reused by every pass.
    pub scan: ScanScratch,
}

struct Pass {
    histogram: wgpu::BindGroup,
    scan: ScanPlan,
    scatter: wgpu::BindGroup,
}

/// A sort's bind groups, made before encoding so one submission can hold it.
pub struct SortPlan {
    passes: Vec<Pass>,
    blocks: u32,
    /// Which of the two buffer pairs holds the sorted result (0 = the input pair).
    pub result: usize,
}

impl RadixSort {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "radix_sort", shader_source!("radix_sort"));
        RadixSort {
            histogram: pipeline(gpu, &module, "histogram"),
            scatter: pipeline(gpu, &module, "scatter"),
        }
    }

    /// Plans sorting `keys[0]`/`values[0]` (first `count` entries) by the key's low `bits`.
    #[allow(clippy::too_many_arguments)]
    pub fn plan(
        &self,
        gpu: &GpuContext,
        arena: &mut UniformArena,
        prefix: &PrefixSum,
        scratch: &mut SortScratch,
        keys: [&wgpu::Buffer; 2],
        values: [&wgpu::Buffer; 2],
        count: u32,
        bits: u32,
        dynamic_count: Option<&wgpu::Buffer>,
    ) -> SortPlan {
        let blocks = count.div_ceil(BLOCK).max(1);
        let entries = 16 * blocks as u64;
        if scratch
            .digit_offsets
            .as_ref()
            .is_none_or(|(n, _)| *n < entries)
        {
            scratch.digit_offsets =
                Some((entries, storage(gpu, "radix digit offsets", entries * 4)));
        }
        let offsets = match &scratch.digit_offsets {
            Some((_, b)) => b.clone(),
            None => unreachable!("allocated above"),
        };
        let passes_needed = bits.div_ceil(BITS_PER_PASS);
        let mut passes = Vec::new();
        for p in 0..passes_needed {
            let (src, dst) = ((p % 2) as usize, ((p + 1) % 2) as usize);
            let params = SortParams {
                count,
                shift: p * BITS_PER_PASS,
                num_blocks: blocks,
                dynamic: dynamic_count.is_some() as u32,
            };
            let slot = arena.push(&params);
            // Unread when not dynamic; any read-only buffer of this dispatch will do.
            let dynamic = dynamic_count.unwrap_or(keys[src]);
            let histogram = bind_numbered(
                gpu,
                &self.histogram,
                &[
                    (0, arena.binding(slot)),
                    (1, keys[src].as_entire_binding()),
                    (3, offsets.as_entire_binding()),
                    (6, dynamic.as_entire_binding()),
                ],
            );
            let scan = prefix.plan(gpu, arena, &mut scratch.scan, &offsets, 16 * blocks);
            let scatter = bind(
                gpu,
                &self.scatter,
                &[
                    arena.binding(slot),
                    keys[src].as_entire_binding(),
                    values[src].as_entire_binding(),
                    offsets.as_entire_binding(),
                    keys[dst].as_entire_binding(),
                    values[dst].as_entire_binding(),
                    dynamic.as_entire_binding(),
                ],
            );
            passes.push(Pass {
                histogram,
                scan,
                scatter,
            });
        }
        SortPlan {
            passes,
            blocks,
            result: (passes_needed % 2) as usize,
        }
    }

    /// Records the kernel's dispatch into `pass`.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, prefix: &PrefixSum, plan: &SortPlan) {
        for p in &plan.passes {
            dispatch(pass, &self.histogram, &p.histogram, plan.blocks);
            prefix.dispatch(pass, &p.scan);
            dispatch(pass, &self.scatter, &p.scatter, plan.blocks);
        }
    }
}

/// Uploads pairs, sorts them on the GPU by the low `bits` of the key, reads them back.
/// For tests and one-off use; the renderer plans sorts into its own submissions.
pub fn sort_pairs(
    gpu: &GpuContext,
    keys: &[u32],
    values: &[u32],
    bits: u32,
) -> Result<(Vec<u32>, Vec<u32>), crate::GpuError> {
    if keys.len() != values.len() {
        return Err(crate::GpuError::Input(format!(
            "{} keys but {} values",
            keys.len(),
            values.len()
        )));
    }
    let n =
        u32::try_from(keys.len()).map_err(|_| crate::GpuError::Input("too many keys".into()))?;
    let sort = RadixSort::new(gpu);
    let prefix = PrefixSum::new(gpu);
    let mut arena = UniformArena::new(gpu, 256);
    let mut scratch = SortScratch::default();
    let bytes = keys.len() as u64 * 4;
    let k = [storage(gpu, "keys 0", bytes), storage(gpu, "keys 1", bytes)];
    let v = [
        storage(gpu, "values 0", bytes),
        storage(gpu, "values 1", bytes),
    ];
    gpu.queue.write_buffer(&k[0], 0, bytemuck::cast_slice(keys));
    gpu.queue
        .write_buffer(&v[0], 0, bytemuck::cast_slice(values));
    let plan = sort.plan(
        gpu,
        &mut arena,
        &prefix,
        &mut scratch,
        [&k[0], &k[1]],
        [&v[0], &v[1]],
        n,
        bits,
        None,
    );
    arena.upload(gpu);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        sort.dispatch(&mut pass, &prefix, &plan);
    }
    gpu.submit([enc.finish()]);
    Ok((
        gpu.read::<u32>(&k[plan.result], keys.len())?,
        gpu.read::<u32>(&v[plan.result], keys.len())?,
    ))
}
