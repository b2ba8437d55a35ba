//! Host side of `shaders/semantic_decode.wgsl`: `decode` (F = Eᵀw per sample, a tiled matrix
//! product) and `loss` (masked cos + L1 against target rows, dL/dw per sample); one pipeline
//! pair per weight width.

use std::collections::HashMap;

use super::layout::ROW_WORKGROUP_SIZE;
use super::pipeline::{bind_numbered, dispatch, pipeline, shader, shader_source};
use super::rasterize::Staging;
use super::semantic_rasterize::{each, per_vec4};
use super::vq_assign::each2;
use crate::gpu::GpuContext;

/// The pipelines of `shaders/semantic_decode.wgsl`.
pub struct SemanticDecode {
    staging: Option<Staging>,
    pipelines: HashMap<u32, Pipelines>,
}

/// The entry points of one weight width.
struct Pipelines {
    decode: wgpu::ComputePipeline,
    loss: wgpu::ComputePipeline,
    loss_reduce: wgpu::ComputePipeline,
    loss_backward: wgpu::ComputePipeline,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/semantic_decode.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct DecodeBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub codebook: &'a wgpu::Buffer,
    pub weights_from_sample: &'a wgpu::Buffer,
}

impl DecodeBindings<'_> {
    /// A bind group of `pipeline` (`decode` or `loss`, which both read the weights through the
    /// codebook) with these at bindings 0–2 and `rest` after them.
    fn bind(
        self,
        gpu: &GpuContext,
        pipeline: &wgpu::ComputePipeline,
        rest: &[(u32, &wgpu::Buffer)],
    ) -> wgpu::BindGroup {
        let entries: Vec<(u32, wgpu::BindingResource)> = [
            (0, self.params),
            (1, self.codebook.as_entire_binding()),
            (2, self.weights_from_sample.as_entire_binding()),
        ]
        .into_iter()
        .chain(rest.iter().map(|&(i, b)| (i, b.as_entire_binding())))
        .collect();
        bind_numbered(gpu, pipeline, &entries)
    }
}

/// Samples per `loss_backward` workgroup.
pub const BACKWARD_FEATS: u32 = 16;

/// The tile of one `loss_backward` workgroup for a staging: `(samples, codewords per thread,
/// threads)`, as [`super::vq_assign::tile`] (the same product shape, thread per codeword).
pub fn backward_tile(staging: Staging) -> (u32, u32, u32) {
    match staging {
        Staging::SharedMemory => (BACKWARD_FEATS, 1, 64),
        Staging::SubgroupShuffle => (BACKWARD_FEATS, 4, 16),
    }
}

/// The tile of one `decode` workgroup for a staging: `(samples, components per thread,
/// threads)`. On a GPU 16 samples × 64 threads (every codebook word read serves 16 samples);
/// on a CPU adapter 16 samples × 2 components per thread × 32 threads (lavapipe, 160×120
/// bench, measured: 16 × 2 and 32 × 1 the fastest, 16 × 1 1.2–1.6× and a square 4 × 4 —
/// fewer shuffles, more loads — 2× slower).
pub fn decode_tile(staging: Staging) -> (u32, u32, u32) {
    match staging {
        Staging::SharedMemory => (16, 1, 64),
        Staging::SubgroupShuffle => (16, 2, 32),
    }
}

