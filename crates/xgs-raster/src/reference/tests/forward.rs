//! Forward sanity of the reference: a lone Gaussian's centre, grid mode against the full
//! render, culling of non-finite / behind-camera Gaussians, tile binning against blending all
//! Gaussians, SH basis derivatives, and speed.

use super::super::project::project;
use super::super::rasterize::{Grid, depth_order, walk_pixel};
use super::super::types::{Camera64, Gaussians64, Render64};
use super::super::{render, render_backward, render_f64, sh};
use super::{normal, random_camera, random_gaussians};
use crate::scene::{Camera, Gaussians, OutputGrads, RenderOptions};
use rand::{Rng, SeedableRng, rngs::StdRng};

fn scene(
    seed: u64,
    w: u32,
    h: u32,
    n: usize,
    degree: u32,
    channels: usize,
) -> (Gaussians64, Camera64) {
    let mut rng = StdRng::seed_from_u64(seed);
    let cam = random_camera(&mut rng, w, h);
    let g = random_gaussians(&mut rng, &cam, n, degree, channels);
    (g, cam)
}

#[test]
fn lone_isotropic_gaussian_renders_its_colour_at_its_centre() {
    let (fx, cx, cy) = (20.0f32, 8.0f32, 6.0f32);
    let cam = Camera::identity(16, 12, fx, fx, cx, cy);
    let z = 3.0f32;
    // Centre of pixel (row 4, column 5) is (5.5, 4.5).
    let mean = [(5.5 - cx) * z / fx, (4.5 - cy) * z / fx, z];
    let mut g = Gaussians {
        channels: 3,
        ..Default::default()
    };
    let logit = 0.7f32;
    g.push_rgb(
        mean,
        [1.0, 0.0, 0.0, 0.0],
        [-2.5; 3],
        logit,
        [0.9, 0.4, 0.1],
        &[1.0, -2.0, 0.5],
    );
    let bg = [0.1f32, 0.2, 0.3];
    let opts = RenderOptions {
        background: bg,
        count_touched: true,
        ..Default::default()
    };
    let out = render(&g, &cam, &opts);
    let o = 1.0 / (1.0 + (-logit).exp());
    let p = 4 * 16 + 5;
    let close = |a: f32, b: f32| (a - b).abs() < 2e-6;
    assert!(close(out.alpha[p], o), "alpha {} vs {o}", out.alpha[p]);
    for (k, c) in [0.9f32, 0.4, 0.1].iter().enumerate() {
        assert!(
            close(out.rgb[p][k], o * c + (1.0 - o) * bg[k]),
            "rgb[{k}] = {}",
            out.rgb[p][k]
        );
    }
    assert!(close(out.depth[p], o * z));
    for (k, f) in [1.0f32, -2.0, 0.5].iter().enumerate() {
        assert!(close(out.features[p * 3 + k], o * f));
    }
    assert_eq!(out.n_contrib[p], 1);
    // The centre is the brightest pixel, and far pixels see only the background.
    assert!(out.alpha.iter().all(|&a| a <= out.alpha[p]));
    assert_eq!(out.alpha[0], 0.0);
    assert_eq!(out.rgb[0], bg);
    assert_eq!(
        out.touched[0] as usize,
        out.n_contrib.iter().filter(|&&n| n > 0).count()
    );
}

/// Grid-mode output equals the full render at the grid pixels, bit for bit.
#[test]
fn grid_mode_samples_the_full_render_exactly() {
    let (g, cam) = scene(5, 37, 29, 80, 2, 3);
    let bg = [0.3, 0.6, 0.1];
    let full = render_f64(
        &g,
        &cam,
        &RenderOptions {
            background: bg,
            ..Default::default()
        },
    );
    assert!(
        full.n_contrib.iter().filter(|&&n| n > 0).count() > 200,
        "scene too empty"
    );
    for (s, oh, ow) in [
        (2, 0, 0),
        (2, 1, 1),
        (3, 2, 0),
        (3, 1, 2),
        (4, 3, 1),
        (16, 5, 7),
        (17, 0, 3),
    ] {
        let opts = RenderOptions {
            background: bg,
            ..RenderOptions::grid(s, oh, ow)
        };
        let out = render_f64(&g, &cam, &opts);
        let cam32 = Camera::identity(cam.width, cam.height, 1.0, 1.0, 0.0, 0.0);
        assert_eq!((out.width, out.height), opts.output_size(&cam32));
        let (s, oh, ow) = (s as usize, oh as usize, ow as usize);
        for m in 0..out.height as usize {
            for n in 0..out.width as usize {
                let p = m * out.width as usize + n;
                let q = (oh + m * s) * cam.width as usize + ow + n * s;
                let ctx = format!("stride {s} ({oh},{ow}) pixel ({m},{n})");
                assert_eq!(out.rgb[p], full.rgb[q], "{ctx}");
                assert_eq!(out.depth[p], full.depth[q], "{ctx}");
                assert_eq!(out.alpha[p], full.alpha[q], "{ctx}");
                assert_eq!(out.final_t[p], full.final_t[q], "{ctx}");
                assert_eq!(out.n_contrib[p], full.n_contrib[q], "{ctx}");
                assert_eq!(
                    out.features[p * 3..p * 3 + 3],
                    full.features[q * 3..q * 3 + 3],
                    "{ctx}"
                );
            }
        }
    }
}

