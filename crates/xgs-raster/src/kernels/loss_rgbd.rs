//! Host side of `shaders/loss_rgbd.wgsl`: the RGB-D L1 loss of a compact render, its gradient
//! into `v_rgbd_from_pixel` / `v_alpha_from_pixel` (overwritten, no clear needed) and its
//! per-workgroup partial sums, which [`ReduceSum`](super::reduce_sum::ReduceSum) adds into
//! the loss history. Deterministic: fixed-order sums, no float atomics.

use super::buffers::{check_len, pixel_count, storage, upload};
use super::pipeline::{bind, dispatch, pipeline, shader, shader_source};
use super::reduce_sum::{loss_once, partial_count};
use crate::gpu::{GpuContext, GpuError};
use crate::kernels::layout::LossParams;

/// Weights and masks of the RGB-D loss.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LossRgbdConfig {
    /// Weight of the colour L1.
    pub lambda_rgb: f64,
    /// Weight of the depth L1.
    pub lambda_depth: f64,
    /// Depth counts only where the render's alpha exceeds this (its depth is reliable).
    pub alpha_threshold: f64,
    /// Colour counts only where depth does (MonoGS's tracking loss).
    pub rgb_uses_depth_mask: bool,
}

impl Default for LossRgbdConfig {
    /// MonoGS's RGB-D tracking loss: 0.9 colour, 0.1 depth, pixels with alpha > 0.95.
    fn default() -> Self {
        LossRgbdConfig {
            lambda_rgb: 0.9,
            lambda_depth: 0.1,
            alpha_threshold: 0.95,
            rgb_uses_depth_mask: true,
        }
    }
}

/// `LossParams::flags` bit: read `weight_from_pixel`.
pub const USE_WEIGHT: u32 = 1;
/// `LossParams::flags` bit: colour uses the depth mask.
pub const RGB_USES_DEPTH_MASK: u32 = 2;

/// The pipelines of `shaders/loss_rgbd.wgsl`.
pub struct LossRgbd {
    pipeline: wgpu::ComputePipeline,
    /// Bound in place of `weight_from_pixel` when there is none (never read then).
    no_weight: wgpu::Buffer,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/loss_rgbd.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct LossRgbdBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub rgbd_from_pixel: &'a wgpu::Buffer,
    pub t_from_pixel: &'a wgpu::Buffer,
    pub target_rgbd_from_pixel: &'a wgpu::Buffer,
    /// `None`: weight 1 everywhere (the params' `USE_WEIGHT` flag must then be clear).
    pub weight_from_pixel: Option<&'a wgpu::Buffer>,
    pub v_rgbd_from_pixel: &'a wgpu::Buffer,
    pub v_alpha_from_pixel: &'a wgpu::Buffer,
    /// [`partial_count`]`(pixels)` f32s.
    pub loss_partial_from_workgroup: &'a wgpu::Buffer,
}

/// The uniforms of one dispatch over `pixels` pixels: the term scales fold in the weights and
/// the constant normalisation (`λ_rgb/(3P)`, `λ_depth/P`).
pub fn loss_params(cfg: &LossRgbdConfig, pixels: u32, use_weight: bool) -> LossParams {
    let p = f64::from(pixels.max(1));
    let mut flags = 0;
    if use_weight {
        flags |= USE_WEIGHT;
    }
    if cfg.rgb_uses_depth_mask {
        flags |= RGB_USES_DEPTH_MASK;
    }
    LossParams {
        pixels,
        channels: 0,
        feature_vec4s: 0,
        flags,
        scale_a: (cfg.lambda_rgb / (3.0 * p)) as f32,
        scale_b: (cfg.lambda_depth / p) as f32,
        alpha_threshold: cfg.alpha_threshold as f32,
        _pad: 0,
    }
}

