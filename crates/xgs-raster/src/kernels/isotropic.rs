//! Host side of `shaders/isotropic.wgsl`: MonoGS's isotropic scale regulariser, whose gradient
//! is added into `v_log_scales` between the rasterizer's backward and Adam (mapping only).
//!
//! Both buffers are vec4-padded (`4·N` floats, as [`crate::GpuGaussians`] and
//! [`crate::GpuGradients`] hold them); the padding lane of the gradient is left untouched.

use super::buffers::{check_len, upload};
use super::layout::{IsotropicParams, WORKGROUP_SIZE};
use super::pipeline::{UniformKernel, bind, dispatch, shader_source};
use crate::gpu::{GpuContext, GpuError};

/// The pipelines of `shaders/isotropic.wgsl`.
pub struct Isotropic {
    /// Its pipeline and the uniform of [`Isotropic::encode`]'s one dispatch, re-filled each
    /// call.
    kernel: UniformKernel,
}

impl Isotropic {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        Isotropic {
            kernel: UniformKernel::new(gpu, "isotropic", shader_source!("isotropic")),
        }
    }

    /// `params`: an [`IsotropicParams`] uniform; `log_scales` read, `v_log_scales` added to.
    pub fn bind(
        &self,
        gpu: &GpuContext,
        params: wgpu::BindingResource,
        log_scales: &wgpu::Buffer,
        v_log_scales: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        bind(
            gpu,
            self.kernel.pipeline(),
            &[
                params,
                log_scales.as_entire_binding(),
                v_log_scales.as_entire_binding(),
            ],
        )
    }

    /// Records the kernel's dispatch into `pass`.
    pub fn dispatch(&self, pass: &mut wgpu::ComputePass, bg: &wgpu::BindGroup, count: u32) {
        dispatch(
            pass,
            self.kernel.pipeline(),
            bg,
            count.div_ceil(WORKGROUP_SIZE),
        );
    }

    /// Records one dispatch adding `weight`'s regulariser gradient over the first `count`
    /// Gaussians into `v_log_scales`, and queues its uniform. The uniform lives in this
    /// struct's own slot, so submit `enc` before the next call. `count = 0` or `weight = 0`
    /// records nothing.
    pub fn encode(
        &mut self,
        gpu: &GpuContext,
        enc: &mut wgpu::CommandEncoder,
        log_scales: &wgpu::Buffer,
        v_log_scales: &wgpu::Buffer,
        count: u32,
        weight: f32,
    ) -> Result<(), GpuError> {
        if !weight.is_finite() || weight < 0.0 {
            return Err(GpuError::Input(format!(
                "isotropic weight {weight}: must be finite and ≥ 0"
            )));
        }
        let need = u64::from(count) * 16;
        if log_scales.size() < need || v_log_scales.size() < need {
            return Err(GpuError::Input(format!(
                "isotropic over {count} Gaussians bound to buffers of {} / {} bytes (need {need})",
                log_scales.size(),
                v_log_scales.size()
            )));
        }
        if count == 0 || weight == 0.0 {
            return Ok(());
        }
        let params = IsotropicParams {
            count,
            weight,
            _pad0: 0,
            _pad1: 0,
        };
        self.kernel.encode(
            gpu,
            enc,
            &params,
            &[log_scales, v_log_scales],
            count.div_ceil(WORKGROUP_SIZE),
        );
        Ok(())
    }
}

/// Uploads vec4-padded `log_scales` and `v_log_scales`, adds the regulariser's gradient on the
/// GPU and reads `v_log_scales` back. For tests and one-off use.
pub fn isotropic(
    gpu: &GpuContext,
    log_scales: &[[f32; 4]],
    v_log_scales: &[[f32; 4]],
    weight: f32,
) -> Result<Vec<[f32; 4]>, GpuError> {
    let n = log_scales.len();
    check_len("isotropic v_log_scales", v_log_scales.len(), n)?;
    let count =
        u32::try_from(n).map_err(|_| GpuError::Input(format!("{n} Gaussians: too many")))?;
    let ls = upload(gpu, "isotropic log_scales", log_scales);
    let v = upload(gpu, "isotropic v_log_scales", v_log_scales);
    let mut kernel = Isotropic::new(gpu);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    kernel.encode(gpu, &mut enc, &ls, &v, count, weight)?;
    gpu.submit([enc.finish()]);
    gpu.read::<[f32; 4]>(&v, n)
}
