//! The semantic phase's GPU side: per-Gaussian codebook logits learnt on a stride-s grid over
//! views whose geometry is frozen.
//!
//! A [`FrozenView`] is captured once per view from one ordinary full-resolution render (no
//! feature channels): its splats, tile lists and per-pixel last contributors. Every semantic
//! iteration then runs `semantic_softmax` (w = softmax(z) per Gaussian) → `semantic_rasterize`
//! (blend w at the grid samples only) → `semantic_decode` `decode` → `loss_reduce` →
//! `loss_backward` (F = Eᵀw as a tiled matrix product, masked cos + L1 against the target rows,
//! dL/dF in place, dL/dw = E·dL/dF tiled again; the one-thread-per-sample `loss` where the
//! grid's P×D features would not fit one buffer) → `semantic_rasterize_backward` (dL/dw_i, no
//! geometry gradients) → `semantic_softmax::backward` (dL/dz) → Adam on the logits. Projection, sorting
//! and binning are not repeated, so a step's work is proportional to the samples, 1/s² of the
//! image. Targets are a table of D-dimensional rows on the GPU (a region table, or a dense
//! map's cells) and one row index per sample, built on the host (`NO_TARGET` = masked).

pub use crate::kernels::layout::MAX_CODEWORDS;

use crate::gpu::{GpuContext, GpuError};
use crate::kernels::adam::{Adam, AdamConfig, AdamState, ParamGroup};
use crate::kernels::buffers::storage;
use crate::kernels::gaussians::GpuGaussians;
use crate::kernels::layout::{SemanticParams, Splat};
use crate::kernels::semantic_decode::{DecodeBindings, SemanticDecode};
use crate::kernels::semantic_rasterize::{FrozenBindings, SemanticRasterize};
use crate::kernels::semantic_rasterize_backward::SemanticRasterizeBackward;
use crate::kernels::semantic_softmax::SemanticSoftmax;
use crate::renderer::Renderer;
use crate::scene::{Camera, RenderOptions};

/// A sample grid: stride and offset `(o_y, o_x)`; the compact size is rigid,
/// `⌈H/s⌉ × ⌈W/s⌉`, with samples past the image edge masked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SampleGrid {
    /// Samples are every `stride`-th pixel.
    pub stride: u32,
    /// Pixel `(row, column)` of sample (0, 0), each `< stride`.
    pub offset: [u32; 2],
}

impl SampleGrid {
    /// Compact grid size `(columns, rows)` over a `width × height` image.
    pub fn size(&self, width: u32, height: u32) -> (u32, u32) {
        let s = self.stride.max(1);
        (width.div_ceil(s), height.div_ceil(s))
    }

    /// The full-resolution pixel `(u, v)` of compact sample `(m, n)`, `None` outside.
    pub fn pixel(&self, m: u32, n: u32, width: u32, height: u32) -> Option<(u32, u32)> {
        let u = self.offset[0] + m * self.stride;
        let v = self.offset[1] + n * self.stride;
        (u < height && v < width).then_some((u, v))
    }
}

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

/// Target row of a masked sample (background, outside the image).
pub const NO_TARGET: u32 = u32::MAX;

/// A storage buffer holding `data` (a codebook for [`SemanticStep::codebook`], tests).
pub fn upload_f32(gpu: &GpuContext, label: &str, data: &[f32]) -> wgpu::Buffer {
    let b = storage(gpu, label, (data.len() * 4) as u64);
    if !data.is_empty() {
        gpu.queue.write_buffer(&b, 0, bytemuck::cast_slice(data));
    }
    b
}

/// One view's frozen geometry, captured from a full-resolution render.
pub struct FrozenView {
    /// Image width of the captured render.
    pub width: u32,
    /// Its height.
    pub height: u32,
    /// Tiles per row of its tile grid.
    pub tiles_x: u32,
    /// Tile side in pixels.
    pub tile_size: u32,
    /// Gaussians the view was captured with (the field must have as many).
    pub num_gaussians: u32,
    /// Length of its tile-sorted Gaussian list.
    pub intersections: u32,
    pub(crate) splats: wgpu::Buffer,
    pub(crate) isect_range_from_tile: wgpu::Buffer,
    pub(crate) gaussian_from_isect: wgpu::Buffer,
    pub(crate) last_isect_from_pixel: wgpu::Buffer,
}