/// The shader text for `weight_vec4s` vec4s per sample and a staging strategy for `decode`.
pub fn source(weight_vec4s: u32, staging: Staging) -> String {
    let (pix, cpt, threads) = decode_tile(staging);
    let (_, bcpt, bthreads) = backward_tile(staging);
    let src = staging
        .fill(shader_source!("semantic_decode"))
        .replace("{{BWD_LOOP}}", &backward_loop(staging))
        .replace("{{BWD_DECL}}", &backward_decl(staging))
        .replace("{{BWD_STORE}}", &backward_store(staging))
        .replace("{{BWD_CPT}}", &bcpt.to_string())
        .replace("{{BWD_THREADS}}", &bthreads.to_string())
        .replace("{{DECODE_LOOP}}", &decode_loop(staging))
        .replace("{{DECL_F}}", &decode_decl(staging))
        .replace("{{STORE_F}}", &decode_store(staging))
        .replace("{{DECODE_PIX}}", &pix.to_string())
        .replace("{{DECODE_CPT}}", &cpt.to_string())
        .replace("{{DECODE_THREADS}}", &threads.to_string());
    per_vec4(
        src,
        weight_vec4s,
        &[
            (
                "{{LOAD_W}}",
                "    let w{k} = weights_from_sample[p * WEIGHT_VEC4S + {k}u];",
            ),
            ("{{DOT_F}}", "        f += dot(w{k}, codeword4({k}u, d));"),
            ("{{DECL_V}}", "    var v{k} = vec4<f32>(0.0);"),
            ("{{ACC_V}}", "        v{k} += g * codeword4({k}u, d);"),
            (
                "{{STORE_V}}",
                "    v_weights_from_sample[p * WEIGHT_VEC4S + {k}u] = v{k};",
            ),
        ],
    )
    .replace("{{WEIGHT_VEC4S}}", &weight_vec4s.to_string())
}

/// `decode`'s product loop (`{{DECODE_LOOP}}`): each thread's samples × components of F.
fn decode_loop(staging: Staging) -> String {
    let (pix, cpt, _) = decode_tile(staging);
    match staging {
        // The workgroup's DECODE_PIX weight rows in workgroup memory, read by every thread.
        Staging::SharedMemory => format!(
            "    for (var i = lid; i < DECODE_PIX * WEIGHT_VEC4S; i += DECODE_THREADS) {{\n        let p = p0 + i / WEIGHT_VEC4S;\n        w_sh[i] = select(vec4<f32>(0.0), weights_from_sample[min(p, samples() - 1u) * WEIGHT_VEC4S + i % WEIGHT_VEC4S], p < samples());\n    }}\n    workgroupBarrier();\n    for (var k = 0u; k < WEIGHT_VEC4S; k++) {{\n{}\n{}\n{}\n    }}",
            each(cpt, |c| format!("        let e{c} = codeword4(k, dc{c});")),
            each(pix, |p| format!(
                "        let w{p} = w_sh[{p}u * WEIGHT_VEC4S + k];"
            )),
            each2(pix, cpt, |p, c| format!(
                "        f{p}_{c} += dot(w{p}, e{c});"
            )),
        ),
        // Each lane loads one weight per sample; shuffles hand it to the other lanes.
        Staging::SubgroupShuffle => format!(
            "    for (var l0 = 0u; l0 < codewords; l0 += sg_size) {{\n{}\n        let cnt = min(sg_size, codewords - l0);\n        for (var j = 0u; j < cnt; j++) {{\n{}\n{}\n{}\n        }}\n    }}",
            each(pix, |p| format!(
                "        let w{p} = weight_at(p0 + {p}u, l0 + sg_lane);"
            )),
            each(cpt, |c| format!(
                "            let e{c} = codebook[(l0 + j) * dim + dc{c}];"
            )),
            each(pix, |p| format!(
                "            let ws{p} = subgroupShuffle(w{p}, j);"
            )),
            each2(pix, cpt, |p, c| format!(
                "            f{p}_{c} += ws{p} * e{c};"
            )),
        ),
    }
}

/// `decode`'s thread components and accumulators (`{{DECL_F}}`).
fn decode_decl(staging: Staging) -> String {
    let (pix, cpt, _) = decode_tile(staging);
    each(cpt, |c| {
        format!(
            "    let dd{c} = dbase + {c}u * DECODE_THREADS;\n    let dc{c} = min(dd{c}, dim - 1u);"
        )
    }) + "\n"
        + &each2(pix, cpt, |p, c| format!("    var f{p}_{c} = 0.0;"))
}

/// `decode`'s stores of F (`{{STORE_F}}`).
fn decode_store(staging: Staging) -> String {
    let (pix, cpt, _) = decode_tile(staging);
    each2(pix, cpt, |p, c| {
        format!(
            "    if (dd{c} < dim && p0 + {p}u < samples()) {{ features_from_sample[(p0 + {p}u) * dim + dd{c}] = f{p}_{c}; }}"
        )
    })
}