/// Tile lists only prune: the render equals blending every visible Gaussian in depth order.
#[test]
fn tile_binning_equals_blending_all_gaussians() {
    let (g, cam) = scene(9, 40, 35, 120, 0, 0);
    let opts = RenderOptions::default();
    let out = render_f64(&g, &cam, &opts);
    let proj = project(&g, &cam);
    let order = depth_order(&proj);
    let grid = Grid::new(&cam, &opts);
    for m in 0..grid.height {
        for n in 0..grid.width {
            let mut count = 0;
            let t = walk_pixel(&proj, &order, grid.center(m, n), |_| count += 1);
            let p = m * grid.width + n;
            assert_eq!(
                (out.final_t[p], out.n_contrib[p]),
                (t, count),
                "pixel ({m},{n})"
            );
        }
    }
}

fn assert_same_image(a: &Render64, b: &Render64) {
    assert_eq!(a.rgb, b.rgb);
    assert_eq!(a.depth, b.depth);
    assert_eq!(a.alpha, b.alpha);
    assert_eq!(a.features, b.features);
    assert_eq!(a.n_contrib, b.n_contrib);
}

/// Appends a copy of Gaussian 0 (visible, central) with `poison` applied.
fn with_extra(g: &Gaussians64, poison: impl Fn(&mut Gaussians64, usize)) -> Gaussians64 {
    let mut h = g.clone();
    let k = g.sh_coeffs();
    h.means.push(g.means[0]);
    h.quats.push(g.quats[0]);
    h.log_scales.push(g.log_scales[0]);
    h.opacity_logits.push(3.0);
    h.sh.extend_from_slice(&g.sh[..k]);
    h.features.extend_from_slice(&g.features[..g.channels]);
    let i = h.len() - 1;
    poison(&mut h, i);
    h
}

type Poison = Box<dyn Fn(&mut Gaussians64, usize)>;

#[test]
fn non_finite_gaussians_are_culled() {
    let (g, cam) = scene(3, 20, 16, 10, 3, 2);
    let opts = RenderOptions {
        background: [0.5; 3],
        ..Default::default()
    };
    let base = render_f64(&g, &cam, &opts);
    // The unpoisoned extra Gaussian does change the image, so the comparisons below can fail.
    let healthy = render_f64(&with_extra(&g, |_, _| {}), &cam, &opts);
    assert_ne!(healthy.rgb, base.rgb);
    let k = g.sh_coeffs();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let poisons: Vec<Poison> = vec![
            Box::new(move |h, i| h.means[i][1] = bad),
            Box::new(move |h, i| h.quats[i][2] = bad),
            Box::new(move |h, i| h.log_scales[i][0] = bad),
            Box::new(move |h, i| h.opacity_logits[i] = bad),
            Box::new(move |h, i| h.sh[i * k + 5][2] = bad),
            Box::new(move |h, i| h.features[i * 2 + 1] = bad),
        ];
        for (j, p) in poisons.iter().enumerate() {
            let out = render_f64(&with_extra(&g, p), &cam, &opts);
            assert_same_image(&out, &base);
            assert!(
                out.rgb.iter().flatten().all(|v| v.is_finite()),
                "poison {j} ({bad})"
            );
        }
    }
    // A zero quaternion and an f32 scene with a short array are culled too, without panicking.
    assert_same_image(
        &render_f64(&with_extra(&g, |h, i| h.quats[i] = [0.0; 4]), &cam, &opts),
        &base,
    );
    let mut g32: Gaussians = with_extra(&g, |_, _| {}).to_f32();
    g32.opacity_logits.pop();
    let cam32 = camera32(&cam);
    let opts32 = RenderOptions {
        background: [0.5; 3],
        ..Default::default()
    };
    let short = render(&g32, &cam32, &opts32);
    assert_eq!(short.rgb, render(&g.to_f32(), &cam32, &opts32).rgb);
}

