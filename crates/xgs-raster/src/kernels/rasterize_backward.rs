//! Host side of `shaders/rasterize_backward.wgsl`; one pipeline per feature width, with the
//! subgroup pre-reduction and float atomics chosen from the adapter's features.

use super::pipeline::{Variants, bind, dispatch_xy, shader_source};
use super::rasterize::{SUBGROUP_BUILTINS, Staging, splat_alpha};
use crate::gpu::GpuContext;

/// How per-pixel gradient contributions reach the per-Gaussian sums.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Accumulation {
    /// Sum over the subgroup first (one atomic per subgroup instead of per pixel).
    pub subgroups: bool,
    /// Native `atomicAdd` on f32; otherwise a compare-exchange loop on the u32 bits.
    pub float_atomics: bool,
}

impl Accumulation {
    /// The fastest strategy `gpu` supports.
    pub fn for_gpu(gpu: &GpuContext) -> Self {
        Accumulation {
            subgroups: gpu.features.contains(wgpu::Features::SUBGROUP),
            float_atomics: gpu.has_f32_atomics(),
        }
    }
}

/// The element type of a buffer of f32 sums added with float atomics, or with
/// [`atomic_add_fn`]'s compare-exchange loop on the u32 bits where the adapter lacks them.
pub(crate) fn atomic_f32(float_atomics: bool) -> &'static str {
    if float_atomics {
        "atomic<f32>"
    } else {
        "atomic<u32>"
    }
}

/// WGSL `fn <name>(i: u32, v: f32)` adding `v` to element `i` of `buffer` (of
/// [`atomic_f32`] elements).
pub(crate) fn atomic_add_fn(name: &str, buffer: &str, float_atomics: bool) -> String {
    if float_atomics {
        format!("fn {name}(i: u32, v: f32) {{ atomicAdd(&{buffer}[i], v); }}\n")
    } else {
        format!(
            "fn {name}(i: u32, v: f32) {{\n    var old = atomicLoad(&{buffer}[i]);\n    loop {{\n        \
             let r = atomicCompareExchangeWeak(&{buffer}[i], old, bitcast<u32>(bitcast<f32>(old) + v));\n        \
             if (r.exchanged) {{ break; }}\n        old = r.old_value;\n    }}\n}}\n"
        )
    }
}

/// The shader text for a feature width, accumulation and staging strategy.
pub fn source(feature_vec4s: u32, tile: u32, acc: Accumulation, staging: Staging) -> String {
    let (open, close, _) = staging.entry_loop(true, false);
    let add_fns: String = [
        ("add_splat", "v_splat_from_gaussian"),
        ("add_rgb", "v_rgb_from_gaussian"),
        ("add_feature", "v_features_from_gaussian"),
    ]
    .iter()
    .map(|(name, buf)| atomic_add_fn(name, buf, acc.float_atomics))
    .collect();
    // Feature code is unrolled into named vec4 variables (registers, not an indexed array).
    let each = |sep: &str, f: &dyn Fn(u32) -> String| {
        (0..feature_vec4s).map(f).collect::<Vec<_>>().join(sep)
    };
    let vfeat_decl = each("\n", &|k| format!("    var v_feat{k} = vec4<f32>(0.0);"));
    let vfeat_load = each("\n", &|k| {
        format!("        v_feat{k} = v_features_from_pixel[pix * FEATURE_VEC4S + {k}u];")
    });
    let acc_decl = each("\n", &|k| format!("    var acc_feat{k} = vec4<f32>(0.0);"));
    let acc_update = if feature_vec4s == 0 {
        // Never runs; keeps the feature bindings in the pipeline's layout.
        "                if (FEATURE_VEC4S > 0u) { v_a += features[0].x + v_features_from_pixel[0].x; }".to_string()
    } else {
        format!(
            "                let fbase = g * FEATURE_VEC4S;\n{}",
            each("\n", &|k| format!(
                "                let f{k} = features[fbase + {k}u];\n                v_a += t_before * dot(f{k} - acc_feat{k}, v_feat{k});\n                acc_feat{k} = alpha * f{k} + one_minus * acc_feat{k};"
            ))
        )
    };
    let feat_grads = each("\n", &|k| {
        format!(
            "                let s_f{k} = {{{{REDUCE}}}}(w * v_feat{k});\n                if ({{{{LEADER}}}}) {{\n                    let base{k} = (g * FEATURE_VEC4S + {k}u) * 4u;\n                    add_feature(base{k}, s_f{k}.x);\n                    add_feature(base{k} + 1u, s_f{k}.y);\n                    add_feature(base{k} + 2u, s_f{k}.z);\n                    add_feature(base{k} + 3u, s_f{k}.w);\n                }}"
        )
    });
    let feat_grads = if feature_vec4s == 0 {
        "                if (FEATURE_VEC4S > 0u) { add_feature(0u, 0.0); }".to_string()
    } else {
        feat_grads
    };
    shader_source!("rasterize_backward")
        .replace("{{SPLAT_ALPHA}}", &splat_alpha("cg.xyz", "xo.xy", "xo.z"))
        .replace("{{ENTRY_LOOP_OPEN}}", &open)
        .replace("{{ENTRY_LOOP_CLOSE}}", &close)
        .replace("{{ENTRY_RGB}}", staging.entry_rgb())
        .replace("{{VFEAT_DECL}}", &vfeat_decl)
        .replace("{{VFEAT_LOAD}}", &vfeat_load)
        .replace("{{ACC_DECL}}", &acc_decl)
        .replace("{{ACC_UPDATE}}", &acc_update)
        .replace("{{FEAT_GRADS}}", &feat_grads)
        .replace("{{TILE}}", &tile.to_string())
        .replace("{{BATCH}}", &(tile * tile).to_string())
        // naga 30 exposes subgroup builtins through the SUBGROUP capability; it rejects the
        // standard `enable subgroups;` directive as not yet implemented.
        .replace("{{ENABLE_SUBGROUPS}}", "")
        .replace("{{FEATURE_VEC4S}}", &feature_vec4s.to_string())
        .replace("{{FEATURE_SLOTS}}", &feature_vec4s.max(1).to_string())
        .replace("{{ATOMIC_F32}}", atomic_f32(acc.float_atomics))
        .replace("{{ADD_FUNCTIONS}}", &add_fns)
        .replace("{{REDUCE}}", if acc.subgroups { "subgroupAdd" } else { "" })
        .replace(
            "{{SUBGROUP_ARG}}",
            if acc.subgroups || staging == Staging::SubgroupShuffle {
                SUBGROUP_BUILTINS
            } else {
                ""
            },
        )
        .replace(
            "{{LEADER}}",
            if acc.subgroups {
                "(sg_lane == 0u)"
            } else {
                "true"
            },
        )
        .replace("{{ANY}}", if acc.subgroups { "subgroupAny" } else { "" })
}

