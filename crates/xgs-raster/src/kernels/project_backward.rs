//! Host side of `shaders/project_backward.wgsl` (entry points `main` and `reduce_pose`).

use super::layout::WORKGROUP_SIZE;
use super::pipeline::{bind_numbered, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/project_backward.wgsl`.
pub struct ProjectBackward {
    main: wgpu::ComputePipeline,
    reduce: wgpu::ComputePipeline,
}

/// The buffers this kernel binds, named and ordered as the bindings of `shaders/project_backward.wgsl`
/// (whose comments say what each holds).
#[allow(missing_docs)]
pub struct ProjectBackwardBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub means: &'a wgpu::Buffer,
    pub quats: &'a wgpu::Buffer,
    pub log_scales: &'a wgpu::Buffer,
    pub camera: &'a wgpu::Buffer,
    pub sh: &'a wgpu::Buffer,
    pub splats: &'a wgpu::Buffer,
    pub v_splat_from_gaussian: &'a wgpu::Buffer,
    pub v_rgb_from_gaussian: &'a wgpu::Buffer,
    pub v_means: &'a wgpu::Buffer,
    pub v_quats: &'a wgpu::Buffer,
    pub v_log_scales: &'a wgpu::Buffer,
    pub v_opacity_logits: &'a wgpu::Buffer,
    pub v_sh: &'a wgpu::Buffer,
    pub v_pose_from_workgroup: &'a wgpu::Buffer,
}

impl ProjectBackward {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "project_backward", shader_source!("project_backward"));
        ProjectBackward {
            main: pipeline(gpu, &module, "main"),
            reduce: pipeline(gpu, &module, "reduce_pose"),
        }
    }

    /// A bind group of these buffers for the kernel.
    pub fn bind(&self, gpu: &GpuContext, b: ProjectBackwardBindings) -> wgpu::BindGroup {
        bind_numbered(
            gpu,
            &self.main,
            &[
                (0, b.params),
                (1, b.means.as_entire_binding()),
                (2, b.quats.as_entire_binding()),
                (3, b.log_scales.as_entire_binding()),
                (4, b.camera.as_entire_binding()),
                (5, b.sh.as_entire_binding()),
                (6, b.splats.as_entire_binding()),
                (7, b.v_splat_from_gaussian.as_entire_binding()),
                (8, b.v_rgb_from_gaussian.as_entire_binding()),
                (9, b.v_means.as_entire_binding()),
                (10, b.v_quats.as_entire_binding()),
                (11, b.v_log_scales.as_entire_binding()),
                (12, b.v_opacity_logits.as_entire_binding()),
                (13, b.v_sh.as_entire_binding()),
                (14, b.v_pose_from_workgroup.as_entire_binding()),
            ],
        )
    }

    /// `sort_params.count` = number of workgroup partials to sum.
    pub fn bind_reduce(
        &self,
        gpu: &GpuContext,
        sort_params: wgpu::BindingResource,
        partials: &wgpu::Buffer,
        v_pose: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        bind_numbered(
            gpu,
            &self.reduce,
            &[
                (20, sort_params),
                (21, partials.as_entire_binding()),
                (22, v_pose.as_entire_binding()),
            ],
        )
    }

    /// Workgroups `main` runs for `n` Gaussians (= partials `reduce_pose` sums).
    pub fn workgroups(n: u32) -> u32 {
        n.div_ceil(WORKGROUP_SIZE).max(1)
    }

    /// Records the kernel's dispatch into `pass`.
    pub fn dispatch(
        &self,
        pass: &mut wgpu::ComputePass,
        bg: &wgpu::BindGroup,
        reduce_bg: &wgpu::BindGroup,
        n: u32,
    ) {
        dispatch(pass, &self.main, bg, Self::workgroups(n));
        dispatch(pass, &self.reduce, reduce_bg, 1);
    }
}
