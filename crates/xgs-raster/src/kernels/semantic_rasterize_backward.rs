//! Host side of `shaders/semantic_rasterize_backward.wgsl`: the frozen-view backward to the
//! per-Gaussian weights; one pipeline per weight width, float atomics or a CAS loop. Bound and
//! dispatched as the forward is ([`SampleKernel`]).

use super::pipeline::shader_source;
use super::rasterize_backward::{atomic_add_fn, atomic_f32};
use super::semantic_rasterize::{SampleKernel, SampleShader, each, frozen_view};
use crate::gpu::GpuContext;

/// The shader of [`SemanticRasterizeBackward`]: `shaders/semantic_rasterize_backward.wgsl`,
/// adding with float atomics or not.
pub struct Scatter {
    float_atomics: bool,
}

impl SampleShader for Scatter {
    const NAME: &'static str = "semantic_rasterize_backward";
    fn source(&self, weight_vec4s: u32) -> String {
        source(weight_vec4s, self.float_atomics)
    }
}

/// The pipelines of `shaders/semantic_rasterize_backward.wgsl`.
pub type SemanticRasterizeBackward = SampleKernel<Scatter>;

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
    let scatter = format!(
        "        let base = g * WEIGHT_VEC4S * 4u;\n{}",
        each(weight_vec4s, |k| {
            format!("        add4(base + {}u, w * vw{k});", k * 4)
        })
    );
    frozen_view(shader_source!("semantic_rasterize_backward"), &scatter)
        .replace("{{ENABLE}}", "")
        .replace("{{ATOMIC}}", atomic_f32(float_atomics))
        .replace(
            "{{ADD_FN}}",
            &atomic_add_fn("add", "v_weights_from_gaussian", float_atomics),
        )
        .replace("{{LOAD}}", &load)
        .replace("{{WEIGHT_VEC4S}}", &weight_vec4s.to_string())
}

impl SemanticRasterizeBackward {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        Self::with_float_atomics(gpu.has_f32_atomics())
    }

    /// A backward that uses float atomics or not (tests of the CAS path).
    pub fn with_float_atomics(float_atomics: bool) -> Self {
        Self::with_shader(Scatter { float_atomics })
    }
}
