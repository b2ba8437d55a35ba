//! Host side of `shaders/semantic_rasterize_backward.wgsl`: the frozen-view backward to the
//! per-Gaussian weights; one pipeline per weight width, float atomics or a CAS loop.

use std::collections::HashMap;

use super::semantic_rasterize::{FrozenBindings, each};
use super::{SAMPLE_TILE, bind, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/semantic_rasterize_backward.wgsl`.
pub struct SemanticRasterizeBackward {
    float_atomics: bool,
    pipelines: HashMap<u32, wgpu::ComputePipeline>,
}

/// The shader text for `weight_vec4s` vec4s per Gaussian.
pub fn source(weight_vec4s: u32, float_atomics: bool) -> String {
    let (atomic, add) = if float_atomics {
        (
            "atomic<f32>",
            "fn add(i: u32, v: f32) { atomicAdd(&v_weights_from_gaussian[i], v); }".to_string(),
        )
    } else {
        (
            "atomic<u32>",
            "fn add(i: u32, v: f32) {\n    var old = atomicLoad(&v_weights_from_gaussian[i]);\n    loop {\n        \
             let r = atomicCompareExchangeWeak(&v_weights_from_gaussian[i], old, bitcast<u32>(bitcast<f32>(old) + v));\n        \
             if (r.exchanged) { break; }\n        old = r.old_value;\n    }\n}"
                .to_string(),
        )
    };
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
        .replace("{{ATOMIC}}", atomic)
        .replace("{{ADD_FN}}", &add)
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
            pipelines: HashMap::new(),
        }
    }

    fn pipeline(&mut self, gpu: &GpuContext, weight_vec4s: u32) -> &wgpu::ComputePipeline {
        let fa = self.float_atomics;
        self.pipelines.entry(weight_vec4s).or_insert_with(|| {
            let module = shader(
                gpu,
                "semantic_rasterize_backward",
                &source(weight_vec4s, fa),
            );
            pipeline(gpu, &module, "main")
        })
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
        bind(
            gpu,
            &p,
            &[
                f.params,
                f.isect_range_from_tile.as_entire_binding(),
                f.gaussian_from_isect.as_entire_binding(),
                f.splats.as_entire_binding(),
                f.last_isect_from_pixel.as_entire_binding(),
                v_weights_from_sample.as_entire_binding(),
                v_weights_from_gaussian.as_entire_binding(),
            ],
        )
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
        pass.set_pipeline(self.pipeline(gpu, weight_vec4s));
        pass.set_bind_group(0, bg, &[]);
        pass.dispatch_workgroups(
            out.0.div_ceil(SAMPLE_TILE).max(1),
            out.1.div_ceil(SAMPLE_TILE).max(1),
            1,
        );
    }
}