impl FrozenView {
    /// Renders `g` from `cam` at full resolution with `renderer` (not GPU-driven: the list
    /// must be exactly sized) and keeps copies of what the semantic kernels read.
    pub fn capture(
        renderer: &mut Renderer,
        g: &GpuGaussians,
        cam: &Camera,
    ) -> Result<FrozenView, GpuError> {
        if renderer.gpu_driven_capacity().is_some() {
            return Err(GpuError::Input(
                "a frozen view needs an exactly sized render (not GPU-driven)".into(),
            ));
        }
        renderer.render_gpu(g, cam, &RenderOptions::default())?;
        let gpu = renderer.gpu.clone();
        let parts = renderer.frozen_parts();
        let p = parts.params;
        let sizes = [
            u64::from(g.len) * std::mem::size_of::<Splat>() as u64,
            u64::from(p.tiles_x * p.tiles_y) * 8,
            u64::from(parts.stats.intersections) * 4,
            u64::from(p.width * p.height) * 4,
        ];
        let srcs = [
            parts.splats,
            parts.isect_range_from_tile,
            parts.gaussian_from_isect,
            parts.last_isect_from_pixel,
        ];
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        let copies: Vec<wgpu::Buffer> = srcs
            .iter()
            .zip(sizes)
            .map(|(src, size)| {
                let dst = storage(&gpu, "frozen view", size);
                if size > 0 {
                    enc.copy_buffer_to_buffer(src, 0, &dst, 0, size);
                }
                dst
            })
            .collect();
        gpu.submit([enc.finish()]);
        let [splats, ranges, list, last]: [wgpu::Buffer; 4] = copies
            .try_into()
            .map_err(|_| GpuError::Input("frozen view copies".into()))?;
        Ok(FrozenView {
            width: p.width,
            height: p.height,
            tiles_x: p.tiles_x,
            tile_size: p.tile_size,
            num_gaussians: g.len,
            intersections: parts.stats.intersections,
            splats,
            isect_range_from_tile: ranges,
            gaussian_from_isect: list,
            last_isect_from_pixel: last,
        })
    }

    /// GPU memory the view holds, in bytes.
    pub fn bytes(&self) -> u64 {
        self.splats.size()
            + self.isect_range_from_tile.size()
            + self.gaussian_from_isect.size()
            + self.last_isect_from_pixel.size()
    }

    fn bindings<'a>(&'a self, params: wgpu::BindingResource<'a>) -> FrozenBindings<'a> {
        FrozenBindings {
            params,
            isect_range_from_tile: &self.isect_range_from_tile,
            gaussian_from_isect: &self.gaussian_from_isect,
            splats: &self.splats,
            last_isect_from_pixel: &self.last_isect_from_pixel,
        }
    }
}

/// A table of D-dimensional target rows on the GPU (a region-feature table, or a dense map's
/// cells in row-major cell order).
pub struct TargetTable {
    /// Number of rows.
    pub rows: u32,
    /// D, the length of a row.
    pub dim: u32,
    buffer: wgpu::Buffer,
}

impl TargetTable {
    /// Uploads `table` (row-major, `dim` per row); a length that is no multiple of `dim`, or
    /// `dim = 0`, is an `Err`.
    pub fn upload(gpu: &GpuContext, table: &[f32], dim: u32) -> Result<TargetTable, GpuError> {
        if dim == 0 || !table.len().is_multiple_of(dim as usize) {
            return Err(GpuError::Input(format!(
                "target table of {} values, D = {dim}",
                table.len()
            )));
        }
        let buffer = storage(gpu, "semantic target table", (table.len() * 4) as u64);
        if !table.is_empty() {
            gpu.queue
                .write_buffer(&buffer, 0, bytemuck::cast_slice(table));
        }
        Ok(TargetTable {
            rows: (table.len() / dim as usize) as u32,
            dim,
            buffer,
        })
    }
}

