//! Finite-difference and behaviour tests of the reference losses.
//!
//! L1 terms are non-smooth where rendered equals target: the random images here keep every
//! difference ≥ 1e-3 away from 0 (checked), far beyond the FD step (1e-6). Tolerance:
//! `|analytic − fd| ≤ 1e-6·(1 + |fd|)`.

use super::super::loss_features::loss_features;
use super::super::loss_rgbd::{LossRgbdConfig, loss_rgbd};
use super::super::losses::{FeatureLossWeights, SizeError, feature_loss, l1_depth, l1_rgb, ssim};
use rand::{Rng, SeedableRng, rngs::StdRng};

const H: f64 = 1e-6;

fn close(what: &str, a: f64, fd: f64) {
    assert!(
        (a - fd).abs() <= 1e-6 * (1.0 + fd.abs()),
        "{what}: analytic {a:e} vs fd {fd:e}"
    );
}

/// Random pairs with every element difference at least 1e-3 from 0.
fn pair(rng: &mut StdRng, n: usize) -> (Vec<f64>, Vec<f64>) {
    let a: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..1.0)).collect();
    let b: Vec<f64> = a
        .iter()
        .map(|x| {
            let d: f64 = rng.random_range(0.001..0.5);
            if rng.random_bool(0.5) { x + d } else { x - d }
        })
        .collect();
    (a, b)
}

fn rgb(v: &[f64]) -> Vec<[f64; 3]> {
    v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// FD of `f` at `x` along every coordinate.
fn fd_all(x: &[f64], f: impl Fn(&[f64]) -> f64) -> Vec<f64> {
    (0..x.len())
        .map(|j| {
            let (mut p, mut m) = (x.to_vec(), x.to_vec());
            p[j] += H;
            m[j] -= H;
            (f(&p) - f(&m)) / (2.0 * H)
        })
        .collect()
}

#[test]
fn l1_rgb_value_gradient_and_weights() {
    let mut rng = StdRng::seed_from_u64(1);
    let n = 30;
    let (x, t) = pair(&mut rng, 3 * n);
    let w: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..2.0)).collect();
    let (tr, xr) = (rgb(&t), rgb(&x));
    let (value, grad) = l1_rgb(&xr, &tr, Some(&w)).unwrap();
    let want: f64 = (0..3 * n)
        .map(|j| w[j / 3] * (x[j] - t[j]).abs())
        .sum::<f64>()
        / (3 * n) as f64;
    close("value", value, want);
    let fd = fd_all(&x, |v| l1_rgb(&rgb(v), &tr, Some(&w)).unwrap().0);
    for (j, f) in fd.iter().enumerate() {
        close(&format!("grad {j}"), grad[j / 3][j % 3], *f);
    }
    assert_eq!(
        l1_rgb(&xr, &tr[1..], None).unwrap_err(),
        SizeError {
            what: "L1 target",
            got: n - 1,
            want: n
        }
    );
}

#[test]
fn l1_depth_masks_invalid_targets_and_low_alpha() {
    let mut rng = StdRng::seed_from_u64(2);
    let n = 40;
    let (d, mut t) = pair(&mut rng, n);
    let alpha: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..1.0)).collect();
    for j in (0..n).step_by(5) {
        t[j] = 0.0;
    }
    let thr = 0.3;
    let valid: Vec<bool> = (0..n).map(|j| t[j] > 0.0 && alpha[j] > thr).collect();
    let count = valid.iter().filter(|&&v| v).count();
    assert!(count > 5 && count < n - 5, "mask should cut some pixels");
    let (value, grad) = l1_depth(&d, &t, &alpha, thr, None).unwrap();
    let want: f64 = (0..n)
        .filter(|&j| valid[j])
        .map(|j| (d[j] - t[j]).abs())
        .sum::<f64>()
        / count as f64;
    close("value", value, want);
    let fd = fd_all(&d, |v| l1_depth(v, &t, &alpha, thr, None).unwrap().0);
    for j in 0..n {
        close(&format!("grad {j}"), grad[j], fd[j]);
        if !valid[j] {
            assert_eq!(grad[j], 0.0);
        }
    }
    // Nothing valid: zero loss, zero gradient.
    let (v0, g0) = l1_depth(&d, &vec![0.0; n], &alpha, thr, None).unwrap();
    assert_eq!(v0, 0.0);
    assert!(g0.iter().all(|&g| g == 0.0));
    assert!(l1_depth(&d, &t, &alpha[..3], thr, None).is_err());
}

