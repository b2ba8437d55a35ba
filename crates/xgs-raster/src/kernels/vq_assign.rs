//! Host side of `shaders/vq_assign.wgsl`: nearest codeword and confidence per feature, tiled
//! like a matrix product (one workgroup per [`FEATS`] features, one thread per codeword).

use super::rasterize::{SUBGROUP_BUILTINS, Staging};
use super::semantic_rasterize::each;
use super::{bind, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// Assignment of a masked (low-confidence) feature.
pub const NONE: u32 = u32::MAX;

/// Features per workgroup: each thread keeps this many distances in registers, so every
/// codeword component it reads serves this many features.
pub const FEATS: u32 = 16;

/// The pipelines of `shaders/vq_assign.wgsl`.
pub struct VqAssign {
    pipeline: wgpu::ComputePipeline,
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

/// The shader text for a staging strategy (how a feature's components reach every thread).
pub fn source(staging: Staging) -> String {
    let d_loop = match staging {
        // A workgroup-wide chunk of BLOCK components per feature, read by every thread.
        Staging::SharedMemory => format!(
            "        for (var d0 = 0u; d0 < dim; d0 += BLOCK) {{\n            workgroupBarrier();\n{}\n            workgroupBarrier();\n            let cnt = min(BLOCK, dim - d0);\n            for (var j = 0u; j < cnt; j++) {{\n                let e = codebook_t[(d0 + j) * codewords + l];\n{}\n            }}\n        }}",
            each(FEATS, |k| format!(
                "            x_sh[{k}u * BLOCK + lid] = x_at(n0 + {k}u, d0 + lid);"
            )),
            each(FEATS, |k| format!(
                "                let t{k} = x_sh[{k}u * BLOCK + j] - e;\n                acc{k} += t{k} * t{k};"
            )),
        ),
        // Each lane loads one component per feature; shuffles hand it to the other lanes.
        Staging::SubgroupShuffle => format!(
            "        for (var d0 = 0u; d0 < dim; d0 += sg_size) {{\n{}\n            let cnt = min(sg_size, dim - d0);\n            for (var j = 0u; j < cnt; j++) {{\n                let e = codebook_t[(d0 + j) * codewords + l];\n{}\n            }}\n        }}",
            each(FEATS, |k| format!(
                "            let x{k} = x_at(n0 + {k}u, d0 + sg_lane);"
            )),
            each(FEATS, |k| format!(
                "                let t{k} = subgroupShuffle(x{k}, j) - e;\n                acc{k} += t{k} * t{k};"
            )),
        ),
    };
    shader_source!("vq_assign")
        .replace(
            "{{DECL}}",
            &each(FEATS, |k| format!("        var acc{k} = 0.0;")),
        )
        .replace("{{D_LOOP}}", &d_loop)
        .replace(
            "{{STORE}}",
            &each(FEATS, |k| {
                format!("            dist_sh[{k}u * MAX_CODEWORDS + b0 + lid] = sqrt(acc{k});")
            }),
        )
        .replace(
            "{{SUBGROUP_ARGS}}",
            match staging {
                Staging::SharedMemory => "",
                Staging::SubgroupShuffle => SUBGROUP_BUILTINS,
            },
        )
        .replace(
            "{{STAGING}}",
            match staging {
                Staging::SharedMemory => "here: workgroup memory",
                Staging::SubgroupShuffle => "here: subgroup shuffles",
            },
        )
        .replace("{{FEATS}}", &FEATS.to_string())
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

    /// One workgroup per [`FEATS`] features.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, count: u32) {
        dispatch(pass, &self.pipeline, bg, count.div_ceil(FEATS));
    }
}
