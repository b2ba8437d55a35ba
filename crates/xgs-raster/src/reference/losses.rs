//! Reference of the loss kernels: each returns the loss value and dL/d(rendered image).
//!
//! Conventions: images are row-major, pixel-major; masks are evaluated, never differentiated;
//! a loss with no valid pixel is 0 with a zero gradient. `|x|` has gradient `sign(x)`
//! (0 at 0).
//!
//! `l1_depth` and `feature_loss` here average over the valid pixels; the GPU kernels divide by
//! the constant pixel count instead (no extra reduction pass), and their references are
//! [`super::loss_rgbd`] and [`super::loss_features`].

pub use crate::kernels::loss_features::FeatureLossWeights;

/// Inputs whose sizes disagree.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{what}: {got} entries, expected {want}")]
pub struct SizeError {
    /// Which input.
    pub what: &'static str,
    /// Its length.
    pub got: usize,
    /// The length it must have.
    pub want: usize,
}

pub(crate) fn check(what: &'static str, got: usize, want: usize) -> Result<(), SizeError> {
    if got == want {
        Ok(())
    } else {
        Err(SizeError { what, got, want })
    }
}

pub(crate) fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

fn weight_at(weight: Option<&[f64]>, p: usize) -> f64 {
    weight.map_or(1.0, |w| w[p])
}

/// `L = 1/(3N) Σ_p w_p Σ_c |r_pc − t_pc|` (mean over pixels and channels, as 3DGS's
/// `l1_loss`), with an optional per-pixel weight `w` (default 1).
pub fn l1_rgb(
    rgb: &[[f64; 3]],
    target: &[[f64; 3]],
    weight: Option<&[f64]>,
) -> Result<(f64, Vec<[f64; 3]>), SizeError> {
    let n = rgb.len();
    check("L1 target", target.len(), n)?;
    if let Some(w) = weight {
        check("L1 weight", w.len(), n)?;
    }
    let scale = 1.0 / (3 * n.max(1)) as f64;
    let mut value = 0.0;
    let mut grad = vec![[0.0; 3]; n];
    for p in 0..n {
        let w = weight_at(weight, p);
        for c in 0..3 {
            let d = rgb[p][c] - target[p][c];
            value += w * d.abs() * scale;
            grad[p][c] = w * sign(d) * scale;
        }
    }
    Ok((value, grad))
}

/// Masked depth L1: the mean of `w_p |d_p − t_p|` over valid pixels, those with a valid
/// target (`t > 0`, finite) whose rendered alpha exceeds `alpha_threshold`.
pub fn l1_depth(
    depth: &[f64],
    target: &[f64],
    alpha: &[f64],
    alpha_threshold: f64,
    weight: Option<&[f64]>,
) -> Result<(f64, Vec<f64>), SizeError> {
    let n = depth.len();
    check("depth target", target.len(), n)?;
    check("depth alpha", alpha.len(), n)?;
    if let Some(w) = weight {
        check("depth weight", w.len(), n)?;
    }
    let valid: Vec<bool> = (0..n)
        .map(|p| target[p] > 0.0 && target[p].is_finite() && alpha[p] > alpha_threshold)
        .collect();
    let count = valid.iter().filter(|&&v| v).count();
    let mut grad = vec![0.0; n];
    if count == 0 {
        return Ok((0.0, grad));
    }
    let scale = 1.0 / count as f64;
    let mut value = 0.0;
    for p in (0..n).filter(|&p| valid[p]) {
        let w = weight_at(weight, p);
        let d = depth[p] - target[p];
        value += w * d.abs() * scale;
        grad[p] = w * sign(d) * scale;
    }
    Ok((value, grad))
}

/// Norms below this are clamped (as torch's `cosine_similarity`).
pub const COS_EPS: f64 = 1e-8;

/// Feature loss: the mean over valid pixels of
/// `cosine·(1 − cos(f, t)) + l1·(1/C) Σ_c |f_c − t_c|`, with
/// `cos(f, t) = f·t / (max(|f|, ε) max(|t|, ε))`.
pub fn feature_loss(
    features: &[f64],
    target: &[f64],
    valid: &[bool],
    channels: usize,
    weights: FeatureLossWeights,
) -> Result<(f64, Vec<f64>), SizeError> {
    let n = valid.len();
    check("feature render", features.len(), n * channels)?;
    check("feature target", target.len(), n * channels)?;
    let count = valid.iter().filter(|&&v| v).count();
    let mut grad = vec![0.0; n * channels];
    if count == 0 || channels == 0 {
        return Ok((0.0, grad));
    }
    let scale = 1.0 / count as f64;
    let mut value = 0.0;
    for p in (0..n).filter(|&p| valid[p]) {
        let span = p * channels..(p + 1) * channels;
        value += feature_pixel(
            &features[span.clone()],
            &target[span.clone()],
            weights,
            scale,
            &mut grad[span],
        );
    }
    Ok((value, grad))
}

