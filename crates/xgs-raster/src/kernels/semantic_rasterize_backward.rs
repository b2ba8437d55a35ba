//! Host side of `shaders/semantic_rasterize_backward.wgsl`: the frozen-view backward to the
//! per-Gaussian weights; one pipeline per weight width, float atomics or a CAS loop.

use super::rasterize_backward::{atomic_add_fn, atomic_f32};
use super::semantic_rasterize::{FrozenBindings, each, sample_groups};
use super::{Variants, dispatch_xy, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/semantic_rasterize_backward.wgsl`.
pub struct SemanticRasterizeBackward {
    float_atomics: bool,
    pipelines: Variants<u32>,
}

/// The shader text for `weight_vec4s` vec4s per Gaussian.
pub fn source(weight_vec4s: u32, float_atomics: bool) -> String {
    let load = format!(
        "{}\n    let any_nonzero = {};",
        each(weight_vec4s, |k| format!(
            "    let vw{k} = v_weights_from_sample[sample * WEIGHT_VEC4S + {k}u];"
        )),
        (0..weight_vec4s)
            .map(|k| format!("any(vw{k} != vec4<f32>(0.0))"))
            .collect::<Vec<_>>()
            .join(" || ")
    );
    shader_source!("semantic_rasterize_backward")
        .replace("{{ENABLE}}", "")
        .replace("{{ATOMIC}}", atomic_f32(float_atomics))
        .replace(
            "{{ADD_FN}}",
            &atomic_add_fn("add", "v_weights_from_gaussian", float_atomics),
        )
        .replace("{{LOAD}}", &load)
        .replace(
            "{{SCATTER}}",
            &each(weight_vec4s, |k| {
                format!("        add4(base + {}u, w * vw{k});", k * 4)
            }),
        )
        .replace("{{WEIGHT_VEC4S}}", &weight_vec4s.to_string())
}

impl SemanticRasterizeBackward {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        Self::with_float_atomics(gpu.has_f32_atomics())
    }

    /// A backward that uses float atomics or not (tests of the CAS path).
    pub fn with_float_atomics(float_atomics: bool) -> Self {
        SemanticRasterizeBackward {
            float_atomics,
            pipelines: Variants::new("semantic_rasterize_backward"),
        }
    }

    fn pipeline(&mut self, gpu: &GpuContext, weight_vec4s: u32) -> &wgpu::ComputePipeline {
        let fa = self.float_atomics;
        self.pipelines
            .get(gpu, weight_vec4s, || source(weight_vec4s, fa))
    }

    /// A bind group of these buffers for the kernel.
    pub fn bind(
        &mut self,
        gpu: &GpuContext,
        weight_vec4s: u32,
        f: FrozenBindings,
        v_weights_from_sample: &wgpu::Buffer,
        v_weights_from_gaussian: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        let p = self.pipeline(gpu, weight_vec4s).clone();
        f.bind(gpu, &p, v_weights_from_sample, v_weights_from_gaussian)
    }

    /// Records the kernel's dispatch into `pass`.
    pub fn dispatch(
        &mut self,
        gpu: &GpuContext,
        pass: &mut wgpu::ComputePass,
        weight_vec4s: u32,
        bg: &wgpu::BindGroup,
        out: (u32, u32),
    ) {
        dispatch_xy(
            pass,
            self.pipeline(gpu, weight_vec4s),
            bg,
            sample_groups(out),
        );
    }
}
