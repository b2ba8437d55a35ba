//! Reference of the tile rasterizer: bins projected Gaussians into 16×16 tiles of the output
//! grid by their boxes, then blends each pixel front to back (3DGS's compositing, with its
//! 1/255 alpha floor, 0.99 alpha cap and 1e-4 transmittance stop).
//!
//! Binning only prunes: a tile's list holds every Gaussian whose box may reach one of its
//! pixels, and outside the box alpha is below 1/255 anyway, so the result equals blending all
//! visible Gaussians in (depth, index) order.

use super::project::{ALPHA_MIN, Projected};
use super::types::{Camera64, Gaussians64, Render64};
use crate::scene::RenderOptions;

/// Tile edge, in output pixels.
pub const TILE: usize = 16;
/// Per-pixel alpha cap and the transmittance floor, shared with the kernels.
pub use crate::kernels::layout::{ALPHA_MAX, T_MIN};

/// The output pixel grid of a render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Every `stride`-th pixel.
    pub stride: u32,
    /// `(o_h, o_w)`.
    pub offset: [u32; 2],
    /// Compact output width.
    pub width: usize,
    /// Compact output height.
    pub height: usize,
}

impl Grid {
    /// The grid of `opts` on `cam`; its size is [`RenderOptions::output_size`]'s.
    pub fn new(cam: &Camera64, opts: &RenderOptions) -> Grid {
        let s = opts.stride.max(1);
        let width = cam.width.saturating_sub(opts.offset[1]).div_ceil(s) as usize;
        let height = cam.height.saturating_sub(opts.offset[0]).div_ceil(s) as usize;
        Grid {
            stride: s,
            offset: opts.offset,
            width,
            height,
        }
    }

    /// Full-resolution centre of output pixel (row `m`, column `n`).
    pub fn center(&self, m: usize, n: usize) -> [f64; 2] {
        let s = f64::from(self.stride);
        [
            f64::from(self.offset[1]) + n as f64 * s + 0.5,
            f64::from(self.offset[0]) + m as f64 * s + 0.5,
        ]
    }

    /// Output indices `[lo, hi]` along one axis whose centres may lie in `[c − r, c + r]`
    /// (one extra pixel each side, so rounding never drops a pixel); `None` if off-grid.
    fn span(&self, c: f64, r: f64, axis: usize) -> Option<(usize, usize)> {
        let s = f64::from(self.stride);
        let (off, len) = if axis == 0 {
            (f64::from(self.offset[1]), self.width)
        } else {
            (f64::from(self.offset[0]), self.height)
        };
        let lo = ((c - r - off - 0.5) / s).floor() - 1.0;
        let hi = ((c + r - off - 0.5) / s).ceil() + 1.0;
        if len == 0 || hi < 0.0 || lo > (len - 1) as f64 {
            return None;
        }
        Some((lo.max(0.0) as usize, hi.min((len - 1) as f64) as usize))
    }
}

/// Per-tile lists of Gaussian indices, each in (depth, index) order.
#[derive(Clone, Debug, Default)]
pub struct TileBins {
    /// Tile columns.
    pub tiles_x: usize,
    /// Tile rows.
    pub tiles_y: usize,
    /// Row-major over tiles.
    pub lists: Vec<Vec<usize>>,
}

impl TileBins {
    /// The list of the tile holding output pixel (row `m`, column `n`).
    pub fn list(&self, m: usize, n: usize) -> &[usize] {
        self.lists
            .get((m / TILE) * self.tiles_x + n / TILE)
            .map_or(&[], |v| v.as_slice())
    }
}

/// Visible Gaussians sorted by (depth ascending, index ascending).
pub fn depth_order(proj: &[Projected]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..proj.len()).filter(|&i| proj[i].visible).collect();
    order.sort_by(|&i, &j| proj[i].depth.total_cmp(&proj[j].depth).then(i.cmp(&j)));
    order
}

