//! Host side of `shaders/odometry_system.wgsl`: one Gauss–Newton linearisation of dense RGB-D
//! odometry at one pyramid level, as per-workgroup partial systems
//! ([`ODOMETRY_SYSTEM_LEN`] floats each) that `odometry_solve` sums.

use super::pipeline::{bind, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;
use crate::kernels::layout::{ODOMETRY_SYSTEM_LEN, ODOMETRY_WORKGROUP_SIZE};

/// Most workgroups of one system dispatch: past it each thread loops over more pixels, so the
/// partials `odometry_solve` sums stay few.
pub const MAX_SYSTEM_GROUPS: u32 = 512;

/// The pipelines of `shaders/odometry_system.wgsl`.
pub struct OdometrySystem {
    pipeline: wgpu::ComputePipeline,
}

/// The buffers this kernel binds, named and ordered as the bindings of
/// `shaders/odometry_system.wgsl`.
#[allow(missing_docs)]
pub struct OdometrySystemBindings<'a> {
    pub params: wgpu::BindingResource<'a>,
    pub reference_from_pixel: &'a wgpu::Buffer,
    pub observed_from_pixel: &'a wgpu::Buffer,
    pub observed_gradient_from_pixel: &'a wgpu::Buffer,
    pub state: &'a wgpu::Buffer,
    /// [`MAX_SYSTEM_GROUPS`] × [`ODOMETRY_SYSTEM_LEN`] f32s.
    pub system_partial_from_workgroup: &'a wgpu::Buffer,
}

/// Workgroups of a system dispatch over `pixels` pixels.
pub fn system_groups(pixels: u32) -> u32 {
    pixels
        .div_ceil(ODOMETRY_WORKGROUP_SIZE)
        .clamp(1, MAX_SYSTEM_GROUPS)
}

/// `kernel` (a shader's text) with the workgroup system sum spliced in at `{{SYSTEM_SUM}}`:
/// this kernel's partials and the solver's sum of them add in one order.
pub(crate) fn with_system_sum(kernel: &str) -> String {
    kernel.replace(
        "{{SYSTEM_SUM}}",
        shader_source!("include/odometry_system_sum").trim_end(),
    )
}

/// The kernel's source, before [`super::compose`].
pub fn source() -> String {
    with_system_sum(shader_source!("odometry_system"))
}

/// Bytes of the partials buffer.
pub fn partials_bytes() -> u64 {
    u64::from(MAX_SYSTEM_GROUPS * ODOMETRY_SYSTEM_LEN) * 4
}

impl OdometrySystem {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "odometry_system", &source());
        OdometrySystem {
            pipeline: pipeline(gpu, &module, "main"),
        }
    }

    /// One level's bind group.
    pub fn bind(&self, gpu: &GpuContext, b: OdometrySystemBindings) -> wgpu::BindGroup {
        bind(
            gpu,
            &self.pipeline,
            &[
                b.params,
                b.reference_from_pixel.as_entire_binding(),
                b.observed_from_pixel.as_entire_binding(),
                b.observed_gradient_from_pixel.as_entire_binding(),
                b.state.as_entire_binding(),
                b.system_partial_from_workgroup.as_entire_binding(),
            ],
        )
    }

    /// `groups` from [`system_groups`] (and the same value in the params' `groups`).
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, groups: u32) {
        dispatch(pass, &self.pipeline, bg, groups);
    }
}
