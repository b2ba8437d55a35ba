//! What the last render and backward left on the GPU, read back or handed to other kernels.

use super::{FrozenParts, RenderStats, Renderer};
use crate::gpu::GpuError;
use crate::kernels::gaussians::GpuGaussians;
use crate::kernels::layout::Splat;
use crate::scene::RenderOutput;

impl Renderer {
    /// The intersection count of the last render, read back (blocking). In GPU-driven mode a
    /// value above the capacity means intersections were dropped.
    pub fn read_isect_count(&self) -> Result<u32, GpuError> {
        match &self.isect_total {
            Some(b) => Ok(self.gpu.read::<u32>(b, 1)?[0]),
            None => Ok(0),
        }
    }

    /// The last render's intersection count on the GPU (one `u32`), for a copy into a
    /// caller's own readback; `None` before any render.
    pub fn isect_count_buffer(&self) -> Option<&wgpu::Buffer> {
        self.isect_total.as_ref()
    }

    /// GPU times of the last render and of the last backward in milliseconds (the render's
    /// two halves, not the readback gap between them), with one readback, when the adapter
    /// has timestamp queries.
    pub fn last_gpu_times(&self) -> Result<Option<(f64, f64)>, GpuError> {
        let Some((_, _, host)) = &self.timestamps else {
            return Ok(None);
        };
        let t = self.gpu.read::<u64>(host, 6)?;
        let ms = self.gpu.queue.get_timestamp_period() as f64 * 1e-6;
        let fwd = (t[1].wrapping_sub(t[0]) + t[3].wrapping_sub(t[2])) as f64 * ms;
        Ok(Some((fwd, t[5].wrapping_sub(t[4]) as f64 * ms)))
    }

    /// GPU time of the last render in milliseconds (see [`Renderer::last_gpu_times`]).
    pub fn last_gpu_ms(&self) -> Result<Option<f64>, GpuError> {
        Ok(self.last_gpu_times()?.map(|t| t.0))
    }

    /// GPU time of the last backward in milliseconds (see [`Renderer::last_gpu_times`]).
    pub fn last_backward_gpu_ms(&self) -> Result<Option<f64>, GpuError> {
        Ok(self.last_gpu_times()?.map(|t| t.1))
    }

    pub(super) fn read_output(
        &self,
        g: &GpuGaussians,
        touched: bool,
        s: RenderStats,
    ) -> Result<RenderOutput, GpuError> {
        let gpu = &self.gpu;
        let px = (s.out_width * s.out_height) as usize;
        let c = g.channels as usize;
        let fv = g.feature_vec4s() as usize * 4;
        let feature_floats = if c > 0 { px * fv } else { 0 };
        let touched_len = if touched { g.len as usize } else { 0 };
        // One submission and one wait for every output.
        let mut parts = gpu
            .read_buffers(&[
                (self.rgbd_from_pixel.get(), (px * 16) as u64),
                (self.t_from_pixel.get(), (px * 4) as u64),
                (self.count_from_pixel.get(), (px * 4) as u64),
                (self.features_from_pixel.get(), (feature_floats * 4) as u64),
                (self.touched_from_gaussian.get(), (touched_len * 4) as u64),
            ])?
            .into_iter();
        let mut next = || parts.next().unwrap_or_default();
        let rgbd: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec(&next());
        let final_t: Vec<f32> = bytemuck::pod_collect_to_vec(&next());
        let n_contrib: Vec<u32> = bytemuck::pod_collect_to_vec(&next());
        let padded: Vec<f32> = bytemuck::pod_collect_to_vec(&next());
        let touched: Vec<u32> = bytemuck::pod_collect_to_vec(&next());
        let features = (0..if c > 0 { px } else { 0 })
            .flat_map(|p| padded[p * fv..p * fv + c].to_vec())
            .collect();
        Ok(RenderOutput {
            width: s.out_width,
            height: s.out_height,
            rgb: rgbd.iter().map(|v| [v[0], v[1], v[2]]).collect(),
            depth: rgbd.iter().map(|v| v[3]).collect(),
            alpha: final_t.iter().map(|t| 1.0 - t).collect(),
            features,
            final_t,
            n_contrib,
            touched,
        })
    }

