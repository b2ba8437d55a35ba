//! Host side of `shaders/semantic_decode.wgsl`: `decode` (F = Eᵀw per sample) and `loss`
//! (masked cos + L1 against target rows, dL/dw per sample); one pipeline pair per weight width.

use std::collections::HashMap;

use super::semantic_rasterize::each;
use super::{ROW_WORKGROUP_SIZE, bind_numbered, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/semantic_decode.wgsl`.
pub struct SemanticDecode {
    pipelines: HashMap<u32, (wgpu::ComputePipeline, wgpu::ComputePipeline)>,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/semantic_decode.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct DecodeBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub codebook: &'a wgpu::Buffer,
    pub weights_from_sample: &'a wgpu::Buffer,
}

/// The shader text for `weight_vec4s` vec4s per sample.
pub fn source(weight_vec4s: u32) -> String {
    shader_source!("semantic_decode")
        .replace(
            "{{LOAD_W}}",
            &each(weight_vec4s, |k| {
                format!("    let w{k} = weights_from_sample[p * WEIGHT_VEC4S + {k}u];")
            }),
        )
        .replace(
            "{{DOT_F}}",
            &each(weight_vec4s, |k| {
                format!("        f += dot(w{k}, codeword4({k}u, d));")
            }),
        )
        .replace(
            "{{DECL_V}}",
            &each(weight_vec4s, |k| format!("    var v{k} = vec4<f32>(0.0);")),
        )
        .replace(
            "{{ACC_V}}",
            &each(weight_vec4s, |k| {
                format!("        v{k} += g * codeword4({k}u, d);")
            }),
        )
        .replace(
            "{{STORE_V}}",
            &each(weight_vec4s, |k| {
                format!("    v_weights_from_sample[p * WEIGHT_VEC4S + {k}u] = v{k};")
            }),
        )
        .replace("{{WEIGHT_VEC4S}}", &weight_vec4s.to_string())
}

impl SemanticDecode {
    /// No pipelines yet: each width is compiled on first use.
    pub fn new() -> Self {
        SemanticDecode {
            pipelines: HashMap::new(),
        }
    }

    fn pipelines(
        &mut self,
        gpu: &GpuContext,
        weight_vec4s: u32,
    ) -> &(wgpu::ComputePipeline, wgpu::ComputePipeline) {
        self.pipelines.entry(weight_vec4s).or_insert_with(|| {
            let module = shader(gpu, "semantic_decode", &source(weight_vec4s));
            (
                pipeline(gpu, &module, "decode"),
                pipeline(gpu, &module, "loss"),
            )
        })
    }

    /// A bind group of the `decode` entry point: F = Eᵀw per sample into `features_from_sample`.
    pub fn bind_decode(
        &mut self,
        gpu: &GpuContext,
        weight_vec4s: u32,
        b: DecodeBindings,
        features_from_sample: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        let p = self.pipelines(gpu, weight_vec4s).0.clone();
        bind_numbered(
            gpu,
            &p,
            &[
                (0, b.params),
                (1, b.codebook.as_entire_binding()),
                (2, b.weights_from_sample.as_entire_binding()),
                (5, features_from_sample.as_entire_binding()),
            ],
        )
    }

    /// A bind group of the `loss` entry point.
    #[allow(clippy::too_many_arguments)]
    pub fn bind_loss(
        &mut self,
        gpu: &GpuContext,
        weight_vec4s: u32,
        b: DecodeBindings,
        target_table: &wgpu::Buffer,
        target_row_from_sample: &wgpu::Buffer,
        v_weights_from_sample: &wgpu::Buffer,
        loss_from_sample: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        let p = self.pipelines(gpu, weight_vec4s).1.clone();
        bind_numbered(
            gpu,
            &p,
            &[
                (0, b.params),
                (1, b.codebook.as_entire_binding()),
                (2, b.weights_from_sample.as_entire_binding()),
                (3, target_table.as_entire_binding()),
                (4, target_row_from_sample.as_entire_binding()),
                (6, v_weights_from_sample.as_entire_binding()),
                (7, loss_from_sample.as_entire_binding()),
            ],
        )
    }

    /// Records `decode` over `samples` samples.
    pub fn dispatch_decode(
        &mut self,
        gpu: &GpuContext,
        pass: &mut wgpu::ComputePass,
        weight_vec4s: u32,
        bg: &wgpu::BindGroup,
        samples: u32,
    ) {
        let p = &self.pipelines(gpu, weight_vec4s).0;
        dispatch(pass, p, bg, samples.div_ceil(ROW_WORKGROUP_SIZE));
    }

    /// Records `loss` over `samples` samples.
    pub fn dispatch_loss(
        &mut self,
        gpu: &GpuContext,
        pass: &mut wgpu::ComputePass,
        weight_vec4s: u32,
        bg: &wgpu::BindGroup,
        samples: u32,
    ) {
        let p = &self.pipelines(gpu, weight_vec4s).1;
        dispatch(pass, p, bg, samples.div_ceil(ROW_WORKGROUP_SIZE));
    }
}

impl Default for SemanticDecode {
    fn default() -> Self {
        Self::new()
    }
}
