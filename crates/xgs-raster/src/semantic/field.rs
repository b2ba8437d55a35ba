//! The per-Gaussian codebook logits on the GPU, with their Adam state and the semantic kernels
//! that learn them; what is not the iteration itself: setup, reads and renders.

use super::inputs::{SampleGrid, SemanticLoss};
use super::view::FrozenView;
use crate::gpu::{GpuContext, GpuError};
use crate::kernels::adam::{Adam, AdamState};
use crate::kernels::buffers::storage;
use crate::kernels::layout::{MAX_CODEWORDS, SemanticParams};
use crate::kernels::semantic_decode::{DecodeBindings, SemanticDecode};
use crate::kernels::semantic_rasterize::SemanticRasterize;
use crate::kernels::semantic_rasterize_backward::SemanticRasterizeBackward;
use crate::kernels::semantic_softmax::SemanticSoftmax;

/// `count` timestamp queries with their resolve buffer and a readable copy of it (kernels
/// timed from inside one encoder; the caller checks `GpuContext::has_timestamps`).
pub(crate) fn timestamp_set(
    gpu: &GpuContext,
    label: &str,
    count: u32,
) -> (wgpu::QuerySet, wgpu::Buffer, wgpu::Buffer) {
    let qs = gpu.device.create_query_set(&wgpu::QuerySetDescriptor {
        label: Some(label),
        ty: wgpu::QueryType::Timestamp,
        count,
    });
    let bytes = u64::from(count) * 8;
    let resolve = gpu.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes,
        usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    (qs, resolve, storage(gpu, label, bytes))
}

/// Per-Gaussian codebook logits on the GPU with their Adam state and the semantic kernels.
pub struct SemanticField {
    pub(super) gpu: GpuContext,
    /// Number of Gaussians.
    pub len: u32,
    /// L, logits per Gaussian.
    pub codewords: u32,
    pub(super) weight_vec4s: u32,
    /// `len × codewords` logits, zero-padded to whole vec4s per Gaussian.
    pub logits: wgpu::Buffer,
    pub(super) weights: wgpu::Buffer,
    pub(super) v_weights: wgpu::Buffer,
    pub(super) v_logits: wgpu::Buffer,
    pub(super) adam_state: AdamState,
    pub(super) adam: Adam,
    pub(super) adam_t: u32,
    pub(super) softmax: SemanticSoftmax,
    pub(super) raster: SemanticRasterize,
    pub(super) raster_backward: SemanticRasterizeBackward,
    pub(super) decode: SemanticDecode,
    pub(super) params: wgpu::Buffer,
    pub(super) per_sample: Option<(u64, [wgpu::Buffer; 4])>,
    features_from_sample: Option<wgpu::Buffer>,
    pub(super) tiled_loss: Option<bool>,
    pub(super) timestamps: Option<(wgpu::QuerySet, wgpu::Buffer, wgpu::Buffer)>,
    pub(super) last_samples: u32,
}

