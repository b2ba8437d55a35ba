//! Host side of `shaders/densify_stats.wgsl`: after a mapping backward, every Gaussian the
//! render did not cull adds its screen-space mean-gradient norm (NDC units) and one view into
//! a `(sum, views)` pair per Gaussian, which the mapper reads to decide where to densify.

use super::buffers::{check_len, upload};
use super::layout::{DensifyStatsParams, Splat, WORKGROUP_SIZE};
use super::pipeline::{UniformKernel, shader_source};
use crate::gpu::{GpuContext, GpuError};

/// The pipeline of `shaders/densify_stats.wgsl`.
pub struct DensifyStats {
    /// Its pipeline and the uniform of [`DensifyStats::encode`]'s one dispatch, re-filled each
    /// call.
    kernel: UniformKernel,
}

impl DensifyStats {
    /// Compiles the kernel's pipeline.
    pub fn new(gpu: &GpuContext) -> Self {
        DensifyStats {
            kernel: UniformKernel::new(gpu, "densify_stats", shader_source!("densify_stats")),
        }
    }

    /// Records one dispatch over the first `count` Gaussians of a `width × height` render:
    /// `splats` (culling) and `v_splat_from_gaussian` (8 floats each) read, `stats_from_gaussian`
    /// (2 floats each) added to. The uniform lives in this struct's slot: submit `enc` before
    /// the next call.
    #[allow(clippy::too_many_arguments)]
    pub fn encode(
        &mut self,
        gpu: &GpuContext,
        enc: &mut wgpu::CommandEncoder,
        splats: &wgpu::Buffer,
        v_splat_from_gaussian: &wgpu::Buffer,
        stats_from_gaussian: &wgpu::Buffer,
        count: u32,
        (width, height): (u32, u32),
    ) -> Result<(), GpuError> {
        let n = u64::from(count);
        let splat = std::mem::size_of::<Splat>() as u64;
        if splats.size() < n * splat
            || v_splat_from_gaussian.size() < n * 32
            || stats_from_gaussian.size() < n * 8
        {
            return Err(GpuError::Input(format!(
                "densify_stats over {count} Gaussians bound to buffers of {} / {} / {} bytes",
                splats.size(),
                v_splat_from_gaussian.size(),
                stats_from_gaussian.size()
            )));
        }
        if count == 0 {
            return Ok(());
        }
        let params = DensifyStatsParams {
            count,
            half_width: width as f32 / 2.0,
            half_height: height as f32 / 2.0,
            _pad0: 0,
        };
        self.kernel.encode(
            gpu,
            enc,
            &params,
            &[splats, v_splat_from_gaussian, stats_from_gaussian],
            count.div_ceil(WORKGROUP_SIZE),
        );
        Ok(())
    }
}

/// Uploads `splats`, `v_splat_from_gaussian` (8 floats per Gaussian) and `stats`, adds one
/// render's statistics on the GPU and reads `stats` back. For tests and one-off use.
pub fn densify_stats(
    gpu: &GpuContext,
    splats: &[Splat],
    v_splat_from_gaussian: &[[f32; 8]],
    stats: &[[f32; 2]],
    size: (u32, u32),
) -> Result<Vec<[f32; 2]>, GpuError> {
    let n = splats.len();
    check_len("densify_stats v_splat", v_splat_from_gaussian.len(), n)?;
    check_len("densify_stats stats", stats.len(), n)?;
    let count =
        u32::try_from(n).map_err(|_| GpuError::Input(format!("{n} Gaussians: too many")))?;
    let s = upload(gpu, "densify_stats splats", splats);
    let v = upload(gpu, "densify_stats v_splat", v_splat_from_gaussian);
    let out = upload(gpu, "stats_from_gaussian", stats);
    let mut kernel = DensifyStats::new(gpu);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    kernel.encode(gpu, &mut enc, &s, &v, &out, count, size)?;
    gpu.submit([enc.finish()]);
    gpu.read::<[f32; 2]>(&out, n)
}