/// One pixel's feature term times `scale`: returns its value and writes its gradient.
pub(crate) fn feature_pixel(
    f: &[f64],
    t: &[f64],
    weights: FeatureLossWeights,
    scale: f64,
    grad: &mut [f64],
) -> f64 {
    let channels = f.len();
    let nf_raw = f.iter().map(|v| v * v).sum::<f64>().sqrt();
    let nf = nf_raw.max(COS_EPS);
    let nt = t.iter().map(|v| v * v).sum::<f64>().sqrt().max(COS_EPS);
    let ft: f64 = f.iter().zip(t).map(|(a, b)| a * b).sum();
    let cos = ft / (nf * nt);
    let mut value = scale * (weights.cosine * (1.0 - cos));
    let inv_c = 1.0 / channels.max(1) as f64;
    for c in 0..channels {
        // d|f|/df = f/|f| only where the norm is not clamped.
        let d_norm = if nf_raw > COS_EPS {
            cos * f[c] / (nf * nf)
        } else {
            0.0
        };
        let d_cos = t[c] / (nf * nt) - d_norm;
        let d = f[c] - t[c];
        value += scale * weights.l1 * inv_c * d.abs();
        grad[c] = scale * (-weights.cosine * d_cos + weights.l1 * inv_c * sign(d));
    }
    value
}

/// SSIM window: 11×11 Gaussian, σ = 1.5 (3DGS's `ssim`), zero padding.
pub const SSIM_WINDOW: usize = 11;
const SSIM_C1: f64 = 0.01 * 0.01;
const SSIM_C2: f64 = 0.03 * 0.03;

fn ssim_kernel() -> [f64; SSIM_WINDOW] {
    let half = (SSIM_WINDOW / 2) as f64;
    let mut k: [f64; SSIM_WINDOW] =
        std::array::from_fn(|i| (-((i as f64 - half).powi(2)) / (2.0 * 1.5 * 1.5)).exp());
    let s: f64 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= s);
    k
}

/// Same-size separable Gaussian filter with zero padding (a symmetric operator, so it is also
/// its own transpose, which the backward uses).
fn blur(img: &[f64], w: usize, h: usize) -> Vec<f64> {
    let k = ssim_kernel();
    let half = SSIM_WINDOW / 2;
    let mut tmp = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            tmp[y * w + x] = (0..SSIM_WINDOW)
                .filter_map(|i| {
                    (x + i)
                        .checked_sub(half)
                        .filter(|&xx| xx < w)
                        .map(|xx| k[i] * img[y * w + xx])
                })
                .sum();
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            out[y * w + x] = (0..SSIM_WINDOW)
                .filter_map(|i| {
                    (y + i)
                        .checked_sub(half)
                        .filter(|&yy| yy < h)
                        .map(|yy| k[i] * tmp[yy * w + x])
                })
                .sum();
        }
    }
    out
}

/// Mean SSIM over pixels and channels of `x` against `y` (`w·h` pixels), and dSSIM/dx.
/// The D-SSIM loss `1 − SSIM` has the negated gradient.
pub fn ssim(
    x: &[[f64; 3]],
    y: &[[f64; 3]],
    w: usize,
    h: usize,
) -> Result<(f64, Vec<[f64; 3]>), SizeError> {
    let n = w * h;
    check("SSIM image", x.len(), n)?;
    check("SSIM target", y.len(), n)?;
    let mut grad = vec![[0.0; 3]; n];
    if n == 0 {
        return Ok((0.0, grad));
    }
    let scale = 1.0 / (3 * n) as f64;
    let mut value = 0.0;
    for c in 0..3 {
        let xc: Vec<f64> = x.iter().map(|p| p[c]).collect();
        let yc: Vec<f64> = y.iter().map(|p| p[c]).collect();
        let prod = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(u, v)| u * v).collect::<Vec<_>>();
        let (m1, m2) = (blur(&xc, w, h), blur(&yc, w, h));
        let e11 = blur(&prod(&xc, &xc), w, h);
        let e22 = blur(&prod(&yc, &yc), w, h);
        let e12 = blur(&prod(&xc, &yc), w, h);
        // Per-pixel dS/d(m1), dS/d(e11), dS/d(e12), pulled back through the blur below.
        let mut g_m1 = vec![0.0; n];
        let mut g_e11 = vec![0.0; n];
        let mut g_e12 = vec![0.0; n];
        for p in 0..n {
            let (a, b) = (m1[p], m2[p]);
            let (s11, s22, s12) = (e11[p] - a * a, e22[p] - b * b, e12[p] - a * b);
            let n1 = 2.0 * a * b + SSIM_C1;
            let n2 = 2.0 * s12 + SSIM_C2;
            let d1 = a * a + b * b + SSIM_C1;
            let d2 = s11 + s22 + SSIM_C2;
            let s = n1 * n2 / (d1 * d2);
            value += s * scale;
            // ∂/∂m1 with s11, s12 depending on m1 too.
            let dn1 = 2.0 * b;
            let dn2 = -2.0 * b;
            let dd1 = 2.0 * a;
            let dd2 = -2.0 * a;
            g_m1[p] =
                scale * ((dn1 * n2 + n1 * dn2) / (d1 * d2) - s * (dd1 * d2 + d1 * dd2) / (d1 * d2));
            g_e11[p] = scale * (-s / d2);
            g_e12[p] = scale * (2.0 * n1 / (d1 * d2));
        }
        let (b_m1, b_e11, b_e12) = (blur(&g_m1, w, h), blur(&g_e11, w, h), blur(&g_e12, w, h));
        for p in 0..n {
            grad[p][c] = b_m1[p] + 2.0 * xc[p] * b_e11[p] + yc[p] * b_e12[p];
        }
    }
    Ok((value, grad))
}
