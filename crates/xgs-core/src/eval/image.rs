//! Image metrics for rendered views: PSNR (optionally masked) and SSIM.
//!
//! SSIM is the definition of Wang et al. 2004 as scikit-image computes it with
//! `gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=1,
//! channel_axis=-1`: an 11×11 Gaussian window (σ = 1.5, truncated at 3.5σ, weights normalised),
//! K1 = 0.01, K2 = 0.03, population (co)variances, per channel, averaged over R, G, B.
//! Borders: skimage filters with reflect padding but then averages only the pixels whose window
//! lies entirely inside the image (it crops 5 pixels on each side), so the padding never
//! reaches the mean; we therefore compute exactly those "valid" pixels and no padding at all.
//! Images must be at least 11×11. (The PyTorch SSIM in the 3DGS code pads with zeros and
//! averages every pixel, which gives slightly different numbers near the borders.)

use crate::{Error, Result};

/// Window radius: `int(3.5·1.5 + 0.5)`, as in scipy.ndimage.
const RADIUS: usize = 5;
const SIGMA: f64 = 1.5;
const C1: f64 = 0.01 * 0.01;
const C2: f64 = 0.03 * 0.03;

fn check_sizes(a: &[[f32; 3]], b: &[[f32; 3]], width: u32, height: u32) -> Result<usize> {
    let n = width as usize * height as usize;
    if a.len() != n || b.len() != n {
        return Err(Error::Config(format!(
            "image metric: {width}×{height} needs {n} pixels, got {} and {}",
            a.len(),
            b.len()
        )));
    }
    if n == 0 {
        return Err(Error::Config("image metric: empty image".into()));
    }
    Ok(n)
}

fn check_mask(metric: &str, mask: Option<&[bool]>, n: usize) -> Result<()> {
    match mask {
        Some(m) if m.len() != n => Err(Error::Config(format!(
            "{metric}: mask has {} entries, image {n} pixels",
            m.len()
        ))),
        _ => Ok(()),
    }
}

/// Peak signal-to-noise ratio in dB for images in [0, 1] (data range 1), over the pixels where
/// `mask` is true (all pixels without a mask). Identical images give `+∞`.
pub fn psnr(
    a: &[[f32; 3]],
    b: &[[f32; 3]],
    width: u32,
    height: u32,
    mask: Option<&[bool]>,
) -> Result<f64> {
    let n = check_sizes(a, b, width, height)?;
    check_mask("psnr", mask, n)?;
    let mut sse = 0.0f64;
    let mut count = 0usize;
    for (i, (pa, pb)) in a.iter().zip(b).enumerate() {
        if mask.is_some_and(|m| !m[i]) {
            continue;
        }
        for c in 0..3 {
            let d = pa[c] as f64 - pb[c] as f64;
            sse += d * d;
        }
        count += 3;
    }
    if count == 0 {
        return Err(Error::Config("psnr: the mask selects no pixel".into()));
    }
    let mse = sse / count as f64;
    if !mse.is_finite() {
        return Err(Error::Config("psnr: non-finite pixel values".into()));
    }
    Ok(10.0 * (1.0 / mse).log10())
}

/// The mean of per-image PSNRs, with images rendered exactly (`+∞`: zero error) left out of
/// the mean and counted instead: one exact image would make any mean infinite, and counting it
/// as 0 dB (or a cap) would invent a number. Returns `(mean over finite values, exact count)`;
/// the mean is `None` when no value is finite. NaN values are an error (they are a bug).
pub fn mean_psnr(values: &[f64]) -> Result<(Option<f64>, usize)> {
    if values.iter().any(|v| v.is_nan() || *v == f64::NEG_INFINITY) {
        return Err(Error::Config(format!(
            "mean PSNR: invalid value in {values:?}"
        )));
    }
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let exact = values.len() - finite.len();
    let mean = (!finite.is_empty()).then(|| finite.iter().sum::<f64>() / finite.len() as f64);
    Ok((mean, exact))
}

