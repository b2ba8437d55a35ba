//! Central finite differences of `L = Σ gᵀ·output` (random `g` on rgb, depth, alpha and
//! features) against [`render_backward_f64`], for every parameter kind and the pose.
//!
//! The forward is only piecewise smooth (alpha floor 1/255, cap 0.99, transmittance stop,
//! `x/z` clamp, colour clamp, depth sort, culls). Every scene here is re-drawn until
//! [`fd_safe`] confirms that each of those quantities keeps a relative margin of `MARGIN`
//! (3e-4, in log) from its threshold, so the FD step (1e-6) cannot cross one; the scenes still
//! exercise every branch (checked: clamped `x/z`, capped alpha, early termination, clamped
//! colour channels all occur across the scenes).
//!
//! Tolerance: per parameter kind, `|analytic − fd| ≤ 1e-5·max(|fd|, 1e-2·max_kind|fd|) + 1e-9`
//! (relative error 1e-5, with a floor at 1% of the kind's largest gradient where FD
//! round-off, ~1e-8 absolute, would dominate).

use super::super::types::{Camera64, Gaussians64, Gradients64, OutputGrads64};
use super::super::{render_backward_f64, render_f64};
use super::{BranchCounts, normal, safe_scene};
use crate::scene::RenderOptions;
use rand::{SeedableRng, rngs::StdRng};

const STEP: f64 = 1e-6;

fn random_grads(seed: u64, npix: usize, channels: usize) -> OutputGrads64 {
    let mut rng = StdRng::seed_from_u64(seed);
    OutputGrads64 {
        rgb: (0..npix)
            .map(|_| [normal(&mut rng), normal(&mut rng), normal(&mut rng)])
            .collect(),
        depth: (0..npix).map(|_| normal(&mut rng)).collect(),
        alpha: (0..npix).map(|_| normal(&mut rng)).collect(),
        features: (0..npix * channels).map(|_| normal(&mut rng)).collect(),
    }
}

fn loss(g: &Gaussians64, cam: &Camera64, opts: &RenderOptions, w: &OutputGrads64) -> f64 {
    let r = render_f64(g, cam, opts);
    let mut l = 0.0;
    for (a, b) in r.rgb.iter().zip(&w.rgb) {
        l += a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    }
    l += r
        .depth
        .iter()
        .zip(&w.depth)
        .map(|(a, b)| a * b)
        .sum::<f64>();
    l += r
        .alpha
        .iter()
        .zip(&w.alpha)
        .map(|(a, b)| a * b)
        .sum::<f64>();
    l += r
        .features
        .iter()
        .zip(&w.features)
        .map(|(a, b)| a * b)
        .sum::<f64>();
    l
}

/// Parameter kinds, each a flat view of one array of [`Gaussians64`] / [`Gradients64`].
#[derive(Clone, Copy, Debug)]
enum Kind {
    Means,
    Quats,
    LogScales,
    Opacity,
    Sh,
    Features,
}

fn flat_mut(g: &mut Gaussians64, kind: Kind) -> Vec<&mut f64> {
    match kind {
        Kind::Means => g.means.iter_mut().flatten().collect(),
        Kind::Quats => g.quats.iter_mut().flatten().collect(),
        Kind::LogScales => g.log_scales.iter_mut().flatten().collect(),
        Kind::Opacity => g.opacity_logits.iter_mut().collect(),
        Kind::Sh => g.sh.iter_mut().flatten().collect(),
        Kind::Features => g.features.iter_mut().collect(),
    }
}

fn flat_grad(gr: &Gradients64, kind: Kind) -> Vec<f64> {
    match kind {
        Kind::Means => gr.means.iter().flatten().copied().collect(),
        Kind::Quats => gr.quats.iter().flatten().copied().collect(),
        Kind::LogScales => gr.log_scales.iter().flatten().copied().collect(),
        Kind::Opacity => gr.opacity_logits.clone(),
        Kind::Sh => gr.sh.iter().flatten().copied().collect(),
        Kind::Features => gr.features.clone(),
    }
}

fn compare(what: &str, analytic: &[f64], fd: &[f64]) {
    assert_eq!(analytic.len(), fd.len(), "{what}: sizes");
    let max = fd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        max > 1e-6,
        "{what}: all finite differences vanish, the test would be vacuous"
    );
    for (j, (a, f)) in analytic.iter().zip(fd).enumerate() {
        let tol = 1e-5 * f.abs().max(1e-2 * max) + 1e-9;
        assert!(
            (a - f).abs() <= tol,
            "{what}[{j}]: analytic {a:.10e} vs fd {f:.10e} (max {max:.3e})"
        );
    }
}

