//! One view's frozen geometry: what the semantic kernels read of a full-resolution render,
//! copied out so that later renders do not overwrite it.

use crate::gpu::GpuError;
use crate::kernels::buffers::storage;
use crate::kernels::gaussians::GpuGaussians;
use crate::kernels::layout::Splat;
use crate::kernels::semantic_rasterize::FrozenBindings;
use crate::renderer::Renderer;
use crate::scene::{Camera, RenderOptions};

/// One view's frozen geometry, captured from a full-resolution render.
pub struct FrozenView {
    /// Image width of the captured render.
    pub width: u32,
    /// Its height.
    pub height: u32,
    /// Tiles per row of its tile grid.
    pub tiles_x: u32,
    /// Tile side in pixels.
    pub tile_size: u32,
    /// Gaussians the view was captured with (the field must have as many).
    pub num_gaussians: u32,
    /// Length of its tile-sorted Gaussian list.
    pub intersections: u32,
    pub(crate) splats: wgpu::Buffer,
    pub(crate) isect_range_from_tile: wgpu::Buffer,
    pub(crate) gaussian_from_isect: wgpu::Buffer,
    pub(crate) last_isect_from_pixel: wgpu::Buffer,
}

impl FrozenView {
    /// Renders `g` from `cam` at full resolution with `renderer` (not GPU-driven: the list
    /// must be exactly sized) and keeps copies of what the semantic kernels read.
    pub fn capture(
        renderer: &mut Renderer,
        g: &GpuGaussians,
        cam: &Camera,
    ) -> Result<FrozenView, GpuError> {
        if renderer.gpu_driven_capacity().is_some() {
            return Err(GpuError::Input(
                "a frozen view needs an exactly sized render (not GPU-driven)".into(),
            ));
        }
        renderer.render_gpu(g, cam, &RenderOptions::default())?;
        let gpu = renderer.gpu.clone();
        let parts = renderer.frozen_parts();
        let p = parts.params;
        let sizes = [
            u64::from(g.len) * std::mem::size_of::<Splat>() as u64,
            u64::from(p.tiles_x * p.tiles_y) * 8,
            u64::from(parts.stats.intersections) * 4,
            u64::from(p.width * p.height) * 4,
        ];
        let srcs = [
            parts.splats,
            parts.isect_range_from_tile,
            parts.gaussian_from_isect,
            parts.last_isect_from_pixel,
        ];
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        let copies: Vec<wgpu::Buffer> = srcs
            .iter()
            .zip(sizes)
            .map(|(src, size)| {
                let dst = storage(&gpu, "frozen view", size);
                if size > 0 {
                    enc.copy_buffer_to_buffer(src, 0, &dst, 0, size);
                }
                dst
            })
            .collect();
        gpu.submit([enc.finish()]);
        let [splats, ranges, list, last]: [wgpu::Buffer; 4] = copies
            .try_into()
            .map_err(|_| GpuError::Input("frozen view copies".into()))?;
        Ok(FrozenView {
            width: p.width,
            height: p.height,
            tiles_x: p.tiles_x,
            tile_size: p.tile_size,
            num_gaussians: g.len,
            intersections: parts.stats.intersections,
            splats,
            isect_range_from_tile: ranges,
            gaussian_from_isect: list,
            last_isect_from_pixel: last,
        })
    }

    /// GPU memory the view holds, in bytes.
    pub fn bytes(&self) -> u64 {
        self.splats.size()
            + self.isect_range_from_tile.size()
            + self.gaussian_from_isect.size()
            + self.last_isect_from_pixel.size()
    }

    pub(super) fn bindings<'a>(&'a self, params: wgpu::BindingResource<'a>) -> FrozenBindings<'a> {
        FrozenBindings {
            params,
            isect_range_from_tile: &self.isect_range_from_tile,
            gaussian_from_isect: &self.gaussian_from_isect,
            splats: &self.splats,
            last_isect_from_pixel: &self.last_isect_from_pixel,
        }
    }
}