/// `loss_backward`'s product loop (`{{BWD_LOOP}}`): v[p][l] = Σ_d E[l][d]·g[p][d],
/// BACKWARD_FEATS samples × CPT codewords per thread.
fn backward_loop(staging: Staging) -> String {
    let (bf, bcpt, _) = backward_tile(staging);
    let bwd_codewords = each(bcpt, |c| {
        format!("                let e{c} = codebook[l{c} * dim + d0 + j];")
    });
    let bwd_acc = |g: &dyn Fn(u32) -> String| {
        each2(bf, bcpt, |p, c| {
            format!("                v{p}_{c} += {} * e{c};", g(p))
        })
    };
    match staging {
        Staging::SharedMemory => format!(
            "        for (var d0 = 0u; d0 < dim; d0 += BACKWARD_DCHUNK) {{\n            workgroupBarrier();\n            for (var i = lid; i < BACKWARD_FEATS * BACKWARD_DCHUNK; i += BACKWARD_THREADS) {{\n                g_sh[i] = grad_at(p0 + i / BACKWARD_DCHUNK, d0 + i % BACKWARD_DCHUNK);\n            }}\n            workgroupBarrier();\n            let cnt = min(BACKWARD_DCHUNK, dim - d0);\n            for (var j = 0u; j < cnt; j++) {{\n{bwd_codewords}\n{}\n            }}\n        }}",
            bwd_acc(&|p| format!("g_sh[{p}u * BACKWARD_DCHUNK + j]"))
        ),
        Staging::SubgroupShuffle => format!(
            "        for (var d0 = 0u; d0 < dim; d0 += sg_size) {{\n{}\n            let cnt = min(sg_size, dim - d0);\n            for (var j = 0u; j < cnt; j++) {{\n{bwd_codewords}\n{}\n{}\n            }}\n        }}",
            each(bf, |p| format!(
                "            let g{p} = grad_at(p0 + {p}u, d0 + sg_lane);"
            )),
            each(bf, |p| format!(
                "                let gs{p} = subgroupShuffle(g{p}, j);"
            )),
            bwd_acc(&|p| format!("gs{p}"))
        ),
    }
}

/// `loss_backward`'s thread codewords and accumulators (`{{BWD_DECL}}`).
fn backward_decl(staging: Staging) -> String {
    let (bf, bcpt, _) = backward_tile(staging);
    each(bcpt, |c| {
        format!(
            "        let l{c} = min(b0 + {c}u * BACKWARD_THREADS + lid, params.codewords - 1u);"
        )
    }) + "\n"
        + &each2(bf, bcpt, |p, c| format!("        var v{p}_{c} = 0.0;"))
}

/// `loss_backward`'s stores of dL/dw (`{{BWD_STORE}}`).
fn backward_store(staging: Staging) -> String {
    let (bf, bcpt, _) = backward_tile(staging);
    each(bcpt, |c| {
        format!(
            "        let lane{c} = b0 + {c}u * BACKWARD_THREADS + lid;\n        if (lane{c} < lanes) {{\n{}\n        }}",
            each(bf, |p| format!(
                "            if (p0 + {p}u < samples()) {{ v_weights_from_sample[(p0 + {p}u) * WEIGHT_VEC4S + lane{c} / 4u][lane{c} % 4u] = select(0.0, v{p}_{c}, lane{c} < params.codewords); }}"
            ))
        )
    })
}

impl SemanticDecode {
    /// No pipelines yet: each width is compiled on first use.
    pub fn new() -> Self {
        SemanticDecode {
            staging: None,
            pipelines: HashMap::new(),
        }
    }

    /// Uses `staging` for `decode` instead of the adapter's own ([`Staging::for_gpu`]; tests
    /// run both).
    pub fn with_staging(staging: Staging) -> Self {
        SemanticDecode {
            staging: Some(staging),
            pipelines: HashMap::new(),
        }
    }

