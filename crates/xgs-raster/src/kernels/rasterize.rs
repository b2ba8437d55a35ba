//! Host side of `shaders/rasterize.wgsl`; one pipeline per feature width (the accumulator
//! array's size is a compile-time constant of the shader).

use super::pipeline::{Variants, bind, dispatch_xy, shader_source};
use crate::gpu::GpuContext;

/// How the threads of a tile read the Gaussians staged in workgroup memory (rasterize and its
/// backward).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Staging {
    /// Every thread reads every entry from workgroup memory: one broadcast load on a GPU.
    SharedMemory,
    /// Each lane of a subgroup reads one entry and `subgroupShuffle` hands it to the others. A
    /// CPU adapter pays a workgroup-memory load per lane, so this cuts the loads per entry by
    /// the subgroup size (lavapipe, 8 lanes: the forward's rasterizer ~3× faster, measured).
    SubgroupShuffle,
}

impl Staging {
    /// Subgroup shuffles on CPU adapters that have subgroups; workgroup memory elsewhere.
    pub fn for_gpu(gpu: &GpuContext) -> Self {
        if gpu.is_cpu() && gpu.features.contains(wgpu::Features::SUBGROUP) {
            Staging::SubgroupShuffle
        } else {
            Staging::SharedMemory
        }
    }

    /// The entry loop's opening and closing text and the statement that ends a thread's walk,
    /// for a loop over `j` (the entry's index in the batch) that is `reverse` (back to front:
    /// `j = n_batch − 1 − position`) or not, binding `xo` and `cg` per entry.
    pub(crate) fn entry_loop(
        self,
        reverse: bool,
        stop_early: bool,
    ) -> (String, String, &'static str) {
        let index = |pos: &str| {
            if reverse {
                format!("n_batch - 1u - {pos}")
            } else {
                pos.to_string()
            }
        };
        match self {
            Staging::SharedMemory => {
                let cond = if stop_early { " && !done" } else { "" };
                (
                    format!(
                        "        for (var jj = 0u; jj < n_batch{cond}; jj++) {{\n            let j = {};\n            let xo = batch_xy_opacity_depth[j];\n            let cg = batch_conic_gaussian[j];",
                        index("jj")
                    ),
                    "        }".into(),
                    "break;",
                )
            }
            Staging::SubgroupShuffle => {
                let exit = if stop_early {
                    "            if (subgroupAll(done)) { break; }\n"
                } else {
                    ""
                };
                let skip = if stop_early {
                    "\n                if (done) { continue; }"
                } else {
                    ""
                };
                (
                    format!(
                        "        for (var c = 0u; c < n_batch; c += sg_size) {{\n{exit}            let mine = {};\n            let chunk_xo = batch_xy_opacity_depth[mine];\n            let chunk_cg = batch_conic_gaussian[mine];\n            let chunk_rgb = rgb_from_gaussian[bitcast<u32>(chunk_cg.w)];\n            let chunk = min(sg_size, n_batch - c);\n            for (var k = 0u; k < chunk; k++) {{\n                let j = {};\n                let xo = subgroupShuffle(chunk_xo, k);\n                let cg = subgroupShuffle(chunk_cg, k);\n                let entry_rgb = subgroupShuffle(chunk_rgb, k).xyz;{skip}",
                        index("min(c + sg_lane, n_batch - 1u)"),
                        index("(c + k)")
                    ),
                    "            }\n        }".into(),
                    "continue;",
                )
            }
        }
    }

    /// How the blend reads the entry's colour: its own load, or the shuffled one.
    pub(crate) fn entry_rgb(self) -> &'static str {
        match self {
            Staging::SharedMemory => "rgb_from_gaussian[g].xyz",
            Staging::SubgroupShuffle => "entry_rgb",
        }
    }

    /// The entry point's extra builtins.
    pub(crate) fn builtins(self) -> &'static str {
        match self {
            Staging::SharedMemory => "",
            Staging::SubgroupShuffle => SUBGROUP_BUILTINS,
        }
    }

    /// `source` with this staging's entry-point builtins (`{{SUBGROUP_ARGS}}`) and its name for
    /// the header comment (`{{STAGING}}`) filled in: what every staged kernel substitutes.
    pub(crate) fn fill(self, source: &str) -> String {
        source
            .replace("{{SUBGROUP_ARGS}}", self.builtins())
            .replace(
                "{{STAGING}}",
                match self {
                    Staging::SharedMemory => "here: workgroup memory",
                    Staging::SubgroupShuffle => "here: subgroup shuffles",
                },
            )
    }
}

/// The subgroup builtins a kernel's entry point takes when it uses subgroup operations.
pub(crate) const SUBGROUP_BUILTINS: &str =
    ", @builtin(subgroup_invocation_id) sg_lane: u32, @builtin(subgroup_size) sg_size: u32";

/// The splat rule (`shaders/include/splat_alpha.wgsl`, its header comment dropped) for the
/// splat whose inverse covariance, mean and opacity are the WGSL expressions `conic`, `xy` and
/// `opacity`: what the forward, its backward and the semantic walk splice into their loops.
pub(crate) fn splat_alpha(conic: &str, xy: &str, opacity: &str) -> String {
    let rule: Vec<&str> = shader_source!("include/splat_alpha")
        .lines()
        .skip_while(|l| l.starts_with("//"))
        .collect();
    rule.join("\n")
        .replace("{{CONIC}}", conic)
        .replace("{{XY}}", xy)
        .replace("{{OPACITY}}", opacity)
}

