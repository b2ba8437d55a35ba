//! Edge cases of the reference's public API: empty / partial output gradients, empty grids,
//! no feature channels, grid sizes, and per-Gaussian touch counts.

use super::super::rasterize::Grid;
use super::super::types::{Camera64, Gaussians64, Gradients64, OutputGrads64};
use super::super::{raster_grads_f64, render_backward_f64, render_f64};
use super::{normal, random_camera, random_gaussians};
use crate::scene::{Camera, RenderOptions};
use rand::{SeedableRng, rngs::StdRng};

fn all_zero(g: &Gradients64) -> bool {
    g.means
        .iter()
        .flatten()
        .chain(g.quats.iter().flatten())
        .all(|&v| v == 0.0)
        && g.log_scales
            .iter()
            .flatten()
            .chain(&g.opacity_logits)
            .all(|&v| v == 0.0)
        && g.sh
            .iter()
            .flatten()
            .chain(&g.features)
            .chain(&g.pose)
            .all(|&v| v == 0.0)
}

#[test]
fn empty_output_grads_mean_zero() {
    let mut rng = StdRng::seed_from_u64(31);
    let cam = random_camera(&mut rng, 20, 15);
    let g = random_gaussians(&mut rng, &cam, 12, 2, 3);
    let opts = RenderOptions {
        background: [0.4; 3],
        ..Default::default()
    };
    let zero = render_backward_f64(&g, &cam, &opts, &OutputGrads64::default());
    assert!(all_zero(&zero));
    assert_eq!(zero.sh.len(), g.sh.len());

    // Depth only (other outputs empty) equals depth with explicit zeros elsewhere.
    let npix = 20 * 15;
    let depth: Vec<f64> = (0..npix).map(|_| normal(&mut rng)).collect();
    let partial = OutputGrads64 {
        depth: depth.clone(),
        ..Default::default()
    };
    let explicit = OutputGrads64 {
        rgb: vec![[0.0; 3]; npix],
        depth,
        alpha: vec![0.0; npix],
        features: vec![0.0; npix * 3],
    };
    let a = render_backward_f64(&g, &cam, &opts, &partial);
    assert_eq!(a, render_backward_f64(&g, &cam, &opts, &explicit));
    assert!(!all_zero(&a));
    // Depth does not depend on colour or features.
    assert!(a.sh.iter().flatten().chain(&a.features).all(|&v| v == 0.0));
}

#[test]
fn empty_grid_and_no_channels_do_not_panic() {
    let mut rng = StdRng::seed_from_u64(32);
    let cam = random_camera(&mut rng, 10, 8);
    let g = random_gaussians(&mut rng, &cam, 6, 0, 0);
    let opts = RenderOptions::grid(4, 9, 11);
    let out = render_f64(&g, &cam, &opts);
    assert_eq!((out.width, out.height), (0, 0));
    assert!(out.rgb.is_empty() && out.features.is_empty());
    assert!(all_zero(&render_backward_f64(
        &g,
        &cam,
        &opts,
        &OutputGrads64::default()
    )));
    let full = render_f64(&g, &cam, &RenderOptions::default());
    assert!(full.features.is_empty());
    assert!(
        full.alpha.iter().any(|&a| a > 0.1),
        "scene should be visible"
    );
}

#[test]
fn grid_size_matches_output_size() {
    for (w, h) in [(1, 1), (9, 7), (16, 16), (33, 17)] {
        for s in 1..5 {
            for oh in 0..s {
                for ow in 0..s {
                    let opts = RenderOptions::grid(s, oh, ow);
                    let cam32 = Camera::identity(w, h, 1.0, 1.0, 0.0, 0.0);
                    let grid = Grid::new(&(&cam32).into(), &opts);
                    let (gw, gh) = opts.output_size(&cam32);
                    assert_eq!((grid.width, grid.height), (gw as usize, gh as usize));
                }
            }
        }
    }
}

/// `touched[i]` counts the output pixels Gaussian `i` was blended into, so it sums to the
/// pixels' contribution counts, and a Gaussian with zero raster gradient everywhere was
/// touched nowhere (and vice versa for a non-degenerate loss).
#[test]
fn touched_counts_agree_with_contributions() {
    let mut rng = StdRng::seed_from_u64(33);
    let cam = random_camera(&mut rng, 30, 20);
    let g = random_gaussians(&mut rng, &cam, 40, 1, 0);
    for opts in [RenderOptions::default(), RenderOptions::grid(3, 1, 2)] {
        let opts = RenderOptions {
            count_touched: true,
            ..opts
        };
        let out = render_f64(&g, &cam, &opts);
        assert_eq!(out.touched.len(), g.len());
        assert_eq!(
            out.touched.iter().sum::<u32>(),
            out.n_contrib.iter().sum::<u32>()
        );
        let npix = out.rgb.len();
        let grads = OutputGrads64 {
            alpha: vec![1.0; npix],
            ..Default::default()
        };
        let rg = raster_grads_f64(&g, &cam, &opts, &grads);
        for (i, (t, pg)) in out.touched.iter().zip(&rg.proj).enumerate() {
            assert_eq!(
                *t > 0,
                pg.opacity != 0.0,
                "Gaussian {i}: touched {t}, {pg:?}"
            );
        }
        assert!(out.touched.iter().any(|&t| t > 0));
    }
}

/// A pixel placed exactly on alpha = 1/255, and a Gaussian exactly on the `x/z` clamp limit,
/// are flagged; their neighbours are not.
#[test]
fn fragile_flags_pixels_and_gaussians_at_thresholds() {
    use super::super::fragile::{fragile_gaussians, pixel_reports};
    use super::super::project::{clamp_limits, project};
    let cam = Camera64::from(&Camera::identity(12, 10, 10.0, 10.0, 6.0, 5.0));
    let z = 2.0;
    // Projects to the centre (5.5, 4.5) of pixel (4, 5).
    let mut g = Gaussians64 {
        means: vec![[-0.5 * z / 10.0, -0.5 * z / 10.0, z]],
        quats: vec![[1.0, 0.0, 0.0, 0.0]],
        log_scales: vec![[(0.15f64).ln(); 3]],
        opacity_logits: vec![0.0],
        sh: vec![[1.0; 3]],
        ..Default::default()
    };
    // Opacity such that raw alpha at one pixel to the right is exactly 1/255.
    let a = project(&g, &cam)[0].conic[0];
    let o = (0.5 * a).exp() / 255.0;
    assert!(o < 0.5, "conic {a}");
    g.opacity_logits[0] = (o / (1.0 - o)).ln();
    let opts = RenderOptions::default();
    let reports = pixel_reports(&g, &cam, &opts, 1e-6);
    assert!(reports[4 * 12 + 6].fragile && reports[4 * 12 + 4].fragile);
    assert!(!reports[4 * 12 + 5].fragile && !reports[0].fragile);
    assert_eq!(reports[4 * 12 + 5].contributions, 1);
    assert!(!fragile_gaussians(&g, &cam, 1e-6)[0]);

    let (_, hi) = clamp_limits(&cam, 0);
    g.means.push([hi * 3.0, 0.0, 3.0]);
    g.quats.push([1.0, 0.0, 0.0, 0.0]);
    g.log_scales.push([0.0; 3]);
    g.opacity_logits.push(2.0);
    g.sh.push([1.0; 3]);
    assert_eq!(fragile_gaussians(&g, &cam, 1e-6), [false, true]);
}
