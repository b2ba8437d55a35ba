//! Where the reference is fragile: pixels and Gaussians sitting near one of the forward's
//! thresholds, where f32 rounding (GPU) or a finite-difference step can flip a branch.
//!
//! The forward image jumps where alpha crosses 1/255 (a blend appears), where the
//! transmittance crosses 1e-4 (blending stops), and a Gaussian appears where its opacity
//! crosses 1/255; its gradient also jumps where alpha crosses the 0.99 cap, `x/z` or `y/z` a
//! clamp limit, or a colour channel 0. GPU-vs-reference tests can hold every pixel or Gaussian
//! not flagged here to rounding-level agreement; the finite-difference tests re-draw scenes
//! until nothing is flagged.

use super::project::{ALPHA_MIN, Projected, clamp_limits, project_one};
use super::rasterize::{ALPHA_MAX, Grid, T_MIN, depth_order};
use super::types::{Camera64, Gaussians64};
use crate::scene::RenderOptions;

/// One pixel's blend, with how close it came to a threshold.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PixelReport {
    /// Some visited (pixel, Gaussian) pair has raw alpha within `margin` (relative) of 1/255 or
    /// 0.99, or a transmittance step within `margin` of 1e-4.
    pub fragile: bool,
    /// Gaussians blended into the pixel.
    pub contributions: usize,
    /// Contributions whose alpha was capped at 0.99.
    pub capped: usize,
    /// Whether blending stopped at the transmittance floor.
    pub terminated: bool,
}

/// Whether `x` is within relative distance `margin` of `t` (in log).
fn near(x: f64, t: f64, margin: f64) -> bool {
    (x / t).ln().abs() < margin
}

/// Walks visible Gaussians `order` (depth order) at the pixel centre `px` like the
/// rasterizer, reporting closeness to its thresholds.
pub fn pixel_report(proj: &[Projected], order: &[usize], px: [f64; 2], margin: f64) -> PixelReport {
    let mut r = PixelReport::default();
    let mut t = 1.0;
    for &i in order {
        let p = &proj[i];
        let d = [px[0] - p.mean2d[0], px[1] - p.mean2d[1]];
        let [a, b, c] = p.conic;
        let power = -0.5 * (a * d[0] * d[0] + c * d[1] * d[1]) - b * d[0] * d[1];
        let raw = p.opacity * power.exp();
        r.fragile |= near(raw, ALPHA_MIN, margin) || near(raw, ALPHA_MAX, margin);
        if power > 0.0 || raw < ALPHA_MIN {
            continue;
        }
        let next_t = t * (1.0 - raw.min(ALPHA_MAX));
        r.fragile |= near(next_t, T_MIN, margin);
        if next_t < T_MIN {
            r.terminated = true;
            break;
        }
        r.contributions += 1;
        r.capped += usize::from(raw > ALPHA_MAX);
        t = next_t;
    }
    r
}

/// [`pixel_report`] for every output pixel of the render of `g` (row-major).
pub fn pixel_reports(
    g: &Gaussians64,
    cam: &Camera64,
    opts: &RenderOptions,
    margin: f64,
) -> Vec<PixelReport> {
    let proj = super::project(g, cam);
    let order = depth_order(&proj);
    let grid = Grid::new(cam, opts);
    let mut out = Vec::with_capacity(grid.width * grid.height);
    for m in 0..grid.height {
        for n in 0..grid.width {
            out.push(pixel_report(&proj, &order, grid.center(m, n), margin));
        }
    }
    out
}

/// Per Gaussian: whether it is near a projection threshold (within `margin`, absolute on
/// `x/z`, `y/z` and colour, relative on opacity and depth): the near/far planes, the opacity
/// cull, the `x/z`, `y/z` clamp limits, a colour channel at 0. Culled Gaussians are fragile
/// only where they are near such a threshold too.
pub fn fragile_gaussians(g: &Gaussians64, cam: &Camera64, margin: f64) -> Vec<bool> {
    (0..g.len())
        .map(|i| {
            let Some(pi) = project_one(g, i, cam) else {
                return culled_near_threshold(g, i, cam, margin);
            };
            let z = pi.p_c[2];
            let clamp_near = (0..2).any(|axis| {
                let (lo, hi) = clamp_limits(cam, axis);
                let u = pi.p_c[axis] / z;
                (u - lo).abs() < margin || (u - hi).abs() < margin
            });
            clamp_near
                || pi.rgb_raw.iter().any(|c| c.abs() < margin)
                || near(pi.out.opacity, ALPHA_MIN, margin)
                || near(z, cam.near, margin)
                || near(z, cam.far, margin)
        })
        .collect()
}

fn culled_near_threshold(g: &Gaussians64, i: usize, cam: &Camera64, margin: f64) -> bool {
    let (Some(mean), Some(&logit)) = (g.means.get(i), g.opacity_logits.get(i)) else {
        return false;
    };
    let r = &cam.rotation;
    let z = r[2][0] * mean[0] + r[2][1] * mean[1] + r[2][2] * mean[2] + cam.translation[2];
    let o = 1.0 / (1.0 + (-logit).exp());
    near(z, cam.near, margin) || near(z, cam.far, margin) || near(o, ALPHA_MIN, margin)
}