/// The pipelines of `shaders/rasterize.wgsl`.
pub struct Rasterize {
    staging: Staging,
    pipelines: Variants<(u32, u32)>,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/rasterize.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct RasterizeBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub isect_range_from_tile: &'a wgpu::Buffer,
    pub gaussian_from_isect: &'a wgpu::Buffer,
    pub splats: &'a wgpu::Buffer,
    pub rgb_from_gaussian: &'a wgpu::Buffer,
    pub features: &'a wgpu::Buffer,
    pub rgbd_from_pixel: &'a wgpu::Buffer,
    pub t_from_pixel: &'a wgpu::Buffer,
    pub last_isect_from_pixel: &'a wgpu::Buffer,
    pub count_from_pixel: &'a wgpu::Buffer,
    pub features_from_pixel: &'a wgpu::Buffer,
    pub touched_from_gaussian: &'a wgpu::Buffer,
}

/// The shader text for a feature width of `feature_vec4s` vec4s, `tile`×`tile` tiles and a
/// staging strategy.
pub fn source(feature_vec4s: u32, tile: u32, staging: Staging) -> String {
    let (open, close, stop) = staging.entry_loop(false, true);
    let each = |f: &dyn Fn(u32) -> String| (0..feature_vec4s).map(f).collect::<Vec<_>>().join("\n");
    let decl = each(&|k| format!("    var feat{k} = vec4<f32>(0.0);"));
    let accum = if feature_vec4s == 0 {
        String::new()
    } else {
        format!(
            "            let fbase = g * FEATURE_VEC4S;\n{}",
            each(&|k| format!("            feat{k} += w * features[fbase + {k}u];"))
        )
    };
    let store = if feature_vec4s == 0 {
        // Never runs; keeps both feature bindings in the pipeline's layout.
        "        if (FEATURE_VEC4S > 0u) { features_from_pixel[pix] = features[0]; }".to_string()
    } else {
        each(&|k| format!("        features_from_pixel[pix * FEATURE_VEC4S + {k}u] = feat{k};"))
    };
    staging
        .fill(shader_source!("rasterize"))
        .replace("{{SPLAT_ALPHA}}", &splat_alpha("cg.xyz", "xo.xy", "xo.z"))
        .replace("{{ENTRY_LOOP_OPEN}}", &open)
        .replace("{{ENTRY_LOOP_CLOSE}}", &close)
        .replace("{{STOP}}", stop)
        .replace("{{ENTRY_RGB}}", staging.entry_rgb())
        .replace("{{FEAT_DECL}}", &decl)
        .replace("{{FEAT_ACCUM}}", &accum)
        .replace("{{FEAT_STORE}}", &store)
        .replace("{{TILE}}", &tile.to_string())
        .replace("{{BATCH}}", &(tile * tile).to_string())
        .replace("{{FEATURE_VEC4S}}", &feature_vec4s.to_string())
        .replace("{{FEATURE_SLOTS}}", &feature_vec4s.max(1).to_string())
}

impl Rasterize {
    /// No pipelines yet: each variant (feature width, tile size) is compiled on first use.
    pub fn new(staging: Staging) -> Self {
        Rasterize {
            staging,
            pipelines: Variants::new("rasterize"),
        }
    }

    /// The staging strategy it compiles with.
    pub fn staging(&self) -> Staging {
        self.staging
    }

    fn pipeline(
        &mut self,
        gpu: &GpuContext,
        feature_vec4s: u32,
        tile: u32,
    ) -> &wgpu::ComputePipeline {
        let staging = self.staging;
        self.pipelines.get(gpu, (feature_vec4s, tile), || {
            source(feature_vec4s, tile, staging)
        })
    }

    /// A bind group of these buffers for the kernel.
    pub fn bind(
        &mut self,
        gpu: &GpuContext,
        feature_vec4s: u32,
        tile: u32,
        b: RasterizeBindings,
    ) -> wgpu::BindGroup {
        let pipeline = self.pipeline(gpu, feature_vec4s, tile).clone();
        bind(
            gpu,
            &pipeline,
            &[
                b.params,
                b.isect_range_from_tile.as_entire_binding(),
                b.gaussian_from_isect.as_entire_binding(),
                b.splats.as_entire_binding(),
                b.rgb_from_gaussian.as_entire_binding(),
                b.features.as_entire_binding(),
                b.rgbd_from_pixel.as_entire_binding(),
                b.t_from_pixel.as_entire_binding(),
                b.last_isect_from_pixel.as_entire_binding(),
                b.count_from_pixel.as_entire_binding(),
                b.features_from_pixel.as_entire_binding(),
                b.touched_from_gaussian.as_entire_binding(),
            ],
        )
    }

    /// One workgroup per output tile.
    pub fn dispatch(
        &mut self,
        gpu: &GpuContext,
        pass: &mut wgpu::ComputePass,
        feature_vec4s: u32,
        tile: u32,
        bg: &wgpu::BindGroup,
        tiles: (u32, u32),
    ) {
        dispatch_xy(pass, self.pipeline(gpu, feature_vec4s, tile), bg, tiles);
    }
}
