//! Reference of the rasterizer's backward: per pixel, the 3DGS back-to-front recurrence
//! (transmittance rebuilt from the forward's `final_t`, colour/depth/features "behind"
//! accumulated), giving dL/d(mean2d, conic, opacity, rgb, depth, features) per Gaussian.
//!
//! With `w_i = α_i T_i`, an output `X = Σ w_i x_i (+ T_final·bg)` has
//! `∂X/∂α_i = T_i (x_i − behind_i) − T_final/(1 − α_i)·bg`, where `behind_i` is what the
//! Gaussians after `i` composite to, seen through `i`; `alpha = 1 − T_final` has
//! `∂/∂α_i = T_final/(1 − α_i)`.

use super::project::Projected;
use super::rasterize::{Contribution, Grid, bin, walk_pixel};
use super::types::{Gaussians64, OutputGrads64, Render64};
use crate::scene::RenderOptions;

/// dL/d(one Gaussian's projection).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ProjectedGrad {
    /// dL/d[`Projected::mean2d`](super::project::Projected::mean2d).
    pub mean2d: [f64; 2],
    /// dL/d(conic).
    pub conic: [f64; 3],
    /// dL/d(opacity).
    pub opacity: f64,
    /// dL/d(colour).
    pub rgb: [f64; 3],
    /// dL/d(depth).
    pub depth: f64,
}

/// Output of [`rasterize_backward`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RasterGrads {
    /// Per Gaussian.
    pub proj: Vec<ProjectedGrad>,
    /// dL/d(raw features), Gaussian-major.
    pub features: Vec<f64>,
}

fn at<const N: usize>(v: &[[f64; N]], i: usize) -> [f64; N] {
    v.get(i).copied().unwrap_or([0.0; N])
}

/// Backward of [`super::rasterize::rasterize`], given its output `fwd` and `dL/d(outputs)`.
pub fn rasterize_backward(
    g: &Gaussians64,
    proj: &[Projected],
    grid: &Grid,
    opts: &RenderOptions,
    fwd: &Render64,
    grads: &OutputGrads64,
) -> RasterGrads {
    let ch = g.channels;
    let bg = opts.background.map(f64::from);
    let bins = bin(proj, grid);
    let mut res = RasterGrads {
        proj: vec![ProjectedGrad::default(); g.len()],
        features: vec![0.0; g.len() * ch],
    };
    let zero_f = vec![0.0; ch];
    let mut contribs: Vec<Contribution> = Vec::new();
    for m in 0..grid.height {
        for n in 0..grid.width {
            let pix = m * grid.width + n;
            let g_rgb = at(&grads.rgb, pix);
            let g_depth = grads.depth.get(pix).copied().unwrap_or(0.0);
            let g_alpha = grads.alpha.get(pix).copied().unwrap_or(0.0);
            let g_feat = grads
                .features
                .get(pix * ch..(pix + 1) * ch)
                .unwrap_or(&zero_f);
            contribs.clear();
            walk_pixel(proj, bins.list(m, n), grid.center(m, n), |c| {
                contribs.push(*c)
            });
            let t_final = fwd.final_t.get(pix).copied().unwrap_or(1.0);
            let g_bg: f64 = (0..3).map(|k| bg[k] * g_rgb[k]).sum();

            let mut t = t_final;
            let mut behind_rgb = [0.0; 3];
            let mut behind_depth = 0.0;
            let mut behind_feat = vec![0.0; ch];
            let (mut last_alpha, mut last) = (0.0, None::<usize>);
            for c in contribs.iter().rev() {
                let i = c.index;
                let p = &proj[i];
                t /= 1.0 - c.alpha;
                let w = c.alpha * t;
                if let Some(j) = last {
                    let q = &proj[j];
                    for k in 0..3 {
                        behind_rgb[k] = last_alpha * q.rgb[k] + (1.0 - last_alpha) * behind_rgb[k];
                    }
                    behind_depth = last_alpha * q.depth + (1.0 - last_alpha) * behind_depth;
                    let fj = &g.features[j * ch..(j + 1) * ch];
                    for (b, f) in behind_feat.iter_mut().zip(fj) {
                        *b = last_alpha * f + (1.0 - last_alpha) * *b;
                    }
                }
                let gp = &mut res.proj[i];
                let mut g_a = 0.0;
                for k in 0..3 {
                    gp.rgb[k] += w * g_rgb[k];
                    g_a += t * (p.rgb[k] - behind_rgb[k]) * g_rgb[k];
                }
                gp.depth += w * g_depth;
                g_a += t * (p.depth - behind_depth) * g_depth;
                let fi = &g.features[i * ch..(i + 1) * ch];
                let gf = &mut res.features[i * ch..(i + 1) * ch];
                for k in 0..ch {
                    gf[k] += w * g_feat[k];
                    g_a += t * (fi[k] - behind_feat[k]) * g_feat[k];
                }
                g_a += t_final / (1.0 - c.alpha) * (g_alpha - g_bg);

                if !c.capped {
                    // alpha = o·exp(power)
                    gp.opacity += c.gauss * g_a;
                    let g_pow = c.alpha * g_a;
                    let [dx, dy] = c.d;
                    let [ca, cb, cc] = p.conic;
                    gp.conic[0] += -0.5 * dx * dx * g_pow;
                    gp.conic[1] += -dx * dy * g_pow;
                    gp.conic[2] += -0.5 * dy * dy * g_pow;
                    // d = px − mean2d, ∂power/∂d = −(A dx + B dy, B dx + C dy).
                    gp.mean2d[0] += (ca * dx + cb * dy) * g_pow;
                    gp.mean2d[1] += (cb * dx + cc * dy) * g_pow;
                }
                last_alpha = c.alpha;
                last = Some(i);
            }
        }
    }
    res
}