fn camera32(c: &Camera64) -> Camera {
    Camera {
        rotation: c.rotation.map(|r| r.map(|v| v as f32)),
        translation: c.translation.map(|v| v as f32),
        fx: c.fx as f32,
        fy: c.fy as f32,
        cx: c.cx as f32,
        cy: c.cy as f32,
        width: c.width,
        height: c.height,
        near: c.near as f32,
        far: c.far as f32,
    }
}

#[test]
fn gaussians_behind_the_near_plane_are_culled() {
    let cam = Camera64::from(&Camera::identity(16, 12, 15.0, 15.0, 8.0, 6.0));
    let mut g = Gaussians64 {
        sh_degree: 0,
        channels: 0,
        ..Default::default()
    };
    for z in [3.0, 0.005, -2.0, 2000.0] {
        g.means.push([0.0, 0.0, z]);
        g.quats.push([1.0, 0.0, 0.0, 0.0]);
        // Big enough that a projected behind-camera Gaussian would cover the image.
        g.log_scales.push([(0.2 * z.abs()).ln(); 3]);
        g.opacity_logits.push(4.0);
        g.sh.push([1.0, 1.0, 1.0]);
    }
    let proj = project(&g, &cam);
    assert_eq!(
        proj.iter().map(|p| p.visible).collect::<Vec<_>>(),
        [true, false, false, false]
    );
    let only_front = Gaussians64 {
        means: vec![g.means[0]],
        quats: vec![g.quats[0]],
        log_scales: vec![g.log_scales[0]],
        opacity_logits: vec![g.opacity_logits[0]],
        sh: vec![g.sh[0]],
        ..g.clone()
    };
    let opts = RenderOptions::default();
    assert_same_image(
        &render_f64(&g, &cam, &opts),
        &render_f64(&only_front, &cam, &opts),
    );
}

/// The SH basis gradient matches central differences of the basis, for every coefficient.
#[test]
fn sh_basis_gradient_matches_finite_differences() {
    let mut rng = StdRng::seed_from_u64(11);
    for _ in 0..20 {
        let d = [normal(&mut rng), normal(&mut rng), normal(&mut rng)];
        let (_, grad) = sh::basis(3, d);
        for axis in 0..3 {
            let (mut dp, mut dm) = (d, d);
            dp[axis] += 1e-6;
            dm[axis] -= 1e-6;
            let (vp, vm) = (sh::basis(3, dp).0, sh::basis(3, dm).0);
            for k in 0..16 {
                let fd = (vp[k] - vm[k]) / 2e-6;
                assert!(
                    (fd - grad[k][axis]).abs() < 1e-7 * (1.0 + fd.abs()),
                    "Y{k} d{axis}"
                );
            }
        }
    }
    // Degree 0 colour is C0·sh₀ + 0.5, which push_rgb inverts.
    let c = sh::eval(0, &[[(0.7 - 0.5) / sh::C0, 0.0, 0.0]], [0.0, 0.0, 1.0]);
    assert!((c[0] + 0.5 - 0.7).abs() < 1e-15);
}

/// 64×48 with 300 Gaussians, forward and backward, through the f32 API (debug profile).
#[test]
fn render_is_fast_enough_for_tests() {
    let (g, cam) = scene(21, 64, 48, 300, 3, 4);
    let (g, cam) = (g.to_f32(), camera32(&cam));
    let opts = RenderOptions {
        count_touched: true,
        ..Default::default()
    };
    let start = std::time::Instant::now();
    let out = render(&g, &cam, &opts);
    let fwd = start.elapsed();
    let mut rng = StdRng::seed_from_u64(1);
    let npix = out.rgb.len();
    let grads = OutputGrads {
        rgb: (0..npix)
            .map(|_| [rng.random_range(-1.0..1.0); 3])
            .collect(),
        ..Default::default()
    };
    let gr = render_backward(&g, &cam, &opts, &grads);
    let total = start.elapsed();
    assert_eq!(gr.means.len(), 300);
    assert!(gr.means.iter().flatten().all(|v| v.is_finite()));
    assert!(
        out.n_contrib.iter().filter(|&&n| n > 0).count() > npix / 2,
        "scene too empty"
    );
    assert_eq!(
        out.touched.iter().sum::<u32>(),
        out.n_contrib.iter().sum::<u32>()
    );
    // Generous bound for a shared CI box; idle, it takes ~16 ms forward, ~50 ms in all.
    assert!(
        fwd.as_secs_f64() < 1.0 && total.as_secs_f64() < 2.0,
        "forward {fwd:?}, total {total:?}"
    );
}
