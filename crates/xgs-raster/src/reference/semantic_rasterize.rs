//! Reference of `shaders/semantic_rasterize.wgsl` and `shaders/semantic_rasterize_backward.wgsl`:
//! blending per-Gaussian weights at the samples of a grid over a frozen view (tile lists and
//! per-pixel last contributors of one full-resolution render), and the backward to the weights
//! alone (the blend weights α·T are constants of the frozen geometry).

use super::project::ALPHA_MIN;
use super::rasterize::ALPHA_MAX;

/// What a frozen view holds, on the host (f32 splats read as f64).
#[derive(Clone, Debug, Default)]
pub struct FrozenView64 {
    pub width: u32,
    pub height: u32,
    pub tiles_x: u32,
    pub tile_size: u32,
    /// Per Gaussian: centre (x, y) in pixels, conic (A, B, C), opacity.
    pub xy: Vec<[f64; 2]>,
    pub conic: Vec<[f64; 3]>,
    pub opacity: Vec<f64>,
    pub isect_range_from_tile: Vec<[u32; 2]>,
    pub gaussian_from_isect: Vec<u32>,
    pub last_isect_from_pixel: Vec<u32>,
}

/// A sample grid: stride and offset `(o_y, o_x)`; the compact size is rigid,
/// `⌈H/s⌉ × ⌈W/s⌉`, with samples past the image edge masked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SampleGrid {
    pub stride: u32,
    pub offset: [u32; 2],
}

impl SampleGrid {
    pub fn size(&self, width: u32, height: u32) -> (u32, u32) {
        let s = self.stride.max(1);
        (width.div_ceil(s), height.div_ceil(s))
    }

    /// The full-resolution pixel `(u, v)` of compact sample `(m, n)`, `None` outside.
    pub fn pixel(&self, m: u32, n: u32, width: u32, height: u32) -> Option<(u32, u32)> {
        let u = self.offset[0] + m * self.stride;
        let v = self.offset[1] + n * self.stride;
        (u < height && v < width).then_some((u, v))
    }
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
