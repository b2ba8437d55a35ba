//! Host side of `shaders/entropy.wgsl`: per-row Shannon entropy of `softmax(logits)` and the
//! rows ordered by descending entropy (the kernel's keys, then the stable radix sort), so the
//! top M are the first M of the order.

use super::buffers::{storage, upload};
use super::layout::{EntropyParams, MAX_CODEWORDS, WORKGROUP_SIZE};
use super::pipeline::{bind_with_uniform, dispatch, pipeline, shader, shader_source};
use super::prefix_sum::PrefixSum;
use super::radix_sort::{RadixSort, SortScratch};
use super::relevance::pad_rows;
use crate::arena::UniformArena;
use crate::gpu::{GpuContext, GpuError};

/// The pipelines of `shaders/entropy.wgsl`.
pub struct Entropy {
    pipeline: wgpu::ComputePipeline,
    sort: RadixSort,
    prefix: PrefixSum,
    scratch: SortScratch,
    arena: UniformArena,
    /// Bound in place of a supervision buffer when there is none.
    dummy: Option<wgpu::Buffer>,
}

/// GPU buffers of one entropy ranking of `count` rows.
pub struct EntropyBuffers {
    /// Rows ranked.
    pub count: u32,
    /// Entropy per row.
    pub entropy: wgpu::Buffer,
    keys: [wgpu::Buffer; 2],
    rows: [wgpu::Buffer; 2],
    /// Which pair holds the sorted order after [`Entropy::encode`].
    result: usize,
}

impl EntropyBuffers {
    /// Buffers for `count` rows.
    pub fn new(gpu: &GpuContext, count: u32) -> Self {
        let b = u64::from(count) * 4;
        EntropyBuffers {
            count,
            entropy: storage(gpu, "entropy", b),
            keys: [
                storage(gpu, "entropy keys 0", b),
                storage(gpu, "entropy keys 1", b),
            ],
            rows: [
                storage(gpu, "entropy rows 0", b),
                storage(gpu, "entropy rows 1", b),
            ],
            result: 0,
        }
    }

    /// Row indices by descending entropy (ties: ascending index), after the submit.
    pub fn order(&self) -> &wgpu::Buffer {
        &self.rows[self.result]
    }
}

impl Entropy {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "entropy", shader_source!("entropy"));
        Entropy {
            pipeline: pipeline(gpu, &module, "main"),
            sort: RadixSort::new(gpu),
            prefix: PrefixSum::new(gpu),
            scratch: SortScratch::default(),
            arena: UniformArena::new(gpu, 256),
            dummy: None,
        }
    }

    /// Records the entropy of `bufs.count` rows of `logits` (`⌈L/4⌉` vec4s each) and their
    /// sort by descending entropy, and queues the uniforms: submit `enc` before the next call.
    /// With `supervision` (`count` f32s and a minimum), rows below the minimum rank last (in
    /// index order), after every supervised row.
    pub fn encode(
        &mut self,
        gpu: &GpuContext,
        enc: &mut wgpu::CommandEncoder,
        logits: &wgpu::Buffer,
        codewords: u32,
        supervision: Option<(&wgpu::Buffer, f32)>,
        bufs: &mut EntropyBuffers,
    ) -> Result<(), GpuError> {
        let l = codewords as usize;
        if l == 0 || l > MAX_CODEWORDS {
            return Err(GpuError::Input(format!(
                "entropy: {l} codewords, need 1..={MAX_CODEWORDS}"
            )));
        }
        let need = u64::from(bufs.count) * l.div_ceil(4) as u64 * 16;
        if logits.size() < need {
            return Err(GpuError::Input(format!(
                "entropy: logits buffer of {} bytes, need {need}",
                logits.size()
            )));
        }
        if let Some((b, _)) = supervision
            && b.size() < u64::from(bufs.count) * 4
        {
            return Err(GpuError::Input(format!(
                "entropy: supervision buffer of {} bytes for {} rows",
                b.size(),
                bufs.count
            )));
        }
        if bufs.count == 0 {
            return Ok(());
        }
        let params = EntropyParams {
            count: bufs.count,
            codewords,
            masked: u32::from(supervision.is_some()),
            min_supervision: supervision.map_or(0.0, |s| s.1),
        };
        let sup = match supervision {
            Some((b, _)) => b,
            None => self
                .dummy
                .get_or_insert_with(|| storage(gpu, "entropy no supervision", 16)),
        };
        let bg = bind_with_uniform(
            gpu,
            &self.pipeline,
            &mut self.arena,
            &params,
            &[logits, &bufs.entropy, &bufs.keys[0], &bufs.rows[0], sup],
        );
        let plan = self.sort.plan(
            gpu,
            &mut self.arena,
            &self.prefix,
            &mut self.scratch,
            [&bufs.keys[0], &bufs.keys[1]],
            [&bufs.rows[0], &bufs.rows[1]],
            bufs.count,
            32,
            None,
        );
        bufs.result = plan.result;
        self.arena.upload(gpu);
        let mut pass = enc.begin_compute_pass(&Default::default());
        dispatch(
            &mut pass,
            &self.pipeline,
            &bg,
            bufs.count.div_ceil(WORKGROUP_SIZE),
        );
        self.sort.dispatch(&mut pass, &self.prefix, &plan);
        Ok(())
    }
}

/// Uploads `N×L` logits (padding lanes NaN), ranks them on the GPU and reads back every row's
/// entropy and the first `m` rows of the order. For tests and one-off use.
pub fn entropy_top_m(
    gpu: &GpuContext,
    logits: &[f32],
    codewords: usize,
    m: usize,
) -> Result<(Vec<f32>, Vec<u32>), GpuError> {
    entropy_top_m_supervised(gpu, logits, codewords, None, m)
}

/// [`entropy_top_m`] with per-row supervision and its minimum (rows below it rank last).
pub fn entropy_top_m_supervised(
    gpu: &GpuContext,
    logits: &[f32],
    codewords: usize,
    supervision: Option<(&[f32], f32)>,
    m: usize,
) -> Result<(Vec<f32>, Vec<u32>), GpuError> {
    if codewords == 0 || !logits.len().is_multiple_of(codewords) {
        return Err(GpuError::Input(format!(
            "entropy: {} logits is not a whole number of rows of L = {codewords}",
            logits.len()
        )));
    }
    let n = logits.len() / codewords;
    let count = u32::try_from(n).map_err(|_| GpuError::Input(format!("{n} rows: too many")))?;
    if m > n {
        return Err(GpuError::Input(format!("entropy: top {m} of {n} rows")));
    }
    let buf = upload(
        gpu,
        "entropy logits",
        &pad_rows(logits, codewords, f32::NAN),
    );
    if let Some((s, _)) = supervision
        && s.len() != n
    {
        return Err(GpuError::Input(format!(
            "entropy: {} supervision values for {n} rows",
            s.len()
        )));
    }
    let sup = supervision.map(|(s, min)| (upload(gpu, "entropy supervision", s), min));
    let mut k = Entropy::new(gpu);
    let mut bufs = EntropyBuffers::new(gpu, count);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    k.encode(
        gpu,
        &mut enc,
        &buf,
        codewords as u32,
        sup.as_ref().map(|(b, m)| (b, *m)),
        &mut bufs,
    )?;
    gpu.submit([enc.finish()]);
    Ok((
        gpu.read::<f32>(&bufs.entropy, n)?,
        gpu.read::<u32>(bufs.order(), m)?,
    ))
}
