//! Host side of `shaders/loss_features.wgsl`: masked `(1 − cosine)` + L1 feature loss of a
//! compact render, its gradient into `v_features_from_pixel` (overwritten, padding lanes 0) and
//! its per-workgroup partial sums for [`ReduceSum`](super::reduce_sum::ReduceSum).
//! Deterministic: fixed-order sums, no float atomics.

use super::buffers::{check_len, pixel_count, upload};
use super::pipeline::{bind, dispatch, pipeline, shader, shader_source};
use super::reduce_sum::{loss_once, partial_count};
use crate::gpu::{GpuContext, GpuError};
use crate::kernels::layout::LossParams;

/// Weights of the feature loss's two terms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeatureLossWeights {
    /// Weight of `1 − cos`.
    pub cosine: f64,
    /// Weight of the per-channel L1.
    pub l1: f64,
}

/// The pipelines of `shaders/loss_features.wgsl`.
pub struct LossFeatures {
    pipeline: wgpu::ComputePipeline,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/loss_features.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct LossFeaturesBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    /// `P·⌈C/4⌉` vec4s each.
    pub features_from_pixel: &'a wgpu::Buffer,
    pub target_features_from_pixel: &'a wgpu::Buffer,
    /// `P` f32s: 1 valid, 0 masked (a weight in between).
    pub feature_valid_from_pixel: &'a wgpu::Buffer,
    pub v_features_from_pixel: &'a wgpu::Buffer,
    /// [`partial_count`]`(pixels)` f32s.
    pub loss_partial_from_workgroup: &'a wgpu::Buffer,
}

/// The uniforms of one dispatch: scales `λ_cos/P` and `λ_l1/(C·P)`.
pub fn loss_params(weights: FeatureLossWeights, pixels: u32, channels: u32) -> LossParams {
    let p = f64::from(pixels.max(1));
    LossParams {
        pixels,
        channels,
        feature_vec4s: channels.div_ceil(4),
        flags: 0,
        scale_a: (weights.cosine / p) as f32,
        scale_b: (weights.l1 / (f64::from(channels.max(1)) * p)) as f32,
        alpha_threshold: 0.0,
        _pad: 0,
    }
}

impl LossFeatures {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "loss_features", shader_source!("loss_features"));
        LossFeatures {
            pipeline: pipeline(gpu, &module, "main"),
        }
    }

    /// A bind group of these buffers for the kernel.
    pub fn bind(&self, gpu: &GpuContext, b: LossFeaturesBindings) -> wgpu::BindGroup {
        bind(
            gpu,
            &self.pipeline,
            &[
                b.params,
                b.features_from_pixel.as_entire_binding(),
                b.target_features_from_pixel.as_entire_binding(),
                b.feature_valid_from_pixel.as_entire_binding(),
                b.v_features_from_pixel.as_entire_binding(),
                b.loss_partial_from_workgroup.as_entire_binding(),
            ],
        )
    }

    /// One workgroup of [`WORKGROUP_SIZE`](super::WORKGROUP_SIZE) pixels per partial.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, pixels: u32) {
        dispatch(pass, &self.pipeline, bg, partial_count(pixels));
    }
}

/// What [`loss_features`] reads back.
#[derive(Clone, Debug, PartialEq)]
pub struct LossFeaturesResult {
    /// From the loss history (the GPU's fixed-order sum).
    pub loss: f32,
    /// Padded as on the GPU: `P·⌈C/4⌉·4` values, pixel-major.
    pub v_features: Vec<f32>,
}

/// `P·C` values → `P·⌈C/4⌉·4`, padding lanes `pad`.
fn pad(values: &[f32], channels: usize, pad: f32) -> Vec<f32> {
    let fv = channels.div_ceil(4) * 4;
    values
        .chunks_exact(channels.max(1))
        .flat_map(|px| (0..fv).map(move |c| px.get(c).copied().unwrap_or(pad)))
        .collect()
}

/// Uploads rendered and target features (`P·C`, pixel-major) and the validity, runs
/// `loss_features` and `reduce_sum` on the GPU and reads the loss and gradient back. For tests
/// and one-off use. Padding lanes are uploaded as garbage (5, 7) and the gradient
/// buffer as NaN, so a kernel that read padding or skipped a value would show.
pub fn loss_features(
    gpu: &GpuContext,
    features: &[f32],
    target: &[f32],
    valid: &[f32],
    channels: u32,
    weights: FeatureLossWeights,
) -> Result<LossFeaturesResult, GpuError> {
    let n = valid.len();
    let c = channels as usize;
    if c == 0 {
        return Err(GpuError::Input("loss_features: 0 channels".into()));
    }
    check_len("loss_features render", features.len(), n * c)?;
    check_len("loss_features target", target.len(), n * c)?;
    let pixels = pixel_count(n)?;
    let kernel = LossFeatures::new(gpu);
    let padded = n * c.div_ceil(4) * 4;
    let bufs = [
        upload(gpu, "features_from_pixel", &pad(features, c, 5.0)),
        upload(gpu, "target_features_from_pixel", &pad(target, c, 7.0)),
        upload(gpu, "feature_valid_from_pixel", valid),
        upload(gpu, "v_features_from_pixel", &vec![f32::NAN; padded]),
    ];
    let loss = loss_once(
        gpu,
        &loss_params(weights, pixels, channels),
        pixels,
        |params, partials| {
            kernel.bind(
                gpu,
                LossFeaturesBindings {
                    params,
                    features_from_pixel: &bufs[0],
                    target_features_from_pixel: &bufs[1],
                    feature_valid_from_pixel: &bufs[2],
                    v_features_from_pixel: &bufs[3],
                    loss_partial_from_workgroup: partials,
                },
            )
        },
        |pass, bg| kernel.dispatch(pass, bg, pixels),
    )?;
    Ok(LossFeaturesResult {
        loss,
        v_features: gpu.read::<f32>(&bufs[3], padded)?,
    })
}
