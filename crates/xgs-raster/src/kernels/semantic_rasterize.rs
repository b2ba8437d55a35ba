//! Host side of `shaders/semantic_rasterize.wgsl`: blends per-Gaussian weights at grid
//! samples of a frozen view; one pipeline per weight width. [`SampleKernel`], the host of a
//! kernel over a frozen view's samples, and the parts both kernels splice in
//! (`shaders/include/`: the thread's sample, the splat walk) serve its backward too.

use super::layout::SAMPLE_TILE;
use super::pipeline::{Variants, bind, dispatch_xy, shader_source};
use super::rasterize::splat_alpha;
use crate::gpu::GpuContext;

/// The host of a kernel over the samples of a frozen view (`semantic_rasterize` or its
/// backward, which `S` names): one pipeline per weight width, each compiled on first use,
/// bound as the [`FrozenBindings`] then what the kernel reads and writes, dispatched one
/// thread per sample.
pub struct SampleKernel<S> {
    shader: S,
    pipelines: Variants<u32>,
}

/// The WGSL a [`SampleKernel`] compiles.
pub trait SampleShader {
    /// The kernel's name (its shader module's label).
    const NAME: &'static str;
    /// The shader text for `weight_vec4s` vec4s of weights per Gaussian.
    fn source(&self, weight_vec4s: u32) -> String;
}

/// The shader of [`SemanticRasterize`]: `shaders/semantic_rasterize.wgsl`.
pub struct Blend;

impl SampleShader for Blend {
    const NAME: &'static str = "semantic_rasterize";
    fn source(&self, weight_vec4s: u32) -> String {
        source(weight_vec4s)
    }
}

/// The pipelines of `shaders/semantic_rasterize.wgsl`.
pub type SemanticRasterize = SampleKernel<Blend>;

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

/// `source` with each `(slot, line)`'s slot replaced by `line` once per weight vec4
/// `k` = 0 … `weight_vec4s`−1, its `{k}` written as `k` (one named register per vec4).
pub(crate) fn per_vec4(source: String, weight_vec4s: u32, slots: &[(&str, &str)]) -> String {
    slots.iter().fold(source, |src, (slot, line)| {
        src.replace(
            slot,
            &each(weight_vec4s, |k| line.replace("{k}", &k.to_string())),
        )
    })
}

/// `kernel` (semantic_rasterize or its backward) with the parts both splice in: the thread's
/// sample (`shaders/include/semantic_sample.wgsl`) at `{{SAMPLE}}`, and the splat walk
/// (`shaders/include/semantic_walk.wgsl`) at `{{WALK}}`, with the splat rule and `body` (the
/// kernel's use of `g`'s blend weight `w`) in it.
pub(crate) fn frozen_view(kernel: &str, body: &str) -> String {
    let rule = splat_alpha(
        "s.conic.xyz",
        "s.xy_depth_opacity.xy",
        "s.xy_depth_opacity.w",
    );
    let walk = shader_source!("include/semantic_walk")
        .trim_end()
        .replace("{{SPLAT_ALPHA}}", &rule);
    kernel
        .replace(
            "{{SAMPLE}}",
            shader_source!("include/semantic_sample").trim_end(),
        )
        .replace("{{WALK}}", &walk.replace("{{BODY}}", body))
}

/// The shader text for `weight_vec4s` vec4s of weights per Gaussian.
pub fn source(weight_vec4s: u32) -> String {
    let accum = format!(
        "        let base = g * WEIGHT_VEC4S;\n{}",
        each(weight_vec4s, |k| {
            format!("        acc{k} += w * weights[base + {k}u];")
        })
    );
    per_vec4(
        frozen_view(shader_source!("semantic_rasterize"), &accum),
        weight_vec4s,
        &[
            ("{{DECL}}", "    var acc{k} = vec4<f32>(0.0);"),
            (
                "{{STORE}}",
                "    weights_from_sample[sample * WEIGHT_VEC4S + {k}u] = acc{k};",
            ),
        ],
    )
    .replace("{{WEIGHT_VEC4S}}", &weight_vec4s.to_string())
}

impl<S: SampleShader> SampleKernel<S> {
    /// No pipelines yet: each width is compiled on first use.
    pub(crate) fn with_shader(shader: S) -> Self {
        SampleKernel {
            shader,
            pipelines: Variants::new(S::NAME),
        }
    }

    fn pipeline(&mut self, gpu: &GpuContext, weight_vec4s: u32) -> &wgpu::ComputePipeline {
        let shader = &self.shader;
        self.pipelines
            .get(gpu, weight_vec4s, || shader.source(weight_vec4s))
    }

    /// A bind group of the kernel: the frozen view `f`, then `input` (per Gaussian forward:
    /// `weights`; per sample backward: `v_weights_from_sample`) and `output`
    /// (`weights_from_sample`; `v_weights_from_gaussian`).
    pub fn bind(
        &mut self,
        gpu: &GpuContext,
        weight_vec4s: u32,
        f: FrozenBindings,
        input: &wgpu::Buffer,
        output: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        let p = self.pipeline(gpu, weight_vec4s).clone();
        f.bind(gpu, &p, input, output)
    }

    /// One thread per sample of the `out` = (width, height) grid, [`SAMPLE_TILE`]² per
    /// workgroup.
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

impl SemanticRasterize {
    /// No pipelines yet: each width is compiled on first use.
    pub fn new() -> Self {
        Self::with_shader(Blend)
    }
}

impl Default for SemanticRasterize {
    fn default() -> Self {
        Self::new()
    }
}
