//! Host side of `shaders/emit_isects.wgsl` (entry points `count_isects` and `emit`).

use super::layout::WORKGROUP_SIZE;
use super::pipeline::{bind, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/emit_isects.wgsl`.
pub struct EmitIsects {
    count: wgpu::ComputePipeline,
    emit: wgpu::ComputePipeline,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/emit_isects.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct EmitBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub splats: &'a wgpu::Buffer,
    pub gaussian_from_sorted: &'a wgpu::Buffer,
    pub isect_offset_from_sorted: &'a wgpu::Buffer,
    pub tile_from_isect: &'a wgpu::Buffer,
    pub gaussian_from_isect: &'a wgpu::Buffer,
}

impl EmitIsects {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "emit_isects", shader_source!("emit_isects"));
        EmitIsects {
            count: pipeline(gpu, &module, "count_isects"),
            emit: pipeline(gpu, &module, "emit"),
        }
    }

    /// Bind groups for the count and the emit entry points.
    pub fn bind(&self, gpu: &GpuContext, b: EmitBindings) -> (wgpu::BindGroup, wgpu::BindGroup) {
        let count = bind(
            gpu,
            &self.count,
            &[
                b.params.clone(),
                b.splats.as_entire_binding(),
                b.gaussian_from_sorted.as_entire_binding(),
                b.isect_offset_from_sorted.as_entire_binding(),
            ],
        );
        let emit = bind(
            gpu,
            &self.emit,
            &[
                b.params,
                b.splats.as_entire_binding(),
                b.gaussian_from_sorted.as_entire_binding(),
                b.isect_offset_from_sorted.as_entire_binding(),
                b.tile_from_isect.as_entire_binding(),
                b.gaussian_from_isect.as_entire_binding(),
            ],
        );
        (count, emit)
    }

    /// Records the count pass: intersections per Gaussian, for the scan that places them.
    pub fn dispatch_count(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, n: u32) {
        dispatch(pass, &self.count, bg, n.div_ceil(WORKGROUP_SIZE));
    }

    /// Records the emit pass: each Gaussian writes its (tile, Gaussian) pairs at its offset.
    pub fn dispatch_emit(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, n: u32) {
        dispatch(pass, &self.emit, bg, n.div_ceil(WORKGROUP_SIZE));
    }
}
