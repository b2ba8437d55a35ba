//! Reference of `shaders/semantic_rasterize.wgsl` and `shaders/semantic_rasterize_backward.wgsl`:
//! blending per-Gaussian weights at the samples of a grid over a frozen view (tile lists and
//! per-pixel last contributors of one full-resolution render), and the backward to the weights
//! alone (the blend weights α·T are constants of the frozen geometry).

use super::project::ALPHA_MIN;
use super::rasterize::ALPHA_MAX;
use crate::gpu::{GpuContext, GpuError};
use crate::kernels::layout::Splat;
pub use crate::semantic::SampleGrid;

/// What a frozen view holds, on the host (f32 splats read as f64).
#[derive(Clone, Debug, Default)]
pub struct FrozenView64 {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Tiles per row.
    pub tiles_x: u32,
    /// Tile side, pixels.
    pub tile_size: u32,
    /// Per Gaussian: centre (x, y) in pixels.
    pub xy: Vec<[f64; 2]>,
    /// Per Gaussian: conic (A, B, C).
    pub conic: Vec<[f64; 3]>,
    /// Per Gaussian: opacity.
    pub opacity: Vec<f64>,
    /// Per tile: its run `[start, end)` of `gaussian_from_isect`.
    pub isect_range_from_tile: Vec<[u32; 2]>,
    /// Gaussians in tile then depth order.
    pub gaussian_from_isect: Vec<u32>,
    /// Per pixel: one past the last intersection blended.
    pub last_isect_from_pixel: Vec<u32>,
}

impl FrozenView64 {
    /// The blend weights `(gaussian, α·T)` of pixel `(u, v)`, front to back.
    pub fn contributions(&self, u: u32, v: u32) -> Vec<(usize, f64)> {
        let tile = (v / self.tile_size + (u / self.tile_size) * self.tiles_x) as usize;
        let start = self.isect_range_from_tile[tile][0] as usize;
        let last = self.last_isect_from_pixel[(u * self.width + v) as usize] as usize;
        let px = [v as f64 + 0.5, u as f64 + 0.5];
        let mut t = 1.0;
        let mut out = Vec::new();
        for i in start..last {
            let g = self.gaussian_from_isect[i] as usize;
            let d = [px[0] - self.xy[g][0], px[1] - self.xy[g][1]];
            let c = self.conic[g];
            let power = -0.5 * (c[0] * d[0] * d[0] + c[2] * d[1] * d[1]) - c[1] * d[0] * d[1];
            if power > 0.0 {
                continue;
            }
            let alpha = (self.opacity[g] * power.exp()).min(ALPHA_MAX);
            if alpha < ALPHA_MIN {
                continue;
            }
            out.push((g, alpha * t));
            t *= 1.0 - alpha;
        }
        out
    }
}

/// Weights (`P×l`, row-major compact grid) blended from per-Gaussian `weights` (`N×l`).
pub fn semantic_rasterize(
    view: &FrozenView64,
    weights: &[f64],
    l: usize,
    grid: SampleGrid,
) -> Vec<f64> {
    let (ow, oh) = grid.size(view.width, view.height);
    let mut out = vec![0.0; (ow * oh) as usize * l];
    for m in 0..oh {
        for n in 0..ow {
            let Some((u, v)) = grid.pixel(m, n, view.width, view.height) else {
                continue;
            };
            let p = (m * ow + n) as usize;
            for (g, w) in view.contributions(u, v) {
                for c in 0..l {
                    out[p * l + c] += w * weights[g * l + c];
                }
            }
        }
    }
    out
}

/// dL/dw_i (`N×l`) from dL/dw(x) per sample (`P×l`).
pub fn semantic_rasterize_backward(
    view: &FrozenView64,
    v_weights_from_sample: &[f64],
    l: usize,
    grid: SampleGrid,
    num_gaussians: usize,
) -> Vec<f64> {
    let (ow, oh) = grid.size(view.width, view.height);
    let mut out = vec![0.0; num_gaussians * l];
    for m in 0..oh {
        for n in 0..ow {
            let Some((u, v)) = grid.pixel(m, n, view.width, view.height) else {
                continue;
            };
            let p = (m * ow + n) as usize;
            for (g, w) in view.contributions(u, v) {
                for c in 0..l {
                    out[g * l + c] += w * v_weights_from_sample[p * l + c];
                }
            }
        }
    }
    out
}

// The GPU view's download lives with the oracle so production code never names a reference
// type.
impl crate::semantic::FrozenView {
    /// The view on the host, for the reference.
    pub fn download(&self, gpu: &GpuContext) -> Result<FrozenView64, GpuError> {
        let n = self.num_gaussians as usize;
        let splats = gpu.read::<Splat>(&self.splats, n)?;
        let tiles = (self.tiles_x * self.height.div_ceil(self.tile_size)) as usize;
        Ok(FrozenView64 {
            width: self.width,
            height: self.height,
            tiles_x: self.tiles_x,
            tile_size: self.tile_size,
            xy: splats
                .iter()
                .map(|s| [s.xy_depth_opacity[0] as f64, s.xy_depth_opacity[1] as f64])
                .collect(),
            conic: splats
                .iter()
                .map(|s| [s.conic[0] as f64, s.conic[1] as f64, s.conic[2] as f64])
                .collect(),
            opacity: splats
                .iter()
                .map(|s| s.xy_depth_opacity[3] as f64)
                .collect(),
            isect_range_from_tile: gpu.read::<[u32; 2]>(&self.isect_range_from_tile, tiles)?,
            gaussian_from_isect: gpu
                .read::<u32>(&self.gaussian_from_isect, self.intersections as usize)?,
            last_isect_from_pixel: gpu.read::<u32>(
                &self.last_isect_from_pixel,
                (self.width * self.height) as usize,
            )?,
        })
    }
}