    fn pipelines(&mut self, gpu: &GpuContext, weight_vec4s: u32) -> &Pipelines {
        let staging = *self.staging.get_or_insert_with(|| Staging::for_gpu(gpu));
        self.pipelines.entry(weight_vec4s).or_insert_with(|| {
            let module = shader(gpu, "semantic_decode", &source(weight_vec4s, staging));
            Pipelines {
                decode: pipeline(gpu, &module, "decode"),
                loss: pipeline(gpu, &module, "loss"),
                loss_reduce: pipeline(gpu, &module, "loss_reduce"),
                loss_backward: pipeline(gpu, &module, "loss_backward"),
            }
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
        let p = self.pipelines(gpu, weight_vec4s).decode.clone();
        b.bind(gpu, &p, &[(5, features_from_sample)])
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
        let p = self.pipelines(gpu, weight_vec4s).loss.clone();
        b.bind(
            gpu,
            &p,
            &[
                (3, target_table),
                (4, target_row_from_sample),
                (6, v_weights_from_sample),
                (7, loss_from_sample),
            ],
        )
    }

    /// Records `decode` over `samples` samples of `dim` components: one workgroup per tile
    /// ([`decode_tile`]).
    #[allow(clippy::too_many_arguments)]
    pub fn dispatch_decode(
        &mut self,
        gpu: &GpuContext,
        pass: &mut wgpu::ComputePass,
        weight_vec4s: u32,
        bg: &wgpu::BindGroup,
        samples: u32,
        dim: u32,
    ) {
        let staging = *self.staging.get_or_insert_with(|| Staging::for_gpu(gpu));
        let (pix, cpt, threads) = decode_tile(staging);
        let dim_blocks = dim.div_ceil(cpt * threads);
        let p = &self.pipelines(gpu, weight_vec4s).decode;
        dispatch(pass, p, bg, samples.div_ceil(pix) * dim_blocks);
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
        let p = &self.pipelines(gpu, weight_vec4s).loss;
        dispatch(pass, p, bg, samples.div_ceil(ROW_WORKGROUP_SIZE));
    }

    /// Bind groups of `loss_reduce` and `loss_backward` (the three-pass loss after `decode`
    /// into `features_from_sample`, which they overwrite with dL/dF).
    #[allow(clippy::too_many_arguments)]
    pub fn bind_tiled_loss(
        &mut self,
        gpu: &GpuContext,
        weight_vec4s: u32,
        b: DecodeBindings,
        target_table: &wgpu::Buffer,
        target_row_from_sample: &wgpu::Buffer,
        features_from_sample: &wgpu::Buffer,
        v_weights_from_sample: &wgpu::Buffer,
        loss_from_sample: &wgpu::Buffer,
    ) -> (wgpu::BindGroup, wgpu::BindGroup) {
        let ps = self.pipelines(gpu, weight_vec4s);
        let (reduce, backward) = (ps.loss_reduce.clone(), ps.loss_backward.clone());
        (
            bind_numbered(
                gpu,
                &reduce,
                &[
                    (0, b.params.clone()),
                    (3, target_table.as_entire_binding()),
                    (4, target_row_from_sample.as_entire_binding()),
                    (5, features_from_sample.as_entire_binding()),
                    (7, loss_from_sample.as_entire_binding()),
                ],
            ),
            bind_numbered(
                gpu,
                &backward,
                &[
                    (0, b.params),
                    (1, b.codebook.as_entire_binding()),
                    (5, features_from_sample.as_entire_binding()),
                    (6, v_weights_from_sample.as_entire_binding()),
                ],
            ),
        )
    }

    /// Records `loss_reduce` (one workgroup per sample) then `loss_backward` (one per
    /// [`BACKWARD_FEATS`] samples).
    pub fn dispatch_tiled_loss(
        &mut self,
        gpu: &GpuContext,
        pass: &mut wgpu::ComputePass,
        weight_vec4s: u32,
        bgs: &(wgpu::BindGroup, wgpu::BindGroup),
        samples: u32,
    ) {
        let ps = self.pipelines(gpu, weight_vec4s);
        dispatch(pass, &ps.loss_reduce, &bgs.0, samples);
        dispatch(
            pass,
            &ps.loss_backward,
            &bgs.1,
            samples.div_ceil(BACKWARD_FEATS),
        );
    }
}

impl Default for SemanticDecode {
    fn default() -> Self {
        Self::new()
    }
}
