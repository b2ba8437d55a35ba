//! The online EMA vector quantiser on the GPU: a codebook `E` (L×D, and its transpose for
//! `vq_assign`) with its EMA statistics, updated from batches of observed features by
//! `vq_assign` (a tiled N×L distance product) → `vq_accumulate` (one reduction over the
//! assignments, in per-chunk partials) → `vq_update` (adds the partials, EMA) in one submission. The host keeps the reservoir of recent features and picks the rows dead
//! codes restart from (it owns the random state); everything per feature stays on the GPU.

use crate::gpu::{GpuContext, GpuError};
use crate::kernels::buffers::storage;
use crate::kernels::layout::{MAX_CODEWORDS, VqParams};
use crate::kernels::vq_accumulate::{VqAccumulate, VqAccumulateBindings, chunking};
use crate::kernels::vq_assign::{VqAssign, VqAssignBindings};
use crate::kernels::vq_update::{VqUpdate, VqUpdateBindings};

/// Constants of the quantiser (the paper's defaults in [`VqConfig::paper`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VqConfig {
    /// L, the number of codewords.
    pub codewords: u32,
    /// D, the feature dimension.
    pub dim: u32,
    /// τ of the confidence softmax.
    pub temperature: f32,
    /// γ: features whose top confidence is below it are not counted.
    pub min_confidence: f32,
    /// λ of the EMA.
    pub decay: f32,
    /// Added to EMA counts before dividing, so a codeword that got nothing stays finite.
    pub eps: f32,
    /// δ: codewords whose EMA count falls below it restart from the reservoir.
    pub dead_threshold: f32,
}

impl VqConfig {
    /// L = 64, λ = 0.96, τ = 0.7 (paper); γ = 1.5/L (half again the uniform confidence), ε =
    /// 1e-5, δ = 0.5 (our choices: the paper gives no values).
    pub fn paper(dim: u32) -> VqConfig {
        VqConfig {
            codewords: 64,
            dim,
            temperature: 0.7,
            min_confidence: 1.5 / 64.0,
            decay: 0.96,
            eps: 1e-5,
            dead_threshold: 0.5,
        }
    }

    fn params(&self, count: u32, reservoir_rows: u32, decay: f32) -> VqParams {
        let (chunk_features, chunks) = chunking(count);
        VqParams {
            chunk_features,
            chunks,
            count,
            dim: self.dim,
            codewords: self.codewords,
            reservoir_rows,
            temperature: self.temperature,
            min_confidence: self.min_confidence,
            decay,
            eps: self.eps,
            dead_threshold: self.dead_threshold,
            ..Default::default()
        }
    }
}

/// A codebook and its EMA state on the GPU.
pub struct GpuVq {
    gpu: GpuContext,
    /// The constants it was made with.
    pub cfg: VqConfig,
    assign: VqAssign,
    accumulate: VqAccumulate,
    update: VqUpdate,
    params: wgpu::Buffer,
    /// `L × D` codewords, row-major.
    pub codebook: wgpu::Buffer,
    /// The same, transposed (`D × L`): what `vq_assign` reads.
    codebook_t: wgpu::Buffer,
    ema_count: wgpu::Buffer,
    ema_sum: wgpu::Buffer,
    partial_count: Option<wgpu::Buffer>,
    partial_sum: Option<wgpu::Buffer>,
    row_from_codeword: wgpu::Buffer,
    features: Option<wgpu::Buffer>,
    codeword_from_feature: Option<wgpu::Buffer>,
    confidence_from_feature: Option<wgpu::Buffer>,
    reservoir: Option<wgpu::Buffer>,
    last_count: u32,
    last_chunks: u32,
    timestamps: Option<(wgpu::QuerySet, wgpu::Buffer, wgpu::Buffer)>,
}