/// FD-checks every parameter kind and the pose on one scene; returns its branch counts.
fn check_scene(
    seed: u64,
    width: u32,
    height: u32,
    n: usize,
    degree: u32,
    opts: RenderOptions,
) -> BranchCounts {
    let channels = 4;
    let (g, cam, counts) = safe_scene(seed, width, height, n, degree, channels, &opts);
    let (w, h) = opts.output_size(&crate::scene::Camera::identity(
        width, height, 1.0, 1.0, 0.0, 0.0,
    ));
    let weights = random_grads(seed + 17, (w * h) as usize, channels);
    let analytic = render_backward_f64(&g, &cam, &opts, &weights);
    let ctx = format!("seed {seed}, {width}x{height}, degree {degree}, {opts:?}");
    for kind in [
        Kind::Means,
        Kind::Quats,
        Kind::LogScales,
        Kind::Opacity,
        Kind::Sh,
        Kind::Features,
    ] {
        let count = flat_mut(&mut g.clone(), kind).len();
        let fd: Vec<f64> = (0..count)
            .map(|j| {
                let mut gp = g.clone();
                let mut gm = g.clone();
                let x0 = *flat_mut(&mut gp, kind)[j];
                let h = STEP * x0.abs().max(1.0);
                *flat_mut(&mut gp, kind)[j] += h;
                *flat_mut(&mut gm, kind)[j] -= h;
                (loss(&gp, &cam, &opts, &weights) - loss(&gm, &cam, &opts, &weights)) / (2.0 * h)
            })
            .collect();
        compare(
            &format!("{kind:?} ({ctx})"),
            &flat_grad(&analytic, kind),
            &fd,
        );
    }
    let fd_pose: Vec<f64> = (0..6)
        .map(|j| {
            let mut tau = [0.0; 6];
            tau[j] = STEP;
            let lp = loss(&g, &cam.perturbed(tau), &opts, &weights);
            tau[j] = -STEP;
            let lm = loss(&g, &cam.perturbed(tau), &opts, &weights);
            (lp - lm) / (2.0 * STEP)
        })
        .collect();
    compare(&format!("pose ({ctx})"), &analytic.pose, &fd_pose);
    counts
}

fn with_bg(mut opts: RenderOptions) -> RenderOptions {
    opts.background = [0.2, 0.5, 0.8];
    opts
}

/// Every SH degree on full 12×10 renders; across them every non-smooth branch must occur.
#[test]
fn fd_full_render_all_sh_degrees() {
    let mut total = BranchCounts::default();
    for degree in 0..=3 {
        for seed in 0..2 {
            let c = check_scene(
                10 * u64::from(degree) + seed,
                12,
                10,
                14,
                degree,
                with_bg(RenderOptions::default()),
            );
            total.clamped_xy += c.clamped_xy;
            total.capped_alpha += c.capped_alpha;
            total.terminated += c.terminated;
            total.clamped_rgb += c.clamped_rgb;
            total.contributions += c.contributions;
        }
    }
    assert!(total.clamped_xy > 0, "no clamped x/z: {total:?}");
    assert!(total.capped_alpha > 0, "no capped alpha: {total:?}");
    assert!(total.terminated > 0, "no early termination: {total:?}");
    assert!(total.clamped_rgb > 0, "no clamped colour: {total:?}");
}

#[test]
fn fd_full_render_9x7() {
    check_scene(101, 9, 7, 10, 2, with_bg(RenderOptions::default()));
}

#[test]
fn fd_grid_stride_2_offset() {
    check_scene(201, 12, 10, 16, 1, with_bg(RenderOptions::grid(2, 1, 0)));
}

#[test]
fn fd_grid_stride_3_offset() {
    check_scene(301, 9, 7, 8, 3, with_bg(RenderOptions::grid(3, 2, 1)));
    check_scene(302, 12, 10, 12, 0, with_bg(RenderOptions::grid(3, 0, 2)));
}

#[test]
fn fd_twenty_gaussians_degree_3() {
    check_scene(401, 12, 10, 20, 3, with_bg(RenderOptions::default()));
}
