//! Host side of `shaders/adam.wgsl`: Adam over parameter groups that live on the GPU.
//!
//! Layout: every group is a flat `array<f32>` (values, grads, m, v of the same length), so a
//! vec4-padded buffer (means, log-scales) is stepped as `4·N` floats; its padding lanes have
//! zero gradient and never move. The bias corrections `1 − β^t` are computed on the host in
//! f64 ([`bias_corrections`]). A frozen group is simply not dispatched: its values and moments
//! stay as they are, as in the reference.

use super::buffers::{check_len, storage, upload};
use super::layout::{AdamParams, WORKGROUP_SIZE};
use super::pipeline::{bind, dispatch, pipeline, shader, shader_source};
use crate::arena::UniformArena;
use crate::gpu::{GpuContext, GpuError};

/// Adam's constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamConfig {
    /// β1, the first moment's decay.
    pub beta1: f64,
    /// β2, the second moment's decay.
    pub beta2: f64,
    /// ε added to the root of the second moment.
    pub eps: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-15,
        }
    }
}

/// Bias corrections `(1 − β1ᵗ, 1 − β2ᵗ)` of step `t` (1-based; 0 reads as 1), in f64. The GPU
/// kernel takes them as uniforms, rounded to f32 once.
pub fn bias_corrections(t: u32, cfg: &AdamConfig) -> (f64, f64) {
    let t = t.max(1) as i32;
    (1.0 - cfg.beta1.powi(t), 1.0 - cfg.beta2.powi(t))
}

/// The pipelines of `shaders/adam.wgsl`.
pub struct Adam {
    pipeline: wgpu::ComputePipeline,
    /// One slot per group of a step; [`Adam::step`] re-fills it each call.
    arena: UniformArena,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/adam.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct AdamBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub values: &'a wgpu::Buffer,
    pub grads: &'a wgpu::Buffer,
    pub m: &'a wgpu::Buffer,
    pub v: &'a wgpu::Buffer,
}

/// Adam's moments for one GPU buffer of `len` parameters (zero at creation).
pub struct AdamState {
    /// Parameters covered.
    pub len: u32,
    /// First moments, `len` f32s.
    pub m: wgpu::Buffer,
    /// Second moments, `len` f32s.
    pub v: wgpu::Buffer,
}

impl AdamState {
    /// Zeroed moments for `len` parameters.
    pub fn new(gpu: &GpuContext, len: u32) -> Self {
        let bytes = u64::from(len) * 4;
        AdamState {
            len,
            m: storage(gpu, "adam m", bytes),
            v: storage(gpu, "adam v", bytes),
        }
    }

    /// Zeroes the moments (a restart; e.g. after densification changes the parameters).
    pub fn reset(&self, gpu: &GpuContext) {
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&self.m, 0, None);
        enc.clear_buffer(&self.v, 0, None);
        gpu.submit([enc.finish()]);
    }
}

/// One parameter group of a step: its buffers (the first `state.len` floats are stepped) and
/// learning rate. `frozen` groups are skipped.
pub struct ParamGroup<'a> {
    /// The parameters, stepped in place.
    pub values: &'a wgpu::Buffer,
    /// Their gradient.
    pub grads: &'a wgpu::Buffer,
    /// Their moments.
    pub state: &'a AdamState,
    /// Learning rate.
    pub lr: f32,
    /// Skip the group (values and moments stay).
    pub frozen: bool,
}

/// The uniforms of step `t` (1-based) over `count` values.
pub fn adam_params(lr: f32, t: u32, cfg: &AdamConfig, count: u32, zero_grads: bool) -> AdamParams {
    let (bc1, bc2) = bias_corrections(t, cfg);
    AdamParams {
        lr,
        beta1: cfg.beta1 as f32,
        beta2: cfg.beta2 as f32,
        eps: cfg.eps as f32,
        one_minus_beta1: (1.0 - cfg.beta1) as f32,
        one_minus_beta2: (1.0 - cfg.beta2) as f32,
        bias_correction1: bc1 as f32,
        bias_correction2: bc2 as f32,
        count,
        zero_grads: u32::from(zero_grads),
        _pad0: 0,
        _pad1: 0,
    }
}

/// Groups one [`Adam::step`] can hold (one uniform slot each).
pub const MAX_GROUPS: u64 = 64;

