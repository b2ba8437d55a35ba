//! One semantic iteration recorded into one submission: forward, loss, backward to the
//! logits and Adam on them, with the buffers and bind groups each stage takes.

use super::field::SemanticField;
use super::inputs::{NO_TARGET, SemanticStep};
use crate::gpu::GpuError;
use crate::kernels::adam::{AdamConfig, ParamGroup};
use crate::kernels::layout::SemanticParams;
use crate::kernels::semantic_decode::DecodeBindings;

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

impl SemanticField {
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
}