impl SemanticField {
    /// `len` Gaussians with neutral (zero) logits over `codewords` codewords.
    pub fn new(gpu: &GpuContext, len: u32, codewords: u32) -> Result<SemanticField, GpuError> {
        if codewords == 0 || codewords as usize > MAX_CODEWORDS {
            return Err(GpuError::Input(format!(
                "{codewords} codewords: need 1..={MAX_CODEWORDS}"
            )));
        }
        let wv4 = codewords.div_ceil(4);
        let floats = u64::from(len.max(1)) * u64::from(wv4) * 4;
        let timestamps = gpu
            .has_timestamps()
            .then(|| timestamp_set(gpu, "semantic", 4));
        Ok(SemanticField {
            gpu: gpu.clone(),
            len,
            codewords,
            weight_vec4s: wv4,
            logits: storage(gpu, "semantic logits", floats * 4),
            weights: storage(gpu, "semantic weights", floats * 4),
            v_weights: storage(gpu, "semantic v_weights", floats * 4),
            v_logits: storage(gpu, "semantic v_logits", floats * 4),
            adam_state: AdamState::new(gpu, (floats as u32).max(1)),
            adam: Adam::new(gpu),
            adam_t: 0,
            softmax: SemanticSoftmax::new(gpu),
            raster: SemanticRasterize::new(),
            raster_backward: SemanticRasterizeBackward::new(gpu),
            decode: SemanticDecode::new(),
            params: gpu.create_buffer(&wgpu::BufferDescriptor {
                label: Some("semantic params"),
                size: std::mem::size_of::<SemanticParams>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            per_sample: None,
            features_from_sample: None,
            tiled_loss: None,
            timestamps,
            last_samples: 0,
        })
    }

    /// Forces the loss to the tiled three passes (`true`) or the one-thread-per-sample `loss`
    /// (`false`) instead of choosing by buffer size (tests run both).
    pub fn set_tiled_loss(&mut self, tiled: bool) {
        self.tiled_loss = Some(tiled);
    }

    /// Uses `staging` in the decode instead of the adapter's own (tests run both).
    pub fn set_decode_staging(&mut self, staging: crate::kernels::rasterize::Staging) {
        self.decode = SemanticDecode::with_staging(staging);
    }

    /// Uses a compare-exchange loop instead of float atomics in the backward (tests).
    pub fn force_cas_atomics(&mut self) {
        self.raster_backward = SemanticRasterizeBackward::with_float_atomics(false);
    }

    /// Replaces the logits (`len × codewords`, row-major) and restarts Adam.
    pub fn set_logits(&mut self, logits: &[f32]) -> Result<(), GpuError> {
        let (n, l) = (self.len as usize, self.codewords as usize);
        if logits.len() != n * l {
            return Err(GpuError::Input(format!(
                "{} logits for {n} Gaussians × {l} codewords",
                logits.len()
            )));
        }
        if logits.iter().any(|v| !v.is_finite()) {
            return Err(GpuError::Input("non-finite logits".into()));
        }
        let stride = self.weight_vec4s as usize * 4;
        let mut padded = vec![0.0f32; n * stride];
        for i in 0..n {
            padded[i * stride..i * stride + l].copy_from_slice(&logits[i * l..(i + 1) * l]);
        }
        if !padded.is_empty() {
            self.gpu
                .queue
                .write_buffer(&self.logits, 0, bytemuck::cast_slice(&padded));
        }
        self.adam_state.reset(&self.gpu);
        self.adam_t = 0;
        Ok(())
    }

    /// The logits, read back (`len × codewords`).
    pub fn read_logits(&self) -> Result<Vec<f32>, GpuError> {
        self.read_rows(&self.logits)
    }

    /// The last backward's dL/dz (`len × codewords`), read back.
    pub fn read_logit_grads(&self) -> Result<Vec<f32>, GpuError> {
        self.read_rows(&self.v_logits)
    }

    fn read_rows(&self, b: &wgpu::Buffer) -> Result<Vec<f32>, GpuError> {
        let (n, l) = (self.len as usize, self.codewords as usize);
        let stride = self.weight_vec4s as usize * 4;
        let padded = self.gpu.read::<f32>(b, n * stride)?;
        Ok((0..n)
            .flat_map(|i| padded[i * stride..i * stride + l].to_vec())
            .collect())
    }

    pub(super) fn params(
        &self,
        view: &FrozenView,
        grid: SampleGrid,
        dim: u32,
        loss: SemanticLoss,
        valid: u32,
    ) -> Result<SemanticParams, GpuError> {
        if view.num_gaussians != self.len {
            return Err(GpuError::Input(format!(
                "frozen view of {} Gaussians, field of {}",
                view.num_gaussians, self.len
            )));
        }
        if grid.stride == 0 || grid.offset[0] >= grid.stride || grid.offset[1] >= grid.stride {
            return Err(GpuError::Input(format!(
                "grid stride {} offset {:?}",
                grid.stride, grid.offset
            )));
        }
        let (ow, oh) = grid.size(view.width, view.height);
        let p = valid.max(1) as f32;
        Ok(SemanticParams {
            num_gaussians: self.len,
            codewords: self.codewords,
            weight_vec4s: self.weight_vec4s,
            dim,
            width: view.width,
            height: view.height,
            tiles_x: view.tiles_x,
            tile_size: view.tile_size,
            stride: grid.stride,
            offset_x: grid.offset[1],
            offset_y: grid.offset[0],
            out_width: ow,
            out_height: oh,
            scale_cos: loss.lambda_cos / p,
            scale_l1: loss.lambda_l1 / (dim.max(1) as f32 * p),
            _pad0: 0,
        })
    }

    /// The decoded features per sample (renders; dL/dF in the tiled loss), at least `bytes`.
    pub(super) fn features_buffer(&mut self, bytes: u64) -> wgpu::Buffer {
        if self
            .features_from_sample
            .as_ref()
            .is_none_or(|b| b.size() < bytes)
        {
            self.features_from_sample = Some(storage(&self.gpu, "features_from_sample", bytes));
        }
        self.features_from_sample.clone().expect("allocated above")
    }

    /// Per-sample buffers: weights, dL/dw, target rows, loss.
    pub(super) fn per_sample(&mut self, samples: u64) -> &[wgpu::Buffer; 4] {
        let wv = u64::from(self.weight_vec4s) * 16;
        if self
            .per_sample
            .as_ref()
            .is_none_or(|(cap, _)| *cap < samples)
        {
            let g = &self.gpu;
            self.per_sample = Some((
                samples,
                [
                    storage(g, "weights_from_sample", samples * wv),
                    storage(g, "v_weights_from_sample", samples * wv),
                    storage(g, "target_row_from_sample", samples * 4),
                    storage(g, "loss_from_sample", samples * 4),
                ],
            ));
        }
        &self.per_sample.as_ref().expect("allocated above").1
    }

    pub(super) fn stamp(&self, enc: &mut wgpu::CommandEncoder, i: u32) {
        if let Some((qs, _, _)) = &self.timestamps {
            enc.write_timestamp(qs, i);
        }
    }

    /// The last iteration's loss (sum over samples, f64 on the host).
    pub fn read_loss(&self) -> Result<f64, GpuError> {
        match &self.per_sample {
            Some((_, [_, _, _, loss])) if self.last_samples > 0 => Ok(self
                .gpu
                .read::<f32>(loss, self.last_samples as usize)?
                .iter()
                .map(|&v| v as f64)
                .sum()),
            _ => Ok(0.0),
        }
    }

    /// GPU times of the last iteration in ms: (forward + loss, logit backward, Adam), when
    /// the adapter has timestamp queries.
    pub fn last_gpu_times(&self) -> Result<Option<(f64, f64, f64)>, GpuError> {
        let Some((_, _, host)) = &self.timestamps else {
            return Ok(None);
        };
        let t = self.gpu.read::<u64>(host, 4)?;
        let ms = self.gpu.queue.get_timestamp_period() as f64 * 1e-6;
        let d = |a: usize, b: usize| t[b].wrapping_sub(t[a]) as f64 * ms;
        Ok(Some((d(0, 1), d(1, 2), d(2, 3))))
    }

    /// Renders the blended weights at `grid` (`P × codewords`, compact row-major) and, with a
    /// codebook of dimension `dim`, the decoded features (`P × dim`).
    pub fn render(
        &mut self,
        view: &FrozenView,
        grid: SampleGrid,
        codebook: Option<(&wgpu::Buffer, u32)>,
    ) -> Result<(Vec<f32>, Vec<f32>), GpuError> {
        let (wfs, feats, p, dim) = self.encode_render(view, grid, codebook)?;
        let gpu = &self.gpu;
        let stride = self.weight_vec4s as usize * 4;
        let l = self.codewords as usize;
        let padded = gpu.read::<f32>(&wfs, p * stride)?;
        let weights = (0..p)
            .flat_map(|i| padded[i * stride..i * stride + l].to_vec())
            .collect();
        let features = match codebook {
            Some(_) => gpu.read::<f32>(&feats, p * dim as usize)?,
            None => Vec::new(),
        };
        Ok((weights, features))
    }

    /// The decoded features (`P × dim`) alone, as [`SemanticField::render`] renders them: the
    /// blended weights stay on the GPU (`P × codewords` floats a caller of features never reads).
    pub fn render_features(
        &mut self,
        view: &FrozenView,
        grid: SampleGrid,
        codebook: (&wgpu::Buffer, u32),
    ) -> Result<Vec<f32>, GpuError> {
        let (_, feats, p, dim) = self.encode_render(view, grid, Some(codebook))?;
        self.gpu.read::<f32>(&feats, p * dim as usize)
    }

    /// Submits a render: the per-sample weights buffer, the features buffer, the sample count
    /// and the feature dimension (1 without a codebook).
    fn encode_render(
        &mut self,
        view: &FrozenView,
        grid: SampleGrid,
        codebook: Option<(&wgpu::Buffer, u32)>,
    ) -> Result<(wgpu::Buffer, wgpu::Buffer, usize, u32), GpuError> {
        let dim = codebook.map_or(1, |c| c.1);
        let params = self.params(
            view,
            grid,
            dim,
            SemanticLoss {
                lambda_cos: 0.0,
                lambda_l1: 0.0,
            },
            1,
        )?;
        let samples = params.out_width * params.out_height;
        let gpu = self.gpu.clone();
        gpu.queue
            .write_buffer(&self.params, 0, bytemuck::bytes_of(&params));
        let [wfs, _, _, _] = self.per_sample(samples as u64).clone();
        let wv4 = self.weight_vec4s;
        let feat_bytes = u64::from(samples) * u64::from(dim) * 4;
        let feats = self.features_buffer(feat_bytes);
        let ub = || self.params.as_entire_binding();
        let soft_fwd = self
            .softmax
            .bind_forward(&gpu, ub(), &self.logits, &self.weights);
        let raster_bg = self
            .raster
            .bind(&gpu, wv4, view.bindings(ub()), &self.weights, &wfs);
        let decode_bg = codebook.map(|(cb, _)| {
            self.decode.bind_decode(
                &gpu,
                wv4,
                DecodeBindings {
                    params: self.params.as_entire_binding(),
                    codebook: cb,
                    weights_from_sample: &wfs,
                },
                &feats,
            )
        });
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        self.stamp(&mut enc, 0);
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.softmax
                .dispatch_forward(&mut pass, &soft_fwd, self.len);
            self.raster.dispatch(
                &gpu,
                &mut pass,
                wv4,
                &raster_bg,
                (params.out_width, params.out_height),
            );
            if let Some(bg) = &decode_bg {
                self.decode
                    .dispatch_decode(&gpu, &mut pass, wv4, bg, samples, dim);
            }
        }
        self.stamp(&mut enc, 1);
        self.stamp(&mut enc, 2);
        self.stamp(&mut enc, 3);
        if let Some((qs, resolve, host)) = &self.timestamps {
            enc.resolve_query_set(qs, 0..4, resolve, 0);
            enc.copy_buffer_to_buffer(resolve, 0, host, 0, 32);
        }
        gpu.submit([enc.finish()]);
        Ok((wfs, feats, samples as usize, dim))
    }
}