fn gaussian_window() -> [f64; 2 * RADIUS + 1] {
    let mut w = [0.0; 2 * RADIUS + 1];
    for (i, wi) in w.iter_mut().enumerate() {
        let x = i as f64 - RADIUS as f64;
        *wi = (-0.5 * x * x / (SIGMA * SIGMA)).exp();
    }
    let s: f64 = w.iter().sum();
    w.map(|v| v / s)
}

/// Mean SSIM of two RGB images in [0, 1], averaged over the three channels (see the module
/// comment for the exact definition and border handling).
pub fn ssim(a: &[[f32; 3]], b: &[[f32; 3]], width: u32, height: u32) -> Result<f64> {
    ssim_masked(a, b, width, height, None)
}

/// [`ssim`] over the windows that lie entirely in `mask`'s pixels (as the unmasked mean keeps
/// only the windows entirely inside the image), so a masked-out border never enters a window.
/// No such window is an error.
pub fn ssim_masked(
    a: &[[f32; 3]],
    b: &[[f32; 3]],
    width: u32,
    height: u32,
    mask: Option<&[bool]>,
) -> Result<f64> {
    let n = check_sizes(a, b, width, height)?;
    let (w, h) = (width as usize, height as usize);
    if w < 2 * RADIUS + 1 || h < 2 * RADIUS + 1 {
        return Err(Error::Config(format!(
            "ssim: image {w}×{h} is smaller than the 11×11 window"
        )));
    }
    check_mask("ssim", mask, n)?;
    let inside = mask.map(|m| windows_inside(m, w, h));
    if inside
        .as_ref()
        .is_some_and(|v| !v.iter().any(|&inside| inside))
    {
        return Err(Error::Config(
            "ssim: no 11×11 window lies entirely in the mask".into(),
        ));
    }
    let total = fused_ssim_sums(a, b, w, h, inside.as_deref());
    let count = inside
        .as_ref()
        .map_or((w - 2 * RADIUS) * (h - 2 * RADIUS), |v| {
            v.iter().filter(|&&i| i).count()
        });
    let s = total / (3 * count) as f64;
    if !s.is_finite() {
        return Err(Error::Config("ssim: non-finite pixel values".into()));
    }
    Ok(s)
}

/// Moments per pixel the SSIM filters: x, y, x², y², xy for each of R, G, B.
const MOMENTS: usize = 15;

/// The sum over the valid windows (those `inside`, when given) and the three channels of the
/// SSIM map: every moment filtered in one horizontal pass per row, then a vertical pass over
/// a ring of the last 11 rows, never a full-size intermediate. Sums in the same order as
/// the per-channel, per-moment definition (`ssim_reference` in the tests), so the two agree
/// to rounding.
fn fused_ssim_sums(
    a: &[[f32; 3]],
    b: &[[f32; 3]],
    w: usize,
    h: usize,
    inside: Option<&[bool]>,
) -> f64 {
    let k = gaussian_window();
    let d = 2 * RADIUS + 1;
    let ow = w - 2 * RADIUS;
    let mut moments = vec![[0.0f64; MOMENTS]; w];
    // ring[r] holds row (y mod d)'s horizontally filtered moments.
    let mut ring = vec![[0.0f64; MOMENTS]; ow * d];
    let mut total = 0.0;
    for y in 0..h {
        let (ra, rb) = (&a[y * w..(y + 1) * w], &b[y * w..(y + 1) * w]);
        for (m, (pa, pb)) in moments.iter_mut().zip(ra.iter().zip(rb)) {
            for c in 0..3 {
                let (x, v) = (f64::from(pa[c]), f64::from(pb[c]));
                m[5 * c..5 * c + 5].copy_from_slice(&[x, v, x * x, v * v, x * v]);
            }
        }
        let row = &mut ring[(y % d) * ow..(y % d + 1) * ow];
        for (x, out) in row.iter_mut().enumerate() {
            let mut acc = [0.0f64; MOMENTS];
            for (kj, m) in k.iter().zip(&moments[x..x + d]) {
                for (a, v) in acc.iter_mut().zip(m) {
                    *a += kj * v;
                }
            }
            *out = acc;
        }
        if y + 1 < d {
            continue;
        }
        let oy = y + 1 - d;
        for x in 0..ow {
            if inside.is_some_and(|v| !v[oy * ow + x]) {
                continue;
            }
            let mut acc = [0.0f64; MOMENTS];
            for (j, kj) in k.iter().enumerate() {
                let m = &ring[((oy + j) % d) * ow + x];
                for (a, v) in acc.iter_mut().zip(m) {
                    *a += kj * v;
                }
            }
            for c in 0..3 {
                let [ux, uy, uxx, uyy, uxy] = [0, 1, 2, 3, 4].map(|i| acc[5 * c + i]);
                let vx = uxx - ux * ux;
                let vy = uyy - uy * uy;
                let vxy = uxy - ux * uy;
                let num = (2.0 * ux * uy + C1) * (2.0 * vxy + C2);
                let den = (ux * ux + uy * uy + C1) * (vx + vy + C2);
                total += num / den;
            }
        }
    }
    total
}

