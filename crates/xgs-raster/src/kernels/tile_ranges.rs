//! Host side of `shaders/tile_ranges.wgsl`.

use super::layout::WORKGROUP_SIZE;
use super::pipeline::{bind, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/tile_ranges.wgsl`.
pub struct TileRanges {
    pipeline: wgpu::ComputePipeline,
}

impl TileRanges {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "tile_ranges", shader_source!("tile_ranges"));
        TileRanges {
            pipeline: pipeline(gpu, &module, "main"),
        }
    }

    /// A bind group of these buffers for the kernel.
    pub fn bind(
        &self,
        gpu: &GpuContext,
        sort_params: wgpu::BindingResource,
        tile_from_isect: &wgpu::Buffer,
        isect_range_from_tile: &wgpu::Buffer,
        dynamic_count: Option<&wgpu::Buffer>,
    ) -> wgpu::BindGroup {
        bind(
            gpu,
            &self.pipeline,
            &[
                sort_params,
                tile_from_isect.as_entire_binding(),
                isect_range_from_tile.as_entire_binding(),
                dynamic_count.unwrap_or(tile_from_isect).as_entire_binding(),
            ],
        )
    }

    /// Records the kernel's dispatch into `pass`.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, num_isects: u32) {
        dispatch(
            pass,
            &self.pipeline,
            bg,
            num_isects.div_ceil(WORKGROUP_SIZE),
        );
    }
}
