//! Host side of `shaders/rasterize.wgsl`; one pipeline per feature width (the accumulator
//! array's size is a compile-time constant of the shader).

use std::collections::HashMap;

use super::{bind, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/rasterize.wgsl`.
pub struct Rasterize {
    pipelines: HashMap<(u32, u32), wgpu::ComputePipeline>,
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

/// The shader text for a feature width of `feature_vec4s` vec4s and `tile`×`tile` tiles.
pub fn source(feature_vec4s: u32, tile: u32) -> String {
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
    shader_source!("rasterize")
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
    pub fn new() -> Self {
        Rasterize {
            pipelines: HashMap::new(),
        }
    }

    fn pipeline(
        &mut self,
        gpu: &GpuContext,
        feature_vec4s: u32,
        tile: u32,
    ) -> &wgpu::ComputePipeline {
        self.pipelines
            .entry((feature_vec4s, tile))
            .or_insert_with(|| {
                let module = shader(gpu, "rasterize", &source(feature_vec4s, tile));
                pipeline(gpu, &module, "main")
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
        let pipeline = self.pipeline(gpu, feature_vec4s, tile);
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, bg, &[]);
        pass.dispatch_workgroups(tiles.0, tiles.1, 1);
    }
}

impl Default for Rasterize {
    fn default() -> Self {
        Self::new()
    }
}
