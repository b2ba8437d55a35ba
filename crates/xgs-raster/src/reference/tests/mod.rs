//! Tests of the reference pipeline: forward sanity, finite-difference checks of the backward,
//! and the shared scene generator they use.

mod api;
mod fd;
mod forward;
mod losses_fd;

use super::fragile::{fragile_gaussians, pixel_reports};
use super::project::{ALPHA_MIN, project_one};
use super::rasterize::depth_order;
use super::types::{Camera64, Gaussians64, rodrigues};
use crate::scene::RenderOptions;
use rand::{Rng, SeedableRng, rngs::StdRng};
use rand_distr::{Distribution, StandardNormal};

pub(super) fn normal(rng: &mut StdRng) -> f64 {
    StandardNormal.sample(rng)
}

/// A camera with a random, non-trivial pose (so pose gradients mix all components).
pub(super) fn random_camera(rng: &mut StdRng, width: u32, height: u32) -> Camera64 {
    let w = [0.3 * normal(rng), 0.3 * normal(rng), 0.3 * normal(rng)];
    let f = 1.1 * f64::from(width);
    Camera64 {
        rotation: rodrigues(w),
        translation: [normal(rng), normal(rng), normal(rng)],
        fx: f,
        fy: f * rng.random_range(0.9..1.1),
        cx: 0.5 * f64::from(width) + rng.random_range(-0.7..0.7),
        cy: 0.5 * f64::from(height) + rng.random_range(-0.7..0.7),
        width,
        height,
        near: 0.2,
        far: 50.0,
    }
}

/// Random Gaussians in front of `cam`, sized to cover a few pixels each, with some off-screen
/// (so `x/z`, `y/z` get clamped) and some nearly opaque (so alpha is capped and blending
/// terminates).
pub(super) fn random_gaussians(
    rng: &mut StdRng,
    cam: &Camera64,
    n: usize,
    sh_degree: u32,
    channels: usize,
) -> Gaussians64 {
    let mut g = Gaussians64 {
        sh_degree,
        channels,
        ..Default::default()
    };
    let k = crate::scene::sh_coeffs(sh_degree);
    let rt = super::types::transpose(&cam.rotation);
    for i in 0..n {
        let z: f64 = rng.random_range(1.5..4.0);
        let reach = if i % 4 == 3 { 1.0 } else { 0.55 };
        let pc = [
            z * rng.random_range(-reach..reach),
            z * rng.random_range(-reach..reach) * 0.9,
            z,
        ];
        let d = [0, 1, 2].map(|j| pc[j] - cam.translation[j]);
        g.means.push(super::types::mat_vec(&rt, &d));
        g.quats
            .push([normal(rng), normal(rng), normal(rng), normal(rng)]);
        let opaque = i % 3 == 0;
        let size = z * if opaque { 4.0 } else { 1.5 } / cam.fx;
        g.log_scales
            .push([0, 1, 2].map(|_| (size * rng.random_range(0.6..2.5)).ln()));
        let logit = if opaque {
            rng.random_range(6.0..11.0)
        } else {
            rng.random_range(-1.5..2.5)
        };
        g.opacity_logits.push(logit);
        for j in 0..k {
            let s = if j == 0 { 1.2 } else { 0.4 };
            g.sh.push([0, 1, 2].map(|_| s * normal(rng)));
        }
        for _ in 0..channels {
            g.features.push(rng.random_range(-1.0..1.0));
        }
    }
    g
}

/// How often the scene exercises each non-smooth branch (each away from its threshold).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct BranchCounts {
    pub clamped_xy: usize,
    pub capped_alpha: usize,
    pub terminated: usize,
    pub clamped_rgb: usize,
    pub contributions: usize,
}

/// Relative distance (in log) a quantity must keep from each threshold for finite differences
/// with step ~1e-6 to stay on one side of it.
pub(super) const MARGIN: f64 = 3e-4;

/// Checks that no finite-difference step can cross a discontinuity of the forward: every
/// (pixel, Gaussian) pair keeps alpha away from 1/255 and 0.99, the transmittance away from
/// 1e-4, `x/z`, `y/z` away from the clamp limits, colours away from the clamp at 0, depths
/// apart (sort order), and every Gaussian visible and away from the culls. Err says what is
/// too close.
pub(super) fn fd_safe(
    g: &Gaussians64,
    cam: &Camera64,
    opts: &RenderOptions,
) -> Result<BranchCounts, String> {
    let mut counts = BranchCounts::default();
    let fragile = fragile_gaussians(g, cam, MARGIN);
    for i in 0..g.len() {
        let Some(pi) = project_one(g, i, cam) else {
            return Err(format!("Gaussian {i} culled"));
        };
        if fragile[i] || pi.out.opacity < 2.0 * ALPHA_MIN {
            return Err(format!("Gaussian {i} near a projection threshold"));
        }
        counts.clamped_xy += pi.clamped.iter().filter(|c| c.is_some()).count();
        counts.clamped_rgb += pi.rgb_raw.iter().filter(|&&c| c < 0.0).count();
    }
    let proj = super::project(g, cam);
    let order = depth_order(&proj);
    for w in order.windows(2) {
        if proj[w[1]].depth - proj[w[0]].depth < 1e-4 {
            return Err("depths nearly tied".into());
        }
    }
    for (p, r) in pixel_reports(g, cam, opts, MARGIN).iter().enumerate() {
        if r.fragile {
            return Err(format!("pixel {p} near a blending threshold"));
        }
        counts.capped_alpha += r.capped;
        counts.terminated += usize::from(r.terminated);
        counts.contributions += r.contributions;
    }
    Ok(counts)
}

/// A random scene that passes [`fd_safe`], re-drawn (new seeds from `seed`) until one does.
pub(super) fn safe_scene(
    seed: u64,
    width: u32,
    height: u32,
    n: usize,
    sh_degree: u32,
    channels: usize,
    opts: &RenderOptions,
) -> (Gaussians64, Camera64, BranchCounts) {
    let mut last = String::new();
    for attempt in 0..400 {
        let mut rng = StdRng::seed_from_u64(seed * 1000 + attempt);
        let cam = random_camera(&mut rng, width, height);
        let g = random_gaussians(&mut rng, &cam, n, sh_degree, channels);
        match fd_safe(&g, &cam, opts) {
            Ok(c) => return (g, cam, c),
            Err(e) => last = e,
        }
    }
    panic!("no finite-difference-safe scene in 400 draws; last problem: {last}");
}
