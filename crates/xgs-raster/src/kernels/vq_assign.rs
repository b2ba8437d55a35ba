//! Host side of `shaders/vq_assign.wgsl`: nearest codeword and confidence per feature, tiled
//! like a matrix product (one workgroup per few features, a few codewords per thread: [`tile`]).

use super::pipeline::{bind, dispatch, pipeline, shader, shader_source};
use super::rasterize::Staging;
use super::semantic_rasterize::each;
use crate::gpu::GpuContext;

/// Assignment of a masked (low-confidence) feature.
pub const NONE: u32 = u32::MAX;

/// The tile of one workgroup for a staging: `(features, codewords per thread, threads)`.
/// 16 features × 1 codeword per thread × 64 threads on either: every codeword component read
/// serves 16 features. (Lavapipe, 160×120 bench, measured: 8 × 1, 16 × 1, 32 × 1 and 16 × 2
/// within noise of one another, a square 4 × 4 — fewer shuffles, more loads — 1.3–1.5×
/// slower; constant-index shuffles in unrolled blocks of 8 gained nothing.)
pub fn tile(staging: Staging) -> (u32, u32, u32) {
    match staging {
        Staging::SharedMemory => (16, 1, 64),
        Staging::SubgroupShuffle => (16, 4, 16),
    }
}

/// The pipelines of `shaders/vq_assign.wgsl`.
pub struct VqAssign {
    pipeline: wgpu::ComputePipeline,
    feats: u32,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/vq_assign.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct VqAssignBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub features: &'a wgpu::Buffer,
    /// The codebook transposed, D×L (`GpuVq` keeps it beside the L×D one).
    pub codebook_t: &'a wgpu::Buffer,
    pub codeword_from_feature: &'a wgpu::Buffer,
    pub confidence_from_feature: &'a wgpu::Buffer,
}

/// `f(i, j)` for every `i < a`, `j < b`, joined by newlines.
pub(crate) fn each2(a: u32, b: u32, f: impl Fn(u32, u32) -> String) -> String {
    each(a, |i| each(b, |j| f(i, j)))
}

/// The shader text for a staging strategy (how a feature's components reach every thread).
pub fn source(staging: Staging) -> String {
    let (feats, cpt, _) = tile(staging);
    let codewords = each(cpt, |c| {
        format!("                let e{c} = codebook_t[(d0 + j) * codewords + l{c}];")
    });
    let accumulate = |x: &dyn Fn(u32) -> String| {
        each2(feats, cpt, |f, c| {
            format!(
                "                let t{f}_{c} = {} - e{c};\n                acc{f}_{c} += t{f}_{c} * t{f}_{c};",
                x(f)
            )
        })
    };
    let d_loop = match staging {
        // A workgroup-wide chunk of DCHUNK components per feature, read by every thread.
        Staging::SharedMemory => format!(
            "        for (var d0 = 0u; d0 < dim; d0 += DCHUNK) {{\n            workgroupBarrier();\n            for (var i = lid; i < FEATS * DCHUNK; i += THREADS) {{\n                x_sh[i] = x_at(n0 + i / DCHUNK, d0 + i % DCHUNK);\n            }}\n            workgroupBarrier();\n            let cnt = min(DCHUNK, dim - d0);\n            for (var j = 0u; j < cnt; j++) {{\n{codewords}\n{}\n            }}\n        }}",
            accumulate(&|f| format!("x_sh[{f}u * DCHUNK + j]")),
        ),
        // Each lane loads one component per feature; shuffles hand it to the other lanes.
        Staging::SubgroupShuffle => format!(
            "        for (var d0 = 0u; d0 < dim; d0 += sg_size) {{\n{}\n            let cnt = min(sg_size, dim - d0);\n            for (var j = 0u; j < cnt; j++) {{\n{codewords}\n{}\n{}\n            }}\n        }}",
            each(feats, |f| format!(
                "            let x{f} = x_at(n0 + {f}u, d0 + sg_lane);"
            )),
            each(feats, |f| format!(
                "                let xs{f} = subgroupShuffle(x{f}, j);"
            )),
            accumulate(&|f| format!("xs{f}")),
        ),
    };
    let decl = each(cpt, |c| {
        format!("        let l{c} = min(b0 + {c}u * THREADS + lid, codewords - 1u);")
    }) + "\n"
        + &each2(feats, cpt, |f, c| format!("        var acc{f}_{c} = 0.0;"));
    let store = each(cpt, |c| {
        format!(
            "        if (b0 + {c}u * THREADS + lid < codewords) {{\n{}\n        }}",
            each(feats, |f| format!(
                "            dist_sh[{f}u * MAX_CODEWORDS + b0 + {c}u * THREADS + lid] = sqrt(acc{f}_{c});"
            ))
        )
    });
    let (f, c, t) = tile(staging);
    staging
        .fill(shader_source!("vq_assign"))
        .replace("{{DECL}}", &decl)
        .replace("{{D_LOOP}}", &d_loop)
        .replace("{{STORE}}", &store)
        .replace("{{FEATS}}", &f.to_string())
        .replace("{{CPT}}", &c.to_string())
        .replace("{{THREADS}}", &t.to_string())
}

impl VqAssign {
    /// Compiles the kernel's pipeline with the adapter's staging ([`Staging::for_gpu`]).
    pub fn new(gpu: &GpuContext) -> Self {
        Self::with_staging(gpu, Staging::for_gpu(gpu))
    }

    /// Compiles the kernel's pipeline with a given staging (tests run both).
    pub fn with_staging(gpu: &GpuContext, staging: Staging) -> Self {
        let module = shader(gpu, "vq_assign", &source(staging));
        VqAssign {
            pipeline: pipeline(gpu, &module, "main"),
            feats: tile(staging).0,
        }
    }

    /// A bind group of these buffers for the kernel.
    pub fn bind(&self, gpu: &GpuContext, b: VqAssignBindings) -> wgpu::BindGroup {
        bind(
            gpu,
            &self.pipeline,
            &[
                b.params,
                b.features.as_entire_binding(),
                b.codebook_t.as_entire_binding(),
                b.codeword_from_feature.as_entire_binding(),
                b.confidence_from_feature.as_entire_binding(),
            ],
        )
    }

    /// One workgroup per tile of features ([`tile`]).
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, count: u32) {
        dispatch(pass, &self.pipeline, bg, count.div_ceil(self.feats));
    }
}