impl LossRgbd {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "loss_rgbd", shader_source!("loss_rgbd"));
        LossRgbd {
            pipeline: pipeline(gpu, &module, "main"),
            no_weight: storage(gpu, "no weight_from_pixel", 16),
        }
    }

    /// A bind group of these buffers for the kernel.
    pub fn bind(&self, gpu: &GpuContext, b: LossRgbdBindings) -> wgpu::BindGroup {
        bind(
            gpu,
            &self.pipeline,
            &[
                b.params,
                b.rgbd_from_pixel.as_entire_binding(),
                b.t_from_pixel.as_entire_binding(),
                b.target_rgbd_from_pixel.as_entire_binding(),
                b.weight_from_pixel
                    .unwrap_or(&self.no_weight)
                    .as_entire_binding(),
                b.v_rgbd_from_pixel.as_entire_binding(),
                b.v_alpha_from_pixel.as_entire_binding(),
                b.loss_partial_from_workgroup.as_entire_binding(),
            ],
        )
    }

    /// One workgroup of [`WORKGROUP_SIZE`](super::WORKGROUP_SIZE) pixels per partial.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, pixels: u32) {
        dispatch(pass, &self.pipeline, bg, partial_count(pixels));
    }
}

/// What the one-shot functions read back.
#[derive(Clone, Debug, PartialEq)]
pub struct LossRgbdResult {
    /// From the loss history (the GPU's fixed-order sum).
    pub loss: f32,
    /// dL/d(r, g, b, depth) per pixel.
    pub v_rgbd: Vec<[f32; 4]>,
    /// dL/d(alpha) per pixel (0: the loss does not differentiate its mask).
    pub v_alpha: Vec<f32>,
}

/// Uploads a render and its targets, runs `loss_rgbd` and `reduce_sum` on the GPU and reads
/// the loss and gradients back. For tests and one-off use; the gradient buffers start as NaN
/// so a pixel the kernel failed to overwrite shows.
pub fn loss_rgbd(
    gpu: &GpuContext,
    rgbd: &[[f32; 4]],
    t: &[f32],
    target: &[[f32; 4]],
    weight: Option<&[f32]>,
    cfg: &LossRgbdConfig,
) -> Result<LossRgbdResult, GpuError> {
    let n = rgbd.len();
    check_len("loss_rgbd transmittance", t.len(), n)?;
    check_len("loss_rgbd target", target.len(), n)?;
    if let Some(w) = weight {
        check_len("loss_rgbd weight", w.len(), n)?;
    }
    let pixels = pixel_count(n)?;
    let kernel = LossRgbd::new(gpu);
    let bufs = [
        upload(gpu, "rgbd_from_pixel", rgbd),
        upload(gpu, "t_from_pixel", t),
        upload(gpu, "target_rgbd_from_pixel", target),
        upload(gpu, "v_rgbd_from_pixel", &vec![[f32::NAN; 4]; n]),
        upload(gpu, "v_alpha_from_pixel", &vec![f32::NAN; n]),
    ];
    let weight_buf = weight.map(|w| upload(gpu, "weight_from_pixel", w));
    let loss = loss_once(
        gpu,
        &loss_params(cfg, pixels, weight.is_some()),
        pixels,
        |params, partials| {
            kernel.bind(
                gpu,
                LossRgbdBindings {
                    params,
                    rgbd_from_pixel: &bufs[0],
                    t_from_pixel: &bufs[1],
                    target_rgbd_from_pixel: &bufs[2],
                    weight_from_pixel: weight_buf.as_ref(),
                    v_rgbd_from_pixel: &bufs[3],
                    v_alpha_from_pixel: &bufs[4],
                    loss_partial_from_workgroup: partials,
                },
            )
        },
        |pass, bg| kernel.dispatch(pass, bg, pixels),
    )?;
    Ok(LossRgbdResult {
        loss,
        v_rgbd: gpu.read::<[f32; 4]>(&bufs[3], n)?,
        v_alpha: gpu.read::<f32>(&bufs[4], n)?,
    })
}