    /// Statistics of the last render.
    pub fn last_stats(&self) -> RenderStats {
        self.last
    }

    /// The last render's per-pixel feature channels (vec4-padded) on the GPU, for kernels
    /// that read them in place (the Thinker's pixel relevance).
    pub fn features_buffer(&self) -> &wgpu::Buffer {
        self.features_from_pixel.get()
    }

    /// The last render's per-pixel outputs on the GPU, for kernels that read them in place
    /// (odometry): `(r, g, b, Σ wᵢ zᵢ)` and the final transmittance, per output pixel.
    pub fn output_buffers(&self) -> (&wgpu::Buffer, &wgpu::Buffer) {
        (self.rgbd_from_pixel.get(), self.t_from_pixel.get())
    }

    /// The last render's per-Gaussian touched counts on the GPU (written when it counted
    /// them), for a copy into a caller's own readback.
    pub fn touched_buffer(&self) -> &wgpu::Buffer {
        self.touched_from_gaussian.get()
    }

    /// Colour and alpha of the last render's first `px` pixels.
    pub fn read_rgb_alpha(&self, px: u32) -> Result<(Vec<[f32; 3]>, Vec<f32>), GpuError> {
        let rgbd = self
            .gpu
            .read::<[f32; 4]>(self.rgbd_from_pixel.get(), px as usize)?;
        let t = self.gpu.read::<f32>(self.t_from_pixel.get(), px as usize)?;
        Ok((
            rgbd.iter().map(|v| [v[0], v[1], v[2]]).collect(),
            t.iter().map(|t| 1.0 - t).collect(),
        ))
    }

    /// What a frozen-geometry pass reuses of the last render (`semantic::FrozenView`): splats,
    /// tile ranges, the tile-sorted Gaussian list, per-pixel last contributors, its uniform.
    pub(crate) fn frozen_parts(&self) -> FrozenParts<'_> {
        FrozenParts {
            splats: self.splats.get(),
            isect_range_from_tile: self.isect_range_from_tile.get(),
            gaussian_from_isect: self.gaussian_from_isect[self.isect_idx].get(),
            last_isect_from_pixel: self.last_isect_from_pixel.get(),
            params: self.last_params,
            stats: self.last,
        }
    }

    /// The projection kernel's outputs of the last render, per Gaussian: the splat and its
    /// colour. For tests against the reference and for debugging.
    pub fn read_projection(
        &self,
        g: &GpuGaussians,
    ) -> Result<(Vec<Splat>, Vec<[f32; 4]>), GpuError> {
        let n = g.len as usize;
        Ok((
            self.gpu.read::<Splat>(self.splats.get(), n)?,
            self.gpu.read::<[f32; 4]>(self.rgb_from_gaussian.get(), n)?,
        ))
    }

    /// Each output tile's Gaussians in blending order, as the rasterizer of the last render saw
    /// them (intersections sorted by tile, cut at the tile ranges).
    pub fn read_tile_lists(&self, tiles: usize) -> Result<Vec<Vec<u32>>, GpuError> {
        let m = self.last.intersections as usize;
        let gaussians = self
            .gpu
            .read::<u32>(self.gaussian_from_isect[self.isect_idx].get(), m)?;
        let ranges = self
            .gpu
            .read::<[u32; 2]>(self.isect_range_from_tile.get(), tiles)?;
        Ok(ranges
            .iter()
            .map(|&[a, b]| {
                gaussians
                    .get(a as usize..b as usize)
                    .unwrap_or(&[])
                    .to_vec()
            })
            .collect())
    }
}