#[test]
fn feature_loss_matches_finite_differences() {
    let mut rng = StdRng::seed_from_u64(3);
    let (n, ch) = (12, 5);
    let (f, t) = pair(&mut rng, n * ch);
    let f: Vec<f64> = f.iter().map(|v| v - 0.5).collect();
    let t: Vec<f64> = t.iter().map(|v| v - 0.5).collect();
    let valid: Vec<bool> = (0..n).map(|j| j % 4 != 1).collect();
    let w = FeatureLossWeights {
        cosine: 0.7,
        l1: 0.3,
    };
    let (value, grad) = feature_loss(&f, &t, &valid, ch, w).unwrap();
    let mut want = 0.0;
    for p in (0..n).filter(|&p| valid[p]) {
        let (a, b) = (&f[p * ch..(p + 1) * ch], &t[p * ch..(p + 1) * ch]);
        let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
        let na = a.iter().map(|x| x * x).sum::<f64>().sqrt();
        let nb = b.iter().map(|x| x * x).sum::<f64>().sqrt();
        let l1: f64 = a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>() / ch as f64;
        want += 0.7 * (1.0 - dot / (na * nb)) + 0.3 * l1;
    }
    close(
        "value",
        value,
        want / valid.iter().filter(|&&v| v).count() as f64,
    );
    let fd = fd_all(&f, |v| feature_loss(v, &t, &valid, ch, w).unwrap().0);
    for j in 0..n * ch {
        close(&format!("grad {j}"), grad[j], fd[j]);
    }
    assert!(
        grad[ch..2 * ch].iter().all(|&g| g == 0.0),
        "masked pixel has gradient"
    );
    // Identical features have zero loss.
    assert!(feature_loss(&t, &t, &valid, ch, w).unwrap().0.abs() < 1e-12);
}

#[test]
fn ssim_value_and_gradient() {
    let mut rng = StdRng::seed_from_u64(4);
    let (w, h) = (13, 11);
    let x: Vec<f64> = (0..w * h * 3).map(|_| rng.random_range(0.0..1.0)).collect();
    let y: Vec<f64> = x
        .iter()
        .map(|v| (v + rng.random_range(-0.3..0.3)).clamp(0.0, 1.0))
        .collect();
    let (yr, xr) = (rgb(&y), rgb(&x));
    let (same, g_same) = ssim(&yr, &yr, w, h).unwrap();
    assert!((same - 1.0).abs() < 1e-12, "SSIM(y, y) = {same}");
    assert!(
        g_same.iter().flatten().all(|g| g.abs() < 1e-9),
        "SSIM is maximal at x = y"
    );
    let (value, grad) = ssim(&xr, &yr, w, h).unwrap();
    assert!(value < 0.95 && value > 0.0, "SSIM {value}");
    let fd = fd_all(&x, |v| ssim(&rgb(v), &yr, w, h).unwrap().0);
    for (j, f) in fd.iter().enumerate() {
        close(&format!("grad {j}"), grad[j / 3][j % 3], *f);
    }
    assert!(ssim(&xr, &yr, w, h + 1).is_err());
}

