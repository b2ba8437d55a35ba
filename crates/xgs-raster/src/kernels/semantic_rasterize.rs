//! Host side of `shaders/semantic_rasterize.wgsl`: blends per-Gaussian weights at grid
//! samples of a frozen view; one pipeline per weight width.

use std::collections::HashMap;

use super::{SAMPLE_TILE, bind, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/semantic_rasterize.wgsl`.
pub struct SemanticRasterize {
    pipelines: HashMap<u32, wgpu::ComputePipeline>,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/semantic_rasterize.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct FrozenBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub isect_range_from_tile: &'a wgpu::Buffer,
    pub gaussian_from_isect: &'a wgpu::Buffer,
    pub splats: &'a wgpu::Buffer,
    pub last_isect_from_pixel: &'a wgpu::Buffer,
}

/// `each(n, f)`: `f(0) … f(n−1)` joined by newlines (named-register code generation).
pub(crate) fn each(n: u32, f: impl Fn(u32) -> String) -> String {
    (0..n).map(f).collect::<Vec<_>>().join("\n")
}

/// The shader text for `weight_vec4s` vec4s of weights per Gaussian.
pub fn source(weight_vec4s: u32) -> String {
    shader_source!("semantic_rasterize")
        .replace(
            "{{DECL}}",
            &each(weight_vec4s, |k| {
                format!("    var acc{k} = vec4<f32>(0.0);")
            }),
        )
        .replace(
            "{{ACCUM}}",
            &each(weight_vec4s, |k| {
                format!("            acc{k} += w * weights[base + {k}u];")
            }),
        )
        .replace(
            "{{STORE}}",
            &each(weight_vec4s, |k| {
                format!("    weights_from_sample[sample * WEIGHT_VEC4S + {k}u] = acc{k};")
            }),
        )
        .replace("{{WEIGHT_VEC4S}}", &weight_vec4s.to_string())
}

impl SemanticRasterize {
    /// No pipelines yet: each width is compiled on first use.
    pub fn new() -> Self {
        SemanticRasterize {
            pipelines: HashMap::new(),
        }
    }

    fn pipeline(&mut self, gpu: &GpuContext, weight_vec4s: u32) -> &wgpu::ComputePipeline {
        self.pipelines.entry(weight_vec4s).or_insert_with(|| {
            let module = shader(gpu, "semantic_rasterize", &source(weight_vec4s));
            pipeline(gpu, &module, "main")
        })
    }

    /// A bind group of these buffers for the kernel.
    pub fn bind(
        &mut self,
        gpu: &GpuContext,
        weight_vec4s: u32,
        f: FrozenBindings,
        weights: &wgpu::Buffer,
        weights_from_sample: &wgpu::Buffer,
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
                weights.as_entire_binding(),
                weights_from_sample.as_entire_binding(),
            ],
        )
    }

    /// One thread per sample, 8×8 per workgroup.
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

impl Default for SemanticRasterize {
    fn default() -> Self {
        Self::new()
    }
}
