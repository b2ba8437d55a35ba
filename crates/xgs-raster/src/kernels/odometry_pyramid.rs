//! Host side of `shaders/odometry_pyramid.wgsl`: the reference (rendered) and observed image
//! pyramids of dense odometry — level 0 from a render and a frame, each coarser level a 2×2
//! merge, and the observed levels' intensity gradients.

use super::layout::WORKGROUP_SIZE;
use super::pipeline::{bind_numbered, dispatch, pipeline, shader, shader_source};
use crate::gpu::GpuContext;

/// The pipelines of `shaders/odometry_pyramid.wgsl`.
pub struct OdometryPyramid {
    base: wgpu::ComputePipeline,
    downsample_reference: wgpu::ComputePipeline,
    downsample_observed: wgpu::ComputePipeline,
    gradients: wgpu::ComputePipeline,
}

/// The buffers this kernel binds, named as the bindings of `shaders/odometry_pyramid.wgsl`.
#[allow(missing_docs)]
pub struct OdometryPyramidBindings<'a> {
    pub rgbd_from_pixel: &'a wgpu::Buffer,
    pub t_from_pixel: &'a wgpu::Buffer,
    pub observed_rgbd_from_pixel: &'a wgpu::Buffer,
    pub reference_from_pixel: &'a wgpu::Buffer,
    pub observed_from_pixel: &'a wgpu::Buffer,
    pub observed_gradient_from_pixel: &'a wgpu::Buffer,
}

/// Bind groups of one level's dispatches (the uniform slot is the level's).
pub struct OdometryPyramidGroups {
    /// `base` (level 0 only).
    pub base: wgpu::BindGroup,
    /// `downsample_reference` into this level.
    pub downsample_reference: wgpu::BindGroup,
    /// `downsample_observed` into this level.
    pub downsample_observed: wgpu::BindGroup,
    /// `gradients` of this level.
    pub gradients: wgpu::BindGroup,
}

impl OdometryPyramid {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        let module = shader(gpu, "odometry_pyramid", shader_source!("odometry_pyramid"));
        OdometryPyramid {
            base: pipeline(gpu, &module, "base"),
            downsample_reference: pipeline(gpu, &module, "downsample_reference"),
            downsample_observed: pipeline(gpu, &module, "downsample_observed"),
            gradients: pipeline(gpu, &module, "gradients"),
        }
    }

    /// The bind groups of one level; `params` holds that level's
    /// [`OdometryParams`](crate::kernels::layout::OdometryParams).
    pub fn bind(
        &self,
        gpu: &GpuContext,
        params: wgpu::BindingResource,
        b: &OdometryPyramidBindings,
    ) -> OdometryPyramidGroups {
        let p = || (0, params.clone());
        OdometryPyramidGroups {
            base: bind_numbered(
                gpu,
                &self.base,
                &[
                    p(),
                    (1, b.rgbd_from_pixel.as_entire_binding()),
                    (2, b.t_from_pixel.as_entire_binding()),
                    (3, b.observed_rgbd_from_pixel.as_entire_binding()),
                    (4, b.reference_from_pixel.as_entire_binding()),
                    (5, b.observed_from_pixel.as_entire_binding()),
                ],
            ),
            downsample_reference: bind_numbered(
                gpu,
                &self.downsample_reference,
                &[p(), (4, b.reference_from_pixel.as_entire_binding())],
            ),
            downsample_observed: bind_numbered(
                gpu,
                &self.downsample_observed,
                &[p(), (5, b.observed_from_pixel.as_entire_binding())],
            ),
            gradients: bind_numbered(
                gpu,
                &self.gradients,
                &[
                    p(),
                    (5, b.observed_from_pixel.as_entire_binding()),
                    (6, b.observed_gradient_from_pixel.as_entire_binding()),
                ],
            ),
        }
    }

    /// Level 0 from the render and the frame (`pixels` = level 0's).
    pub fn dispatch_base(
        &self,
        pass: &mut wgpu::ComputePass,
        g: &OdometryPyramidGroups,
        pixels: u32,
    ) {
        dispatch(pass, &self.base, &g.base, pixels.div_ceil(WORKGROUP_SIZE));
    }

    /// This level (of `pixels`) from the finer one, both images.
    pub fn dispatch_downsample(
        &self,
        pass: &mut wgpu::ComputePass,
        g: &OdometryPyramidGroups,
        pixels: u32,
    ) {
        let groups = pixels.div_ceil(WORKGROUP_SIZE);
        dispatch(
            pass,
            &self.downsample_reference,
            &g.downsample_reference,
            groups,
        );
        dispatch(
            pass,
            &self.downsample_observed,
            &g.downsample_observed,
            groups,
        );
    }

    /// The observed intensity gradients of this level (of `pixels`).
    pub fn dispatch_gradients(
        &self,
        pass: &mut wgpu::ComputePass,
        g: &OdometryPyramidGroups,
        pixels: u32,
    ) {
        dispatch(
            pass,
            &self.gradients,
            &g.gradients,
            pixels.div_ceil(WORKGROUP_SIZE),
        );
    }
}
