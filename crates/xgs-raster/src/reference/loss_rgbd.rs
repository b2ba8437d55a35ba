//! Reference of `loss_rgbd`: `λ_rgb·L1(rgb) + λ_depth·L1(depth)` over a compact render of `P`
//! pixels, both normalised by the constant `P` (MonoGS's `.mean()` over all pixels, masked
//! pixels contributing 0), and its gradient dL/d(r, g, b, depth).
//!
//! `L1(rgb) = Σ_p w·mask_rgb·Σ_c |r_c − t_c| / (3P)`, `L1(depth) = Σ_p w·mask_d·|d − t_d| / P`;
//! `mask_d` = target depth > 0 and finite, and rendered alpha `1 − T` > `alpha_threshold`;
//! `mask_rgb` = 1, or `mask_d` with `rgb_uses_depth_mask` (MonoGS's RGB-D tracking loss).
//! Masks are not differentiated; the loss does not depend on alpha (dL/dalpha = 0).

use super::losses::{SizeError, check, sign};
pub use crate::kernels::loss_rgbd::LossRgbdConfig;

/// `(L, dL/d(r, g, b, depth))` of rendered `rgbd` with final transmittance `t` against
/// `target` (r, g, b, depth; depth ≤ 0 invalid), with an optional per-pixel weight.
pub fn loss_rgbd(
    rgbd: &[[f64; 4]],
    t: &[f64],
    target: &[[f64; 4]],
    weight: Option<&[f64]>,
    cfg: &LossRgbdConfig,
) -> Result<(f64, Vec<[f64; 4]>), SizeError> {
    let n = rgbd.len();
    check("loss_rgbd transmittance", t.len(), n)?;
    check("loss_rgbd target", target.len(), n)?;
    if let Some(w) = weight {
        check("loss_rgbd weight", w.len(), n)?;
    }
    let mut grad = vec![[0.0; 4]; n];
    if n == 0 {
        return Ok((0.0, grad));
    }
    let k_rgb = cfg.lambda_rgb / (3 * n) as f64;
    let k_depth = cfg.lambda_depth / n as f64;
    let mut value = 0.0;
    for p in 0..n {
        let w = weight.map_or(1.0, |w| w[p]);
        let td = target[p][3];
        let mask_d = td > 0.0 && td.is_finite() && 1.0 - t[p] > cfg.alpha_threshold;
        let mask_rgb = mask_d || !cfg.rgb_uses_depth_mask;
        if mask_rgb {
            for c in 0..3 {
                let d = rgbd[p][c] - target[p][c];
                value += k_rgb * w * d.abs();
                grad[p][c] = k_rgb * w * sign(d);
            }
        }
        if mask_d {
            let d = rgbd[p][3] - td;
            value += k_depth * w * d.abs();
            grad[p][3] = k_depth * w * sign(d);
        }
    }
    Ok((value, grad))
}