/// Loss weights: `λ_cos·Σ(1 − cos)/V + λ_l1·Σ|F − t|/(D·V)` over the V valid samples (the
/// target rows that are not [`NO_TARGET`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SemanticLoss {
    /// Weight of the cosine term.
    pub lambda_cos: f32,
    /// Weight of the L1 term.
    pub lambda_l1: f32,
}

/// One semantic iteration's inputs.
pub struct SemanticStep<'a> {
    /// The view's frozen geometry.
    pub view: &'a FrozenView,
    /// `L×D` codebook (e.g. `vq::GpuVq::codebook`).
    pub codebook: &'a wgpu::Buffer,
    /// The target rows.
    pub table: &'a TargetTable,
    /// One row of `table` per compact sample (row-major), [`NO_TARGET`] = masked.
    pub rows: &'a [u32],
    /// Where the samples are.
    pub grid: SampleGrid,
    /// The loss weights.
    pub loss: SemanticLoss,
    /// Adam's learning rate for the logits.
    pub lr: f32,
}

/// How far [`SemanticField::encode`] goes.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Stage {
    Gradients,
    Step,
}

/// The per-sample buffers of one step (see [`SemanticField::per_sample`]) and, for the tiled
/// loss, the decoded features.
struct StepBuffers {
    weights: wgpu::Buffer,
    v_weights: wgpu::Buffer,
    rows: wgpu::Buffer,
    loss: wgpu::Buffer,
    features: Option<wgpu::Buffer>,
}

/// The bind groups of one step, in dispatch order.
struct StepBindGroups {
    softmax_forward: wgpu::BindGroup,
    raster: wgpu::BindGroup,
    loss: LossBindGroups,
    raster_backward: wgpu::BindGroup,
    softmax_backward: wgpu::BindGroup,
}

/// The loss's: one pass (`loss`), or `decode` then the tiled `loss_reduce` and
/// `loss_backward`.
enum LossBindGroups {
    OnePass(wgpu::BindGroup),
    Tiled {
        decode: wgpu::BindGroup,
        reduce_and_backward: (wgpu::BindGroup, wgpu::BindGroup),
    },
}

/// Per-Gaussian codebook logits on the GPU with their Adam state and the semantic kernels.
pub struct SemanticField {
    gpu: GpuContext,
    /// Number of Gaussians.
    pub len: u32,
    /// L, logits per Gaussian.
    pub codewords: u32,
    weight_vec4s: u32,
    /// `len × codewords` logits, zero-padded to whole vec4s per Gaussian.
    pub logits: wgpu::Buffer,
    weights: wgpu::Buffer,
    v_weights: wgpu::Buffer,
    v_logits: wgpu::Buffer,
    adam_state: AdamState,
    adam: Adam,
    adam_t: u32,
    softmax: SemanticSoftmax,
    raster: SemanticRasterize,
    raster_backward: SemanticRasterizeBackward,
    decode: SemanticDecode,
    params: wgpu::Buffer,
    per_sample: Option<(u64, [wgpu::Buffer; 4])>,
    features_from_sample: Option<wgpu::Buffer>,
    tiled_loss: Option<bool>,
    timestamps: Option<(wgpu::QuerySet, wgpu::Buffer, wgpu::Buffer)>,
    last_samples: u32,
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

