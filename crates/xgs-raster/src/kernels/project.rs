//! Host side of `shaders/project.wgsl`.

use super::layout::WORKGROUP_SIZE;
use super::pipeline::{bind, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/project.wgsl`.
pub struct Project {
    pipeline: wgpu::ComputePipeline,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/project.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct ProjectBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub means: &'a wgpu::Buffer,
    pub quats: &'a wgpu::Buffer,
    pub log_scales: &'a wgpu::Buffer,
    pub opacity_logits: &'a wgpu::Buffer,
    pub sh: &'a wgpu::Buffer,
    pub features: &'a wgpu::Buffer,
    pub splats: &'a wgpu::Buffer,
    pub rgb_from_gaussian: &'a wgpu::Buffer,
    pub depth_key_from_gaussian: &'a wgpu::Buffer,
    pub gaussian_from_key: &'a wgpu::Buffer,
    pub camera: &'a wgpu::Buffer,
}

impl Project {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "project", shader_source!("project"));
        Project {
            pipeline: pipeline(gpu, &module, "main"),
        }
    }

    /// A bind group of these buffers for the kernel.
    pub fn bind(&self, gpu: &GpuContext, b: ProjectBindings) -> wgpu::BindGroup {
        bind(
            gpu,
            &self.pipeline,
            &[
                b.params,
                b.means.as_entire_binding(),
                b.quats.as_entire_binding(),
                b.log_scales.as_entire_binding(),
                b.opacity_logits.as_entire_binding(),
                b.sh.as_entire_binding(),
                b.features.as_entire_binding(),
                b.splats.as_entire_binding(),
                b.rgb_from_gaussian.as_entire_binding(),
                b.depth_key_from_gaussian.as_entire_binding(),
                b.gaussian_from_key.as_entire_binding(),
                b.camera.as_entire_binding(),
            ],
        )
    }

    /// Records the kernel's dispatch into `pass`.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, num_gaussians: u32) {
        dispatch(
            pass,
            &self.pipeline,
            bg,
            num_gaussians.div_ceil(WORKGROUP_SIZE),
        );
    }
}
