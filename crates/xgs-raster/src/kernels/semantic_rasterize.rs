//! Host side of `shaders/semantic_rasterize.wgsl`: blends per-Gaussian weights at grid
//! samples of a frozen view; one pipeline per weight width.

use super::{SAMPLE_TILE, Variants, bind, dispatch_xy, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/semantic_rasterize.wgsl`.
pub struct SemanticRasterize {
    pipelines: Variants<u32>,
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

impl FrozenBindings<'_> {
    /// A bind group of `pipeline` (semantic_rasterize or its backward: both bind the frozen view
    /// first, then what they read per Gaussian or sample and what they write).
    pub(crate) fn bind(
        self,
        gpu: &GpuContext,
        pipeline: &wgpu::ComputePipeline,
        input: &wgpu::Buffer,
        output: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        bind(
            gpu,
            pipeline,
            &[
                self.params,
                self.isect_range_from_tile.as_entire_binding(),
                self.gaussian_from_isect.as_entire_binding(),
                self.splats.as_entire_binding(),
                self.last_isect_from_pixel.as_entire_binding(),
                input.as_entire_binding(),
                output.as_entire_binding(),
            ],
        )
    }
}

/// Workgroups of a semantic kernel over an `out` = (width, height) sample grid: one thread per
/// sample, [`SAMPLE_TILE`]² per workgroup.
pub(crate) fn sample_groups(out: (u32, u32)) -> (u32, u32) {
    (
        out.0.div_ceil(SAMPLE_TILE).max(1),
        out.1.div_ceil(SAMPLE_TILE).max(1),
    )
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
            pipelines: Variants::new("semantic_rasterize"),
        }
    }

    fn pipeline(&mut self, gpu: &GpuContext, weight_vec4s: u32) -> &wgpu::ComputePipeline {
        self.pipelines
            .get(gpu, weight_vec4s, || source(weight_vec4s))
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
        f.bind(gpu, &p, weights, weights_from_sample)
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
        dispatch_xy(
            pass,
            self.pipeline(gpu, weight_vec4s),
            bg,
            sample_groups(out),
        );
    }
}

impl Default for SemanticRasterize {
    fn default() -> Self {
        Self::new()
    }
}