/// The pipelines of `shaders/rasterize_backward.wgsl`.
pub struct RasterizeBackward {
    acc: Accumulation,
    staging: Staging,
    pipelines: Variants<(u32, u32)>,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/rasterize_backward.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct RasterizeBackwardBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub isect_range_from_tile: &'a wgpu::Buffer,
    pub gaussian_from_isect: &'a wgpu::Buffer,
    pub splats: &'a wgpu::Buffer,
    pub rgb_from_gaussian: &'a wgpu::Buffer,
    pub features: &'a wgpu::Buffer,
    pub t_from_pixel: &'a wgpu::Buffer,
    pub last_isect_from_pixel: &'a wgpu::Buffer,
    pub v_rgbd_from_pixel: &'a wgpu::Buffer,
    pub v_alpha_from_pixel: &'a wgpu::Buffer,
    pub v_features_from_pixel: &'a wgpu::Buffer,
    pub v_splat_from_gaussian: &'a wgpu::Buffer,
    pub v_rgb_from_gaussian: &'a wgpu::Buffer,
    pub v_features_from_gaussian: &'a wgpu::Buffer,
}

impl RasterizeBackward {
    /// A kernel that accumulates with `acc`; pipelines are compiled per width on first use.
    pub fn new(acc: Accumulation, staging: Staging) -> Self {
        RasterizeBackward {
            acc,
            staging,
            pipelines: Variants::new("rasterize_backward"),
        }
    }

    /// The strategy it accumulates with.
    pub fn accumulation(&self) -> Accumulation {
        self.acc
    }

    fn pipeline(
        &mut self,
        gpu: &GpuContext,
        feature_vec4s: u32,
        tile: u32,
    ) -> wgpu::ComputePipeline {
        let (acc, staging) = (self.acc, self.staging);
        self.pipelines
            .get(gpu, (feature_vec4s, tile), || {
                source(feature_vec4s, tile, acc, staging)
            })
            .clone()
    }

    /// A bind group of these buffers for the kernel.
    pub fn bind(
        &mut self,
        gpu: &GpuContext,
        feature_vec4s: u32,
        tile: u32,
        b: RasterizeBackwardBindings,
    ) -> wgpu::BindGroup {
        let p = self.pipeline(gpu, feature_vec4s, tile);
        bind(
            gpu,
            &p,
            &[
                b.params,
                b.isect_range_from_tile.as_entire_binding(),
                b.gaussian_from_isect.as_entire_binding(),
                b.splats.as_entire_binding(),
                b.rgb_from_gaussian.as_entire_binding(),
                b.features.as_entire_binding(),
                b.t_from_pixel.as_entire_binding(),
                b.last_isect_from_pixel.as_entire_binding(),
                b.v_rgbd_from_pixel.as_entire_binding(),
                b.v_alpha_from_pixel.as_entire_binding(),
                b.v_features_from_pixel.as_entire_binding(),
                b.v_splat_from_gaussian.as_entire_binding(),
                b.v_rgb_from_gaussian.as_entire_binding(),
                b.v_features_from_gaussian.as_entire_binding(),
            ],
        )
    }

    /// Records the kernel's dispatch into `pass`.
    pub fn dispatch(
        &mut self,
        gpu: &GpuContext,
        pass: &mut wgpu::ComputePass,
        feature_vec4s: u32,
        tile: u32,
        bg: &wgpu::BindGroup,
        tiles: (u32, u32),
    ) {
        dispatch_xy(pass, &self.pipeline(gpu, feature_vec4s, tile), bg, tiles);
    }
}