/// Bins visible Gaussians into the tiles their boxes overlap.
pub fn bin(proj: &[Projected], grid: &Grid) -> TileBins {
    let tiles_x = grid.width.div_ceil(TILE);
    let tiles_y = grid.height.div_ceil(TILE);
    let mut lists = vec![Vec::new(); tiles_x * tiles_y];
    for i in depth_order(proj) {
        let p = &proj[i];
        let (Some((n0, n1)), Some((m0, m1))) = (
            grid.span(p.mean2d[0], p.extent[0], 0),
            grid.span(p.mean2d[1], p.extent[1], 1),
        ) else {
            continue;
        };
        for ty in m0 / TILE..=m1 / TILE {
            for tx in n0 / TILE..=n1 / TILE {
                lists[ty * tiles_x + tx].push(i);
            }
        }
    }
    TileBins {
        tiles_x,
        tiles_y,
        lists,
    }
}

/// One Gaussian blended into a pixel.
#[derive(Clone, Copy, Debug)]
pub struct Contribution {
    /// The Gaussian.
    pub index: usize,
    /// Its alpha at the pixel, after the cap.
    pub alpha: f64,
    /// `exp(power)`.
    pub gauss: f64,
    /// Whether `alpha` was capped at [`ALPHA_MAX`] (no gradient then).
    pub capped: bool,
    /// `pixel − mean2d`.
    pub d: [f64; 2],
    /// Transmittance before this Gaussian.
    pub t_before: f64,
}

/// Blends the Gaussians of `list` into the pixel at `px` front to back, calling `visit` per
/// contribution; returns the final transmittance.
pub fn walk_pixel(
    proj: &[Projected],
    list: &[usize],
    px: [f64; 2],
    mut visit: impl FnMut(&Contribution),
) -> f64 {
    let mut t = 1.0;
    for &i in list {
        let p = &proj[i];
        let d = [px[0] - p.mean2d[0], px[1] - p.mean2d[1]];
        let [a, b, c] = p.conic;
        let power = -0.5 * (a * d[0] * d[0] + c * d[1] * d[1]) - b * d[0] * d[1];
        if power > 0.0 {
            continue;
        }
        let gauss = power.exp();
        let raw = p.opacity * gauss;
        let alpha = raw.min(ALPHA_MAX);
        if alpha < ALPHA_MIN {
            continue;
        }
        let next_t = t * (1.0 - alpha);
        if next_t < T_MIN {
            break;
        }
        visit(&Contribution {
            index: i,
            alpha,
            gauss,
            capped: raw > ALPHA_MAX,
            d,
            t_before: t,
        });
        t = next_t;
    }
    t
}

/// Renders projected Gaussians on the grid; `features` are the raw per-Gaussian channels.
pub fn rasterize(
    g: &Gaussians64,
    proj: &[Projected],
    grid: &Grid,
    opts: &RenderOptions,
) -> Render64 {
    let ch = g.channels;
    let npix = grid.width * grid.height;
    let bg = opts.background.map(f64::from);
    let bins = bin(proj, grid);
    let mut out = Render64 {
        width: grid.width as u32,
        height: grid.height as u32,
        rgb: vec![[0.0; 3]; npix],
        depth: vec![0.0; npix],
        alpha: vec![0.0; npix],
        features: vec![0.0; npix * ch],
        final_t: vec![0.0; npix],
        n_contrib: vec![0; npix],
        touched: if opts.count_touched {
            vec![0; g.len()]
        } else {
            Vec::new()
        },
    };
    for m in 0..grid.height {
        for n in 0..grid.width {
            let pix = m * grid.width + n;
            let mut rgb = [0.0; 3];
            let mut depth = 0.0;
            let mut count = 0;
            let feat = &mut out.features[pix * ch..(pix + 1) * ch];
            let touched = &mut out.touched;
            let t = walk_pixel(proj, bins.list(m, n), grid.center(m, n), |c| {
                let p = &proj[c.index];
                let w = c.alpha * c.t_before;
                for k in 0..3 {
                    rgb[k] += w * p.rgb[k];
                }
                depth += w * p.depth;
                for (f, v) in feat
                    .iter_mut()
                    .zip(&g.features[c.index * ch..(c.index + 1) * ch])
                {
                    *f += w * v;
                }
                count += 1;
                if let Some(n) = touched.get_mut(c.index) {
                    *n += 1;
                }
            });
            out.rgb[pix] = [0, 1, 2].map(|k| rgb[k] + t * bg[k]);
            out.depth[pix] = depth;
            out.alpha[pix] = 1.0 - t;
            out.final_t[pix] = t;
            out.n_contrib[pix] = count;
        }
    }
    out
}