/// `loss_rgbd` (the GPU kernel's reference): value by direct sum, every gradient by FD, masks
/// cut pixels (invalid depth, low alpha), normalisation by the constant pixel count.
#[test]
fn loss_rgbd_value_gradient_and_masks() {
    let mut rng = StdRng::seed_from_u64(5);
    let n = 50;
    let (x, tx) = pair(&mut rng, 4 * n);
    let mut target: Vec<[f64; 4]> = tx
        .chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect();
    for p in (0..n).step_by(7) {
        target[p][3] = if p % 2 == 0 { 0.0 } else { -1.0 };
    }
    let trans: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..0.6)).collect();
    let w: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..2.0)).collect();
    let thr = 0.6;
    let rgbd = |v: &[f64]| -> Vec<[f64; 4]> {
        v.chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect()
    };
    let mask: Vec<bool> = (0..n)
        .map(|p| target[p][3] > 0.0 && 1.0 - trans[p] > thr)
        .collect();
    let valid = mask.iter().filter(|&&m| m).count();
    assert!(valid > 5 && valid < n - 5, "mask should cut some pixels");
    for rgb_uses_depth_mask in [false, true] {
        let cfg = LossRgbdConfig {
            lambda_rgb: 0.8,
            lambda_depth: 0.3,
            alpha_threshold: thr,
            rgb_uses_depth_mask,
        };
        let (value, grad) = loss_rgbd(&rgbd(&x), &trans, &target, Some(&w), &cfg).unwrap();
        let mut want = 0.0;
        for p in 0..n {
            let rgb: f64 = (0..3).map(|c| (x[4 * p + c] - target[p][c]).abs()).sum();
            if mask[p] || !rgb_uses_depth_mask {
                want += 0.8 * w[p] * rgb / (3 * n) as f64;
            }
            if mask[p] {
                want += 0.3 * w[p] * (x[4 * p + 3] - target[p][3]).abs() / n as f64;
            }
        }
        close("value", value, want);
        let fd = fd_all(&x, |v| {
            loss_rgbd(&rgbd(v), &trans, &target, Some(&w), &cfg)
                .unwrap()
                .0
        });
        for j in 0..4 * n {
            close(&format!("grad {j}"), grad[j / 4][j % 4], fd[j]);
        }
        for p in (0..n).filter(|&p| !mask[p]) {
            assert_eq!(grad[p][3], 0.0, "masked depth has a gradient");
        }
    }
    assert!(
        loss_rgbd(
            &rgbd(&x),
            &trans[1..],
            &target,
            None,
            &LossRgbdConfig::default()
        )
        .is_err()
    );
}

/// `loss_features` (the GPU kernel's reference): normalised by the pixel count, valid as a
/// weight, gradient by FD.
#[test]
fn loss_features_matches_finite_differences_and_count_scaled_reference() {
    let mut rng = StdRng::seed_from_u64(6);
    let (n, ch) = (14, 7);
    let (f, t) = pair(&mut rng, n * ch);
    let f: Vec<f64> = f.iter().map(|v| v - 0.5).collect();
    let t: Vec<f64> = t.iter().map(|v| v - 0.5).collect();
    let valid_b: Vec<bool> = (0..n).map(|j| j % 3 != 1).collect();
    let valid: Vec<f64> = valid_b.iter().map(|&v| f64::from(u8::from(v))).collect();
    let w = FeatureLossWeights {
        cosine: 0.6,
        l1: 0.4,
    };
    let (value, grad) = loss_features(&f, &t, &valid, ch, w).unwrap();
    // Same terms as the count-normalised feature_loss, rescaled by count / P.
    let count = valid_b.iter().filter(|&&v| v).count() as f64;
    let (v_mean, g_mean) = feature_loss(&f, &t, &valid_b, ch, w).unwrap();
    close("value vs feature_loss", value, v_mean * count / n as f64);
    let fd = fd_all(&f, |v| loss_features(v, &t, &valid, ch, w).unwrap().0);
    for j in 0..n * ch {
        close(&format!("grad {j}"), grad[j], fd[j]);
        close(
            &format!("grad {j} vs feature_loss"),
            grad[j],
            g_mean[j] * count / n as f64,
        );
    }
    assert!(loss_features(&f, &t[1..], &valid, ch, w).is_err());
}