    fn params(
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
    fn features_buffer(&mut self, bytes: u64) -> wgpu::Buffer {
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
    fn per_sample(&mut self, samples: u64) -> &[wgpu::Buffer; 4] {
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

    fn stamp(&self, enc: &mut wgpu::CommandEncoder, i: u32) {
        if let Some((qs, _, _)) = &self.timestamps {
            enc.write_timestamp(qs, i);
        }
    }

    /// Records and submits one iteration: forward, loss, backward to the logits and (with
    /// `Stage::Step`) Adam on them. Nothing is read back.
    fn encode(&mut self, s: &SemanticStep, stage: Stage) -> Result<(), GpuError> {
        let params = self.check_step(s)?;
        let samples = params.out_width * params.out_height;
        self.gpu
            .queue
            .write_buffer(&self.params, 0, bytemuck::bytes_of(&params));
        let buffers = self.step_buffers(s, samples);
        let bind_groups = self.bind_step(s, &buffers);
        let out = (params.out_width, params.out_height);
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        self.stamp(&mut enc, 0);
        self.encode_forward_and_loss(&mut enc, &bind_groups, out, samples, s.table.dim);
        self.stamp(&mut enc, 1);
        self.encode_backward(&mut enc, &bind_groups, out);
        self.stamp(&mut enc, 2);
        if stage == Stage::Step {
            self.encode_adam(&mut enc, s.lr)?;
        }
        self.stamp(&mut enc, 3);
        if let Some((qs, resolve, host)) = &self.timestamps {
            enc.resolve_query_set(qs, 0..4, resolve, 0);
            enc.copy_buffer_to_buffer(resolve, 0, host, 0, 32);
        }
        self.gpu.submit([enc.finish()]);
        self.last_samples = samples;
        Ok(())
    }

    /// The step's uniforms, once its target rows and codebook are checked against the grid,
    /// the table and L×D.
    fn check_step(&self, s: &SemanticStep) -> Result<SemanticParams, GpuError> {
        let dim = s.table.dim;
        let valid = s.rows.iter().filter(|&&r| r != NO_TARGET).count() as u32;
        let params = self.params(s.view, s.grid, dim, s.loss, valid)?;
        let samples = params.out_width * params.out_height;
        if s.rows.len() != samples as usize {
            return Err(GpuError::Input(format!(
                "{} target rows for a {}×{} grid",
                s.rows.len(),
                params.out_width,
                params.out_height
            )));
        }
        if let Some(&bad) = s
            .rows
            .iter()
            .find(|&&r| r != NO_TARGET && r >= s.table.rows)
        {
            return Err(GpuError::Input(format!(
                "target row {bad} of a table of {} rows",
                s.table.rows
            )));
        }
        if s.codebook.size() < u64::from(self.codewords * dim) * 4 {
            return Err(GpuError::Input("codebook smaller than L×D".into()));
        }
        Ok(params)
    }

    /// The per-sample buffers for `samples` samples, with the step's target rows uploaded.
    fn step_buffers(&mut self, s: &SemanticStep, samples: u32) -> StepBuffers {
        let [weights, v_weights, rows, loss] = self.per_sample(samples as u64).clone();
        self.gpu
            .queue
            .write_buffer(&rows, 0, bytemuck::cast_slice(s.rows));
        // The tiled three-pass loss where the grid's decoded features fit one buffer.
        let feat_bytes = u64::from(samples) * u64::from(s.table.dim) * 4;
        let tiled = self.tiled_loss.unwrap_or(true)
            && feat_bytes <= self.gpu.limits.max_storage_buffer_binding_size.min(1 << 30);
        let features = if tiled {
            Some(self.features_buffer(feat_bytes))
        } else {
            None
        };
        StepBuffers {
            weights,
            v_weights,
            rows,
            loss,
            features,
        }
    }

    fn bind_step(&mut self, s: &SemanticStep, b: &StepBuffers) -> StepBindGroups {
        let wv4 = self.weight_vec4s;
        let softmax_forward = self.softmax.bind_forward(
            &self.gpu,
            self.params.as_entire_binding(),
            &self.logits,
            &self.weights,
        );
        let raster = self.raster.bind(
            &self.gpu,
            wv4,
            s.view.bindings(self.params.as_entire_binding()),
            &self.weights,
            &b.weights,
        );
        let loss = self.bind_loss(s, b);
        let raster_backward = self.raster_backward.bind(
            &self.gpu,
            wv4,
            s.view.bindings(self.params.as_entire_binding()),
            &b.v_weights,
            &self.v_weights,
        );
        let softmax_backward = self.softmax.bind_backward(
            &self.gpu,
            self.params.as_entire_binding(),
            &self.weights,
            &self.v_weights,
            &self.v_logits,
        );
        StepBindGroups {
            softmax_forward,
            raster,
            loss,
            raster_backward,
            softmax_backward,
        }
    }

    fn bind_loss(&mut self, s: &SemanticStep, b: &StepBuffers) -> LossBindGroups {
        let gpu = &self.gpu;
        let wv4 = self.weight_vec4s;
        let bindings = || DecodeBindings {
            params: self.params.as_entire_binding(),
            codebook: s.codebook,
            weights_from_sample: &b.weights,
        };
        match &b.features {
            Some(f) => {
                let decode = self.decode.bind_decode(gpu, wv4, bindings(), f);
                let reduce_and_backward = self.decode.bind_tiled_loss(
                    gpu,
                    wv4,
                    bindings(),
                    &s.table.buffer,
                    &b.rows,
                    f,
                    &b.v_weights,
                    &b.loss,
                );
                LossBindGroups::Tiled {
                    decode,
                    reduce_and_backward,
                }
            }
            None => LossBindGroups::OnePass(self.decode.bind_loss(
                gpu,
                wv4,
                bindings(),
                &s.table.buffer,
                &b.rows,
                &b.v_weights,
                &b.loss,
            )),
        }
    }

    /// Softmax, rasterize and the loss over the `out` grid of `samples` samples: one pass.
    fn encode_forward_and_loss(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        bind_groups: &StepBindGroups,
        out: (u32, u32),
        samples: u32,
        dim: u32,
    ) {
        let gpu = &self.gpu;
        let wv4 = self.weight_vec4s;
        let mut pass = enc.begin_compute_pass(&Default::default());
        self.softmax
            .dispatch_forward(&mut pass, &bind_groups.softmax_forward, self.len);
        self.raster
            .dispatch(gpu, &mut pass, wv4, &bind_groups.raster, out);
        match &bind_groups.loss {
            LossBindGroups::OnePass(bg) => {
                self.decode.dispatch_loss(gpu, &mut pass, wv4, bg, samples)
            }
            LossBindGroups::Tiled {
                decode,
                reduce_and_backward,
            } => {
                self.decode
                    .dispatch_decode(gpu, &mut pass, wv4, decode, samples, dim);
                self.decode
                    .dispatch_tiled_loss(gpu, &mut pass, wv4, reduce_and_backward, samples);
            }
        }
    }

    /// dL/dw through the rasterizer, then dL/dz through the softmax: one pass.
    fn encode_backward(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        bind_groups: &StepBindGroups,
        out: (u32, u32),
    ) {
        enc.clear_buffer(&self.v_weights, 0, None);
        let mut pass = enc.begin_compute_pass(&Default::default());
        self.raster_backward.dispatch(
            &self.gpu,
            &mut pass,
            self.weight_vec4s,
            &bind_groups.raster_backward,
            out,
        );
        self.softmax
            .dispatch_backward(&mut pass, &bind_groups.softmax_backward, self.len);
    }

    fn encode_adam(&mut self, enc: &mut wgpu::CommandEncoder, lr: f32) -> Result<(), GpuError> {
        self.adam_t += 1;
        let group = ParamGroup {
            values: &self.logits,
            grads: &self.v_logits,
            state: &self.adam_state,
            lr,
            frozen: false,
        };
        self.adam.step(
            &self.gpu,
            enc,
            &[group],
            self.adam_t,
            &AdamConfig::default(),
            false,
        )
    }

    /// One semantic iteration (forward, loss, logit backward, Adam); nothing is read back.
    pub fn step(&mut self, s: &SemanticStep) -> Result<(), GpuError> {
        self.encode(s, Stage::Step)
    }

    /// Forward, loss and backward without Adam; returns the loss, dL/dw per sample
    /// (`P × codewords`) and dL/dz (`len × codewords`). For tests.
    pub fn gradients(&mut self, s: &SemanticStep) -> Result<(f64, Vec<f32>, Vec<f32>), GpuError> {
        self.encode(s, Stage::Gradients)?;
        let loss = self.read_loss()?;
        let (_, [_, vwfs, _, _]) = self.per_sample.as_ref().expect("encoded");
        let p = self.last_samples as usize;
        let stride = self.weight_vec4s as usize * 4;
        let l = self.codewords as usize;
        let padded = self.gpu.read::<f32>(vwfs, p * stride)?;
        let v_w = (0..p)
            .flat_map(|i| padded[i * stride..i * stride + l].to_vec())
            .collect();
        Ok((loss, v_w, self.read_logit_grads()?))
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
        let p = samples as usize;
        let stride = wv4 as usize * 4;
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
}