/// The per-batch buffers of one update, once [`GpuVq::ensure_batch_buffers`] made them.
struct BatchBuffers<'a> {
    features: &'a wgpu::Buffer,
    codeword_from_feature: &'a wgpu::Buffer,
    confidence_from_feature: &'a wgpu::Buffer,
    reservoir: &'a wgpu::Buffer,
    partial_count: &'a wgpu::Buffer,
    partial_sum: &'a wgpu::Buffer,
}

/// The bind groups of one update's three kernels (`vq_update` has two entry points).
struct BatchBindGroups {
    assign: wgpu::BindGroup,
    accumulate: wgpu::BindGroup,
    update: (wgpu::BindGroup, wgpu::BindGroup),
}

fn ensure(gpu: &GpuContext, b: &mut Option<wgpu::Buffer>, label: &str, bytes: u64) {
    if b.as_ref().is_none_or(|b| b.size() < bytes) {
        *b = Some(storage(gpu, label, bytes.max(16)));
    }
}

impl GpuVq {
    /// A codebook starting at `initial` (L×D), its EMA state as if each codeword had been
    /// observed once (N = 1, M = E); the first update is usually a [`GpuVq::warm_start`].
    pub fn new(gpu: &GpuContext, cfg: VqConfig, initial: &[f32]) -> Result<GpuVq, GpuError> {
        let (l, d) = (cfg.codewords as usize, cfg.dim as usize);
        if l == 0 || d == 0 || initial.len() != l * d {
            return Err(GpuError::Input(format!(
                "codebook of {} values for L = {l}, D = {d}",
                initial.len()
            )));
        }
        if l > MAX_CODEWORDS {
            return Err(GpuError::Input(format!(
                "{l} codewords: at most {}",
                MAX_CODEWORDS
            )));
        }
        if initial.iter().any(|v| !v.is_finite()) {
            return Err(GpuError::Input("non-finite initial codebook".into()));
        }
        let codebook = storage(gpu, "vq codebook", (l * d * 4) as u64);
        gpu.queue
            .write_buffer(&codebook, 0, bytemuck::cast_slice(initial));
        let codebook_t = storage(gpu, "vq codebook_t", (l * d * 4) as u64);
        gpu.queue.write_buffer(
            &codebook_t,
            0,
            bytemuck::cast_slice(&transpose(initial, l, d)),
        );
        let ema_sum = storage(gpu, "vq ema_sum", (l * d * 4) as u64);
        gpu.queue
            .write_buffer(&ema_sum, 0, bytemuck::cast_slice(initial));
        let params = gpu.create_buffer(&wgpu::BufferDescriptor {
            label: Some("vq params"),
            size: std::mem::size_of::<VqParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let ema_count = storage(gpu, "vq ema_count", (l * 4) as u64);
        gpu.queue
            .write_buffer(&ema_count, 0, bytemuck::cast_slice(&vec![1.0f32; l]));
        Ok(GpuVq {
            gpu: gpu.clone(),
            cfg,
            assign: VqAssign::new(gpu),
            accumulate: VqAccumulate::new(gpu),
            update: VqUpdate::new(gpu),
            params,
            codebook,
            codebook_t,
            ema_count,
            ema_sum,
            partial_count: None,
            partial_sum: None,
            row_from_codeword: storage(gpu, "vq reservoir_row_from_codeword", (l * 4) as u64),
            features: None,
            codeword_from_feature: None,
            confidence_from_feature: None,
            reservoir: None,
            last_count: 0,
            last_chunks: 0,
            timestamps: gpu
                .has_timestamps()
                .then(|| crate::semantic::timestamp_set(gpu, "vq timestamps", 4)),
        })
    }

    /// Recompiles `vq_assign` with another staging than the adapter's own (tests run both).
    pub fn set_staging(&mut self, staging: crate::kernels::rasterize::Staging) {
        self.assign = VqAssign::with_staging(&self.gpu, staging);
    }

    /// Replaces the EMA state with the batch's statistics (λ = 0): the warm start from an
    /// initial buffer of features.
    pub fn warm_start(
        &mut self,
        features: &[f32],
        reservoir: &[f32],
        row_from_codeword: &[u32],
    ) -> Result<(), GpuError> {
        self.update_with(features, reservoir, row_from_codeword, 0.0)
    }

    /// One EMA update from a batch of features (`N×D`). `reservoir` (`R×D`, may be empty: no
    /// restarts) and `row_from_codeword` (L rows of it, or
    /// [`NO_RESTART`](crate::reference::vq_update::NO_RESTART): stay dead) say where dead codes
    /// restart.
    pub fn update(
        &mut self,
        features: &[f32],
        reservoir: &[f32],
        row_from_codeword: &[u32],
    ) -> Result<(), GpuError> {
        self.update_with(features, reservoir, row_from_codeword, self.cfg.decay)
    }

    fn update_with(
        &mut self,
        features: &[f32],
        reservoir: &[f32],
        row_from_codeword: &[u32],
        decay: f32,
    ) -> Result<(), GpuError> {
        let n = self.check_batch(features, reservoir, row_from_codeword)?;
        let rows = (reservoir.len() / self.cfg.dim as usize) as u32;
        let (_, chunks) = chunking(n);
        self.ensure_batch_buffers(features.len(), reservoir.len(), n, chunks);
        let batch = self.batch_buffers()?;
        if !features.is_empty() {
            self.gpu
                .queue
                .write_buffer(batch.features, 0, bytemuck::cast_slice(features));
        }
        if !reservoir.is_empty() {
            self.gpu
                .queue
                .write_buffer(batch.reservoir, 0, bytemuck::cast_slice(reservoir));
        }
        self.gpu.queue.write_buffer(
            &self.row_from_codeword,
            0,
            bytemuck::cast_slice(row_from_codeword),
        );
        let params = self.cfg.params(n, rows, decay);
        self.gpu
            .queue
            .write_buffer(&self.params, 0, bytemuck::bytes_of(&params));
        let bind_groups = self.bind_batch(&batch);
        let commands = self.encode_batch(&bind_groups, n, chunks);
        self.gpu.submit([commands]);
        self.last_count = n;
        self.last_chunks = chunks;
        Ok(())
    }

    /// The batch's feature count N, once its sizes are checked against D and L.
    fn check_batch(
        &self,
        features: &[f32],
        reservoir: &[f32],
        row_from_codeword: &[u32],
    ) -> Result<u32, GpuError> {
        let d = self.cfg.dim as usize;
        let l = self.cfg.codewords as usize;
        if !features.len().is_multiple_of(d) || !reservoir.len().is_multiple_of(d) {
            return Err(GpuError::Input(format!(
                "VQ batch of {} / reservoir of {} values is not a multiple of D = {d}",
                features.len(),
                reservoir.len()
            )));
        }
        if row_from_codeword.len() != l {
            return Err(GpuError::Input(format!(
                "{} reservoir rows for {l} codewords",
                row_from_codeword.len()
            )));
        }
        u32::try_from(features.len() / d).map_err(|_| GpuError::Input("VQ batch too large".into()))
    }

    /// Grows the per-batch buffers to `n` features (`feature_values` floats), `chunks`
    /// accumulation chunks and `reservoir_values` reservoir floats.
    fn ensure_batch_buffers(
        &mut self,
        feature_values: usize,
        reservoir_values: usize,
        n: u32,
        chunks: u32,
    ) {
        let gpu = &self.gpu;
        let l = self.cfg.codewords as u64;
        let d = self.cfg.dim as u64;
        ensure(
            gpu,
            &mut self.features,
            "vq features",
            (feature_values * 4) as u64,
        );
        ensure(
            gpu,
            &mut self.codeword_from_feature,
            "vq codeword_from_feature",
            n as u64 * 4,
        );
        ensure(
            gpu,
            &mut self.confidence_from_feature,
            "vq confidence_from_feature",
            n as u64 * 4,
        );
        ensure(
            gpu,
            &mut self.partial_count,
            "vq partial_count",
            u64::from(chunks) * l * 4,
        );
        ensure(
            gpu,
            &mut self.partial_sum,
            "vq partial_sum",
            u64::from(chunks) * (l * d) * 4,
        );
        ensure(
            gpu,
            &mut self.reservoir,
            "vq reservoir",
            (reservoir_values * 4) as u64,
        );
    }

    fn batch_buffers(&self) -> Result<BatchBuffers<'_>, GpuError> {
        let (Some(features), Some(cw), Some(conf), Some(reservoir), Some(pc), Some(ps)) = (
            &self.features,
            &self.codeword_from_feature,
            &self.confidence_from_feature,
            &self.reservoir,
            &self.partial_count,
            &self.partial_sum,
        ) else {
            return Err(GpuError::Input("VQ buffers missing".into()));
        };
        Ok(BatchBuffers {
            features,
            codeword_from_feature: cw,
            confidence_from_feature: conf,
            reservoir,
            partial_count: pc,
            partial_sum: ps,
        })
    }

    fn bind_batch(&self, batch: &BatchBuffers) -> BatchBindGroups {
        let gpu = &self.gpu;
        let ub = || self.params.as_entire_binding();
        let assign = self.assign.bind(
            gpu,
            VqAssignBindings {
                params: ub(),
                features: batch.features,
                codebook_t: &self.codebook_t,
                codeword_from_feature: batch.codeword_from_feature,
                confidence_from_feature: batch.confidence_from_feature,
            },
        );
        let accumulate = self.accumulate.bind(
            gpu,
            VqAccumulateBindings {
                params: ub(),
                features: batch.features,
                codeword_from_feature: batch.codeword_from_feature,
                partial_count: batch.partial_count,
                partial_sum: batch.partial_sum,
            },
        );
        let update = self.update.bind(
            gpu,
            VqUpdateBindings {
                params: ub(),
                partial_count: batch.partial_count,
                partial_sum: batch.partial_sum,
                reservoir: batch.reservoir,
                reservoir_row_from_codeword: &self.row_from_codeword,
                ema_count: &self.ema_count,
                ema_sum: &self.ema_sum,
                codebook: &self.codebook,
                codebook_t: &self.codebook_t,
            },
        );
        BatchBindGroups {
            assign,
            accumulate,
            update,
        }
    }

    /// Assign, accumulate, EMA update over `n` features in `chunks` chunks.
    fn encode_batch(
        &self,
        bind_groups: &BatchBindGroups,
        n: u32,
        chunks: u32,
    ) -> wgpu::CommandBuffer {
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        if let Some((qs, _, _)) = &self.timestamps {
            enc.write_timestamp(qs, 0);
        }
        // Three passes so that each kernel can be timed.
        if n > 0 {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.assign.dispatch(&mut pass, &bind_groups.assign, n);
        }
        if let Some((qs, _, _)) = &self.timestamps {
            enc.write_timestamp(qs, 1);
        }
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.accumulate
                .dispatch(&mut pass, &bind_groups.accumulate, chunks, self.cfg.dim);
        }
        if let Some((qs, _, _)) = &self.timestamps {
            enc.write_timestamp(qs, 2);
        }
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.update.dispatch(
                &mut pass,
                &bind_groups.update,
                self.cfg.codewords,
                self.cfg.dim,
            );
        }
        if let Some((qs, resolve, host)) = &self.timestamps {
            enc.write_timestamp(qs, 3);
            enc.resolve_query_set(qs, 0..4, resolve, 0);
            enc.copy_buffer_to_buffer(resolve, 0, host, 0, 32);
        }
        enc.finish()
    }

    /// The codebook (L×D), read back.
    pub fn read_codebook(&self) -> Result<Vec<f32>, GpuError> {
        let n = (self.cfg.codewords * self.cfg.dim) as usize;
        self.gpu.read::<f32>(&self.codebook, n)
    }

    /// The EMA cluster sizes N (L), read back.
    pub fn read_counts(&self) -> Result<Vec<f32>, GpuError> {
        self.gpu
            .read::<f32>(&self.ema_count, self.cfg.codewords as usize)
    }

    /// The EMA sums M (L×D), read back.
    pub fn read_sums(&self) -> Result<Vec<f32>, GpuError> {
        let n = (self.cfg.codewords * self.cfg.dim) as usize;
        self.gpu.read::<f32>(&self.ema_sum, n)
    }

    /// Assignments (`NONE` = masked) and confidences of the last batch, read back.
    pub fn read_assignments(&self) -> Result<(Vec<u32>, Vec<f32>), GpuError> {
        let n = self.last_count as usize;
        match (&self.codeword_from_feature, &self.confidence_from_feature) {
            (Some(a), Some(c)) if n > 0 => {
                Ok((self.gpu.read::<u32>(a, n)?, self.gpu.read::<f32>(c, n)?))
            }
            _ => Ok((Vec::new(), Vec::new())),
        }
    }

    /// The batch's per-codeword counts c and sums s of the last update: its partials, read
    /// back and added in chunk order in f32, as `vq_update` adds them.
    pub fn read_batch_stats(&self) -> Result<(Vec<f32>, Vec<f32>), GpuError> {
        let l = self.cfg.codewords as usize;
        let ld = l * self.cfg.dim as usize;
        let chunks = self.last_chunks as usize;
        let (mut c, mut s) = (vec![0.0f32; l], vec![0.0f32; ld]);
        if let (Some(pc), Some(ps)) = (&self.partial_count, &self.partial_sum)
            && chunks > 0
        {
            let pcs = self.gpu.read::<f32>(pc, chunks * l)?;
            let pss = self.gpu.read::<f32>(ps, chunks * ld)?;
            for k in 0..chunks {
                c.iter_mut().zip(&pcs[k * l..]).for_each(|(a, b)| *a += b);
                s.iter_mut().zip(&pss[k * ld..]).for_each(|(a, b)| *a += b);
            }
        }
        Ok((c, s))
    }

    /// GPU times of the last update's kernels in ms, `[assign, accumulate, EMA update]`,
    /// when the adapter has timestamp queries.
    pub fn last_gpu_ms(&self) -> Result<Option<[f64; 3]>, GpuError> {
        let Some((_, _, host)) = &self.timestamps else {
            return Ok(None);
        };
        let t = self.gpu.read::<u64>(host, 4)?;
        let ms = self.gpu.queue.get_timestamp_period() as f64 * 1e-6;
        let d = |a: usize| t[a + 1].wrapping_sub(t[a]) as f64 * ms;
        Ok(Some([d(0), d(1), d(2)]))
    }

    /// Restores an EMA state (checkpoints): counts N (L) and sums M (L×D); E is recomputed.
    pub fn set_state(&mut self, counts: &[f32], sums: &[f32]) -> Result<(), GpuError> {
        let (l, d) = (self.cfg.codewords as usize, self.cfg.dim as usize);
        if counts.len() != l || sums.len() != l * d {
            return Err(GpuError::Input("VQ state of the wrong size".into()));
        }
        let e: Vec<f32> = (0..l * d)
            .map(|i| sums[i] / (counts[i / d] + self.cfg.eps))
            .collect();
        self.gpu
            .queue
            .write_buffer(&self.ema_count, 0, bytemuck::cast_slice(counts));
        self.gpu
            .queue
            .write_buffer(&self.ema_sum, 0, bytemuck::cast_slice(sums));
        self.gpu
            .queue
            .write_buffer(&self.codebook, 0, bytemuck::cast_slice(&e));
        self.gpu.queue.write_buffer(
            &self.codebook_t,
            0,
            bytemuck::cast_slice(&transpose(&e, l, d)),
        );
        Ok(())
    }
}

/// `rows × cols` row-major → `cols × rows` row-major.
fn transpose(m: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut t = vec![0.0; m.len()];
    for r in 0..rows {
        for c in 0..cols {
            t[c * rows + r] = m[r * cols + c];
        }
    }
    t
}