/// For each window of `filter_valid`'s output grid: are all its 11×11 pixels in `mask`?
/// (A summed-area table of the masked-out pixels.)
fn windows_inside(mask: &[bool], w: usize, h: usize) -> Vec<bool> {
    let mut sat = vec![0u32; (w + 1) * (h + 1)];
    for y in 0..h {
        for x in 0..w {
            let out = u32::from(!mask[y * w + x]);
            sat[(y + 1) * (w + 1) + x + 1] =
                out + sat[y * (w + 1) + x + 1] + sat[(y + 1) * (w + 1) + x] - sat[y * (w + 1) + x];
        }
    }
    let d = 2 * RADIUS + 1;
    let (ow, oh) = (w - 2 * RADIUS, h - 2 * RADIUS);
    let at = |x: usize, y: usize| sat[y * (w + 1) + x];
    (0..oh)
        .flat_map(|y| (0..ow).map(move |x| (x, y)))
        .map(|(x, y)| at(x + d, y + d) + at(x, y) - at(x + d, y) - at(x, y + d) == 0)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The two test images, by formula (f64, then stored as f32), mirrored in Python below.
    fn images(w: usize, h: usize) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
        let mut a = Vec::new();
        let mut b = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let (xf, yf) = (x as f64, y as f64);
                let pa: [f32; 3] = std::array::from_fn(|c| {
                    let c = c as f64;
                    (0.5 + 0.45 * (0.31 * xf + 0.17 * yf + c).sin()) as f32
                });
                let pb: [f32; 3] = std::array::from_fn(|c| {
                    let c = c as f64;
                    let v = 0.5
                        + 0.45 * (0.31 * xf + 0.17 * yf + c).sin()
                        + 0.2 * (0.05 * xf * yf + 2.0 * c).cos()
                        - 0.1;
                    v.clamp(0.0, 1.0) as f32
                });
                a.push(pa);
                b.push(pb);
            }
        }
        (a, b)
    }

    /// Reference values from scikit-image 0.26.0 (numpy 2.4.6), on the same images:
    /// ```python
    /// import numpy as np
    /// from skimage.metrics import structural_similarity, peak_signal_noise_ratio
    /// w, h = 40, 32
    /// y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    /// a = np.stack([0.5 + 0.45*np.sin(0.31*x + 0.17*y + c) for c in range(3)], -1)
    /// b = np.stack([np.clip(0.5 + 0.45*np.sin(0.31*x + 0.17*y + c)
    ///               + 0.2*np.cos(0.05*x*y + 2.0*c) - 0.1, 0, 1) for c in range(3)], -1)
    /// a = a.astype(np.float32).astype(np.float64); b = b.astype(np.float32).astype(np.float64)
    /// structural_similarity(a, b, gaussian_weights=True, sigma=1.5,
    ///     use_sample_covariance=False, data_range=1.0, channel_axis=-1)
    /// peak_signal_noise_ratio(a, b, data_range=1.0)
    /// ```
    /// Separable Gaussian filter evaluated only where the window fits: output is
    /// `(w − 10) × (h − 10)`.
    fn filter_valid(img: &[f64], w: usize, h: usize, k: &[f64]) -> Vec<f64> {
        let ow = w - 2 * RADIUS;
        let oh = h - 2 * RADIUS;
        let mut tmp = vec![0.0; ow * h];
        for y in 0..h {
            let row = &img[y * w..(y + 1) * w];
            for x in 0..ow {
                tmp[y * ow + x] = k.iter().zip(&row[x..x + k.len()]).map(|(a, b)| a * b).sum();
            }
        }
        let mut out = vec![0.0; ow * oh];
        for y in 0..oh {
            for x in 0..ow {
                out[y * ow + x] = k
                    .iter()
                    .enumerate()
                    .map(|(j, kj)| kj * tmp[(y + j) * ow + x])
                    .sum();
            }
        }
        out
    }

    /// The definition, channel by channel and moment by moment through full-size filtered
    /// images (what `fused_ssim_sums` computes in one pass): SSIM before the fused pass.
    fn ssim_reference(
        a: &[[f32; 3]],
        b: &[[f32; 3]],
        w: usize,
        h: usize,
        mask: Option<&[bool]>,
    ) -> f64 {
        let inside = mask.map(|m| windows_inside(m, w, h));
        let k = gaussian_window();
        let mut total = 0.0;
        for c in 0..3 {
            let x: Vec<f64> = a.iter().map(|p| p[c] as f64).collect();
            let y: Vec<f64> = b.iter().map(|p| p[c] as f64).collect();
            let xx: Vec<f64> = x.iter().map(|v| v * v).collect();
            let yy: Vec<f64> = y.iter().map(|v| v * v).collect();
            let xy: Vec<f64> = x.iter().zip(&y).map(|(p, q)| p * q).collect();
            let [ux, uy, uxx, uyy, uxy] =
                [&x, &y, &xx, &yy, &xy].map(|m| filter_valid(m, w, h, &k));
            let (mut sum, mut count) = (0.0, 0usize);
            for i in 0..ux.len() {
                if inside.as_ref().is_some_and(|v| !v[i]) {
                    continue;
                }
                let vx = uxx[i] - ux[i] * ux[i];
                let vy = uyy[i] - uy[i] * uy[i];
                let vxy = uxy[i] - ux[i] * uy[i];
                let num = (2.0 * ux[i] * uy[i] + C1) * (2.0 * vxy + C2);
                let den = (ux[i] * ux[i] + uy[i] * uy[i] + C1) * (vx + vy + C2);
                sum += num / den;
                count += 1;
            }
            total += sum / count as f64;
        }
        total / 3.0
    }

    #[test]
    fn the_fused_pass_matches_the_definition_on_random_images() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for &(w, h) in &[(11usize, 11usize), (23, 17), (64, 48)] {
            let img = |rng: &mut rand::rngs::StdRng| -> Vec<[f32; 3]> {
                (0..w * h)
                    .map(|_| std::array::from_fn(|_| rng.random::<f32>()))
                    .collect()
            };
            let (a, b) = (img(&mut rng), img(&mut rng));
            // A mask with a hole and a masked-out border column.
            let mask: Vec<bool> = (0..w * h)
                .map(|i| i % w != 0 && i != (h / 2) * w + w / 2)
                .collect();
            for m in [None, Some(&mask[..])] {
                if w < 16 && m.is_some() {
                    continue;
                }
                let fast = ssim_masked(&a, &b, w as u32, h as u32, m).unwrap();
                let slow = ssim_reference(&a, &b, w, h, m);
                // Both sum the same products in f64; only the order of the final sums differs.
                assert!(
                    (fast - slow).abs() < 1e-12,
                    "{w}×{h} mask {}: {fast} vs {slow}",
                    m.is_some()
                );
            }
        }
    }

    #[test]
    fn matches_scikit_image() {
        let (a, b) = images(40, 32);
        let s = ssim(&a, &b, 40, 32).unwrap();
        let p = psnr(&a, &b, 40, 32, None).unwrap();
        assert!((s - SKIMAGE_SSIM).abs() < 1e-5, "ssim {s}");
        assert!((p - SKIMAGE_PSNR).abs() < 1e-5, "psnr {p}");
    }
    const SKIMAGE_SSIM: f64 = 0.6686337382026876;
    const SKIMAGE_PSNR: f64 = 16.22650107694319;

    #[test]
    fn identical_and_masked() {
        let (a, b) = images(20, 16);
        assert!((ssim(&a, &a, 20, 16).unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(psnr(&a, &a, 20, 16, None).unwrap(), f64::INFINITY);
        // A mask that keeps only the first row equals PSNR of that row alone.
        let mask: Vec<bool> = (0..20 * 16).map(|i| i < 20).collect();
        let masked = psnr(&a, &b, 20, 16, Some(&mask)).unwrap();
        let row = psnr(&a[..20], &b[..20], 20, 1, None).unwrap();
        assert!((masked - row).abs() < 1e-12);
        // Pixels outside the mask do not matter.
        let mut c = b.clone();
        c[100] = [1.0, 0.0, 1.0];
        assert_eq!(psnr(&a, &c, 20, 16, Some(&mask)).unwrap(), masked);
    }

    #[test]
    fn mean_psnr_leaves_exact_images_out_and_counts_them() {
        assert_eq!(mean_psnr(&[20.0, 30.0]).unwrap(), (Some(25.0), 0));
        assert_eq!(
            mean_psnr(&[20.0, f64::INFINITY, 30.0]).unwrap(),
            (Some(25.0), 1)
        );
        assert_eq!(mean_psnr(&[f64::INFINITY]).unwrap(), (None, 1));
        assert_eq!(mean_psnr(&[]).unwrap(), (None, 0));
        assert!(mean_psnr(&[f64::NAN, 20.0]).is_err());
    }

    #[test]
    fn bad_sizes_error() {
        let (a, b) = images(20, 16);
        assert!(psnr(&a, &b[1..], 20, 16, None).is_err());
        assert!(psnr(&a, &b, 20, 16, Some(&[true; 3])).is_err());
        assert!(psnr(&a, &b, 20, 16, Some(&vec![false; 320])).is_err());
        assert!(ssim(&a[..100], &b[..100], 10, 10).is_err());
        assert!(ssim(&a, &b, 20, 15).is_err());
        assert!(psnr(&[], &[], 0, 0, None).is_err());
    }

    #[test]
    fn masked_ssim_is_the_ssim_of_the_windows_inside_the_mask() {
        let (w, h) = (40usize, 32usize);
        let (a, b) = images(w, h);
        assert_eq!(
            ssim_masked(&a, &b, w as u32, h as u32, Some(&vec![true; w * h])).unwrap(),
            ssim(&a, &b, w as u32, h as u32).unwrap()
        );
        // Masking the first 6 columns keeps exactly the windows of the image cropped there.
        let mask: Vec<bool> = (0..w * h).map(|i| i % w >= 6).collect();
        let crop = |img: &[[f32; 3]]| -> Vec<[f32; 3]> {
            (0..w * h).filter(|i| i % w >= 6).map(|i| img[i]).collect()
        };
        let masked = ssim_masked(&a, &b, w as u32, h as u32, Some(&mask)).unwrap();
        let cropped = ssim(&crop(&a), &crop(&b), (w - 6) as u32, h as u32).unwrap();
        assert!((masked - cropped).abs() < 1e-12, "{masked} vs {cropped}");
        // A scattered hole removes the windows over it only.
        let mut holed = vec![true; w * h];
        holed[16 * w + 20] = false;
        let s = ssim_masked(&a, &b, w as u32, h as u32, Some(&holed)).unwrap();
        assert!(s.is_finite() && s != ssim(&a, &b, w as u32, h as u32).unwrap());
        // No window inside, or a mask of the wrong size: errors, not NaN.
        let none: Vec<bool> = (0..w * h).map(|i| i % 9 != 0).collect();
        assert!(ssim_masked(&a, &b, w as u32, h as u32, Some(&none)).is_err());
        assert!(ssim_masked(&a, &b, w as u32, h as u32, Some(&mask[1..])).is_err());
    }
}