impl Adam {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "adam", shader_source!("adam"));
        Adam {
            pipeline: pipeline(gpu, &module, "main"),
            arena: UniformArena::new(gpu, MAX_GROUPS),
        }
    }

    /// A bind group of these buffers for the kernel.
    pub fn bind(&self, gpu: &GpuContext, b: AdamBindings) -> wgpu::BindGroup {
        bind(
            gpu,
            &self.pipeline,
            &[
                b.params,
                b.values.as_entire_binding(),
                b.grads.as_entire_binding(),
                b.m.as_entire_binding(),
                b.v.as_entire_binding(),
            ],
        )
    }

    /// Records the kernel's dispatch into `pass`.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, count: u32) {
        dispatch(pass, &self.pipeline, bg, count.div_ceil(WORKGROUP_SIZE));
    }

    /// Records step `t` of every unfrozen group into `enc` (one compute pass) and queues its
    /// uniforms. The uniforms live in this struct's own slots, so submit `enc` before the next
    /// call (one step per submission).
    pub fn step(
        &mut self,
        gpu: &GpuContext,
        enc: &mut wgpu::CommandEncoder,
        groups: &[ParamGroup],
        t: u32,
        cfg: &AdamConfig,
        zero_grads: bool,
    ) -> Result<(), GpuError> {
        let timed: Vec<(&ParamGroup, u32)> = groups.iter().map(|g| (g, t)).collect();
        self.step_each(gpu, enc, &timed, cfg, zero_grads)
    }

    /// As [`Adam::step`], each group at its own step count (parameters that joined the
    /// optimisation at different times, e.g. the map and a keyframe pose, in one pass: the
    /// uniform slots are re-filled per call, so two calls cannot share one submission).
    pub fn step_each(
        &mut self,
        gpu: &GpuContext,
        enc: &mut wgpu::CommandEncoder,
        groups: &[(&ParamGroup, u32)],
        cfg: &AdamConfig,
        zero_grads: bool,
    ) -> Result<(), GpuError> {
        let active: Vec<(&ParamGroup, u32)> =
            groups.iter().filter(|(g, _)| !g.frozen).copied().collect();
        if active.len() as u64 > MAX_GROUPS {
            return Err(GpuError::Input(format!(
                "{} Adam groups in one step, at most {MAX_GROUPS}",
                active.len()
            )));
        }
        for (g, _) in &active {
            let need = u64::from(g.state.len) * 4;
            if g.values.size() < need || g.grads.size() < need {
                return Err(GpuError::Input(format!(
                    "Adam group of {} values bound to buffers of {} / {} bytes",
                    g.state.len,
                    g.values.size(),
                    g.grads.size()
                )));
            }
        }
        self.arena.reset();
        let slots: Vec<_> = active
            .iter()
            .map(|(g, t)| {
                self.arena
                    .push(&adam_params(g.lr, *t, cfg, g.state.len, zero_grads))
            })
            .collect();
        let bgs: Vec<wgpu::BindGroup> = active
            .iter()
            .zip(&slots)
            .map(|((g, _), &slot)| {
                self.bind(
                    gpu,
                    AdamBindings {
                        params: self.arena.binding(slot),
                        values: g.values,
                        grads: g.grads,
                        m: &g.state.m,
                        v: &g.state.v,
                    },
                )
            })
            .collect();
        self.arena.upload(gpu);
        let mut pass = enc.begin_compute_pass(&Default::default());
        for ((g, _), bg) in active.iter().zip(&bgs) {
            self.dispatch(&mut pass, bg, g.state.len);
        }
        Ok(())
    }
}

/// A host copy of one group for [`adam_steps`].
#[derive(Clone, Debug, PartialEq)]
pub struct HostGroup {
    /// The parameters (the stepped ones on return).
    pub values: Vec<f32>,
    /// First moments.
    pub m: Vec<f32>,
    /// Second moments.
    pub v: Vec<f32>,
    /// Learning rate.
    pub lr: f32,
    /// Skip the group.
    pub frozen: bool,
}

/// Uploads the groups, runs Adam steps `t0, t0+1, …` on the GPU with `grads[k][i]` the
/// gradient of group `i` at the `k`-th step (zeroing the grads after each step, then writing
/// the next), and reads values and moments back. For tests and one-off use.
pub fn adam_steps(
    gpu: &GpuContext,
    groups: &mut [HostGroup],
    grads: &[Vec<Vec<f32>>],
    t0: u32,
    cfg: &AdamConfig,
) -> Result<(), GpuError> {
    let mut adam = Adam::new(gpu);
    let mut bufs = Vec::new();
    for g in groups.iter() {
        let n = g.values.len();
        check_len("Adam m", g.m.len(), n)?;
        check_len("Adam v", g.v.len(), n)?;
        let len = u32::try_from(n).map_err(|_| GpuError::Input("Adam group too large".into()))?;
        let state = AdamState::new(gpu, len);
        gpu.queue
            .write_buffer(&state.m, 0, bytemuck::cast_slice(&g.m));
        gpu.queue
            .write_buffer(&state.v, 0, bytemuck::cast_slice(&g.v));
        bufs.push((
            upload(gpu, "adam values", &g.values),
            storage(gpu, "adam grads", n as u64 * 4),
            state,
        ));
    }
    for (k, step_grads) in grads.iter().enumerate() {
        check_len("Adam gradient groups", step_grads.len(), groups.len())?;
        for ((_, gb, _), (g, host)) in bufs.iter().zip(step_grads.iter().zip(groups.iter())) {
            check_len("Adam grads", g.len(), host.values.len())?;
            if !g.is_empty() {
                gpu.queue.write_buffer(gb, 0, bytemuck::cast_slice(g));
            }
        }
        let params: Vec<ParamGroup> = bufs
            .iter()
            .zip(groups.iter())
            .map(|((vb, gb, st), h)| ParamGroup {
                values: vb,
                grads: gb,
                state: st,
                lr: h.lr,
                frozen: h.frozen,
            })
            .collect();
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        adam.step(gpu, &mut enc, &params, t0 + k as u32, cfg, true)?;
        gpu.submit([enc.finish()]);
    }
    for ((vb, _, st), h) in bufs.iter().zip(groups.iter_mut()) {
        let n = h.values.len();
        h.values = gpu.read::<f32>(vb, n)?;
        h.m = gpu.read::<f32>(&st.m, n)?;
        h.v = gpu.read::<f32>(&st.v, n)?;
    }
    Ok(())
}
