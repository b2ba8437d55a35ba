//! Optimisation on the GPU works end to end: (a) fitting Gaussians to a target image rendered
//! from known Gaussians drives the loss down; (b) tracking recovers a camera pose from 2 cm / 2°
//! away to within 1 mm / 0.1°. No readback inside the loops (the loss is read every few
//! iterations from the GPU history).

mod common;

use rand::{Rng, SeedableRng};
use xgs_raster::optim::{LearningRates, Optimizer, Target};
use xgs_raster::reference::loss_rgbd::LossRgbdConfig;
use xgs_raster::{
    Camera, Gaussians, GpuCounters, GpuGaussians, RenderOptions, Renderer, SH_C0, reference,
};

/// Overlapping textured Gaussians filling the view at 1–4 m (depth spread so that rotation and
/// translation are not ambiguous, as they are for a distant plane).
fn wall(n: usize, seed: u64) -> Gaussians {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut g = Gaussians::default();
    for _ in 0..n {
        let z = rng.random_range(1.0..4.0f32);
        let rgb: [f32; 3] = [rng.random(), rng.random(), rng.random()];
        g.push_rgb(
            [
                rng.random_range(-1.4..1.4) * z / 2.0,
                rng.random_range(-1.1..1.1) * z / 2.0,
                z,
            ],
            [
                1.0,
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
            ],
            [
                rng.random_range(-3.2..-2.4),
                rng.random_range(-3.2..-2.4),
                rng.random_range(-4.0..-3.0),
            ],
            rng.random_range(0.5..3.0),
            rgb,
            &[],
        );
    }
    g
}

fn camera() -> Camera {
    let mut c = Camera::identity(64, 48, 60.0, 60.0, 32.0, 24.0);
    c.near = 0.1;
    c
}

/// The RGB-D loss and rates of the map-fitting tests (positions, opacities, colours).
fn fit_settings() -> (LossRgbdConfig, LearningRates) {
    let loss = LossRgbdConfig {
        lambda_rgb: 0.9,
        lambda_depth: 0.1,
        alpha_threshold: 0.0,
        rgb_uses_depth_mask: false,
    };
    let lr = LearningRates {
        means: Some(1e-3),
        quats: None,
        log_scales: None,
        opacity_logits: Some(0.05),
        sh: Some(0.02),
        features: None,
    };
    (loss, lr)
}

fn target_of(r: &mut Renderer, g: &Gaussians, cam: &Camera) -> Target {
    let gpu = r.gpu.clone();
    let out = r
        .render(
            &GpuGaussians::upload(&gpu, g).unwrap(),
            cam,
            &RenderOptions::default(),
        )
        .unwrap();
    Target::upload(&gpu, out.width, out.height, &out.rgb, &out.depth).unwrap()
}

#[test]
fn fitting_gaussians_drives_the_loss_down() {
    let gpu = common::gpu();
    let cam = camera();
    let truth = wall(300, 1);
    let mut r = Renderer::new(&gpu);
    let target = target_of(&mut r, &truth, &cam);
    // Start from wrong colours, opacities and slightly wrong positions.
    let mut rng = rand::rngs::StdRng::seed_from_u64(2);
    let mut start = truth.clone();
    for i in 0..start.len() {
        start.sh[i] = [rng.random(), rng.random(), rng.random()].map(|c: f32| (c - 0.5) / SH_C0);
        start.opacity_logits[i] += rng.random_range(-1.0..1.0);
        for k in 0..3 {
            start.means[i][k] += rng.random_range(-0.01..0.01);
        }
    }
    let g = GpuGaussians::upload(&gpu, &start).unwrap();
    let opts = RenderOptions::default();
    let mut opt = Optimizer::new(&gpu, &g, &cam, &opts).unwrap();
    let (loss, lr) = fit_settings();
    let mut first = None;
    let mut last = f32::NAN;
    for it in 0..200 {
        opt.step_gaussians(&g, &cam, &opts, &target, &loss, &lr)
            .unwrap();
        if it % 20 == 19 {
            let h = opt.sync().unwrap();
            first.get_or_insert(h[0]);
            last = *h.last().unwrap();
        }
    }
    let first = first.unwrap();
    eprintln!("loss: first {first:.5}, last {last:.5}");
    // Bound: the fit must remove at least 80% of the initial loss (measured: see the output).
    assert!(last < 0.2 * first, "loss went from {first} to {last}");
    assert!(last < 0.02, "final loss {last}");
}

/// A pixel of weight 0 is no evidence: fitting a map to its own render with half the target
/// blacked out leaves the map exactly where it is when that half is weighted out, and moves it
/// when it is not (what an undistorted image's black borders would do to a map).
#[test]
fn weighted_out_pixels_move_nothing() {
    let gpu = common::gpu();
    let cam = camera();
    let truth = wall(200, 5);
    let mut r = Renderer::new(&gpu);
    let clean = r
        .render(
            &GpuGaussians::upload(&gpu, &truth).unwrap(),
            &cam,
            &RenderOptions::default(),
        )
        .unwrap();
    let (w, h) = (clean.width, clean.height);
    let blacked: Vec<[f32; 3]> = (0..(w * h) as usize)
        .map(|i| {
            if i % w as usize * 2 < w as usize {
                [0.0; 3]
            } else {
                clean.rgb[i]
            }
        })
        .collect();
    let weight: Vec<f32> = (0..(w * h) as usize)
        .map(|i| {
            if i % w as usize * 2 < w as usize {
                0.0
            } else {
                1.0
            }
        })
        .collect();
    let (loss, lr) = fit_settings();
    let opts = RenderOptions::default();
    let mut moved = Vec::new();
    for weighted in [true, false] {
        let mut target = Target::upload(&gpu, w, h, &blacked, &clean.depth).unwrap();
        if weighted {
            target.set_weight(&gpu, &weight).unwrap();
        }
        let g = GpuGaussians::upload(&gpu, &truth).unwrap();
        let mut opt = Optimizer::new(&gpu, &g, &cam, &opts).unwrap();
        for _ in 0..10 {
            opt.step_gaussians(&g, &cam, &opts, &target, &loss, &lr)
                .unwrap();
        }
        let losses = opt.sync().unwrap();
        let after = g.download(&gpu).unwrap();
        let delta = after
            .sh
            .iter()
            .zip(&truth.sh)
            .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
            .fold(0.0f32, f32::max);
        eprintln!(
            "weighted {weighted}: first loss {}, colour moved {delta}",
            losses[0]
        );
        moved.push((losses[0], delta));
    }
    // Weighted out, the blacked half adds nothing: the render equals the rest of the target
    // exactly (same renderer), so loss and gradient are 0 (|x|'s subgradient at 0).
    assert_eq!(moved[0], (0.0, 0.0), "weighted: {:?}", moved[0]);
    assert!(
        moved[1].0 > 0.01 && moved[1].1 > 0.01,
        "unweighted: {:?}",
        moved[1]
    );
    let mut t = Target::upload(&gpu, w, h, &blacked, &clean.depth).unwrap();
    let e = t.set_weight(&gpu, &[1.0]).unwrap_err().to_string();
    assert!(e.contains("1 weights"), "{e}");
}

fn rotation_angle_deg(a: &[[f32; 3]; 3], b: &[[f32; 3]; 3]) -> f64 {
    // angle of a·bᵀ
    let mut tr = 0.0f64;
    for i in 0..3 {
        for k in 0..3 {
            tr += a[i][k] as f64 * b[i][k] as f64;
        }
    }
    ((tr - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
fn tracking_recovers_the_pose() {
    let gpu = common::gpu();
    let truth_cam = camera();
    let scene = wall(500, 3);
    let mut r = Renderer::new(&gpu);
    let target = target_of(&mut r, &scene, &truth_cam);
    // Start 2 cm and 2° away (left perturbation of the true world-to-camera pose).
    let (rot, t) = reference::pose_update::pose_update(
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        [0.0; 3],
        [
            0.02 / 3f64.sqrt(),
            -0.02 / 3f64.sqrt(),
            0.02 / 3f64.sqrt(),
            0.0,
            2f64.to_radians(),
            0.0,
        ],
    );
    let mut start = truth_cam;
    start.rotation = rot.map(|r| r.map(|v| v as f32));
    start.translation = t.map(|v| v as f32);
    let g = GpuGaussians::upload(&gpu, &scene).unwrap();
    let opts = RenderOptions::default();
    let mut opt = Optimizer::new(&gpu, &g, &start, &opts).unwrap();
    let pose = opt.pose_buffer(&start);
    let loss = LossRgbdConfig {
        lambda_rgb: 0.9,
        lambda_depth: 0.1,
        alpha_threshold: 0.5,
        rgb_uses_depth_mask: false,
    };
    for it in 0..300 {
        let lr = 2e-3 * 0.99f32.powi(it);
        opt.step_pose(&g, &start, &opts, &pose, &target, &loss, lr)
            .unwrap();
    }
    let losses = opt.sync().unwrap();
    let (rot, t) = opt.read_pose(&pose).unwrap();
    let dt = ((t[0] - truth_cam.translation[0]).powi(2)
        + (t[1] - truth_cam.translation[1]).powi(2)
        + (t[2] - truth_cam.translation[2]).powi(2))
    .sqrt();
    let dr = rotation_angle_deg(&rot, &truth_cam.rotation);
    eprintln!(
        "pose error: {:.3} mm, {:.4}°, final loss {:?}",
        dt * 1e3,
        dr,
        losses.last()
    );
    assert!(dt < 1e-3, "translation error {dt} m");
    assert!(dr < 0.1, "rotation error {dr}°");
}

/// The pose-update kernel against its reference, on random steps.
#[test]
fn pose_update_matches_reference() {
    let gpu = common::gpu();
    let opt_scene = wall(10, 5);
    let cam = camera();
    let g = GpuGaussians::upload(&gpu, &opt_scene).unwrap();
    let mut opt = Optimizer::new(&gpu, &g, &cam, &RenderOptions::default()).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(9);
    let mut start = cam;
    let (r0, t0) = reference::pose_update::pose_update(
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        [0.1, -0.2, 0.3],
        [0.0, 0.0, 0.0, 0.3, -0.2, 0.5],
    );
    start.rotation = r0.map(|r| r.map(|v| v as f32));
    start.translation = t0.map(|v| v as f32);
    for _ in 0..5 {
        let tau: [f32; 6] = std::array::from_fn(|i| {
            if i < 3 {
                rng.random_range(-0.1..0.1)
            } else {
                rng.random_range(-0.3..0.3)
            }
        });
        let pose = opt.pose_buffer(&start);
        let got = opt.apply_pose_step(&pose, tau).unwrap();
        let want = reference::pose_update::pose_update(
            start.rotation.map(|r| r.map(f64::from)),
            start.translation.map(f64::from),
            tau.map(f64::from),
        );
        for i in 0..3 {
            assert!(
                (got.1[i] as f64 - want.1[i]).abs() < 1e-5,
                "translation {:?} vs {:?}",
                got.1,
                want.1
            );
            for j in 0..3 {
                assert!(
                    (got.0[i][j] as f64 - want.0[i][j]).abs() < 1e-5,
                    "rotation {:?} vs {:?}",
                    got.0,
                    want.0
                );
            }
        }
    }
}

#[test]
fn a_target_is_rewritten_in_place_and_checks_its_size() {
    let gpu = common::gpu();
    let t = Target::upload(&gpu, 2, 1, &[[0.1; 3], [0.2; 3]], &[1.0, 2.0]).unwrap();
    t.write(&gpu, &[[0.5, 0.6, 0.7], [0.8, 0.9, 1.0]], &[3.0, 0.0])
        .unwrap();
    let got = gpu.read::<[f32; 4]>(&t.rgbd, 2).unwrap();
    assert_eq!(got, vec![[0.5, 0.6, 0.7, 3.0], [0.8, 0.9, 1.0, 0.0]]);
    let e = t.write(&gpu, &[[0.0; 3]], &[1.0]).unwrap_err().to_string();
    assert!(e.contains("2×1") && e.contains("1 colours"), "{e}");
    assert!(Target::upload(&gpu, 3, 1, &[[0.0; 3]], &[1.0]).is_err());
}

/// The host path tracking and mapping run on: once an optimiser has stepped at a size, a
/// tracking frame (pose reset, pose buffer, steps) and mapping steps create no buffer and no
/// bind group, and every step is exactly one submission; a readback reuses its staging buffer.
#[test]
fn steps_after_warm_up_create_nothing_and_submit_once() {
    let gpu = common::gpu();
    let scene = wall(3000, 11);
    let truth = camera();
    let mut r = Renderer::new(&gpu);
    let target = target_of(&mut r, &scene, &truth);
    let mut start = truth;
    start.translation = [0.01, -0.01, 0.0];
    let g = GpuGaussians::upload(&gpu, &scene).unwrap();
    let opts = RenderOptions::default();
    let mut opt = Optimizer::new(&gpu, &g, &start, &opts).unwrap();
    let loss = LossRgbdConfig::default();
    let lr = LearningRates::default();
    let track = |opt: &mut Optimizer, steps: usize| {
        opt.reset_pose_state(1.0);
        let pose = opt.pose_buffer(&start);
        for _ in 0..steps {
            opt.step_pose(&g, &start, &opts, &pose, &target, &loss, 1e-3)
                .unwrap();
        }
    };
    // Warm-up: the first frame and step allocate what every later one reuses.
    track(&mut opt, 2);
    opt.step_gaussians(&g, &truth, &opts, &target, &loss, &lr)
        .unwrap();
    opt.sync().unwrap();

    let before = gpu.counters();
    let t0 = std::time::Instant::now();
    for _ in 0..3 {
        track(&mut opt, 4);
    }
    gpu.wait();
    let tracking = t0.elapsed().as_secs_f64() / 12.0;
    assert_eq!(
        gpu.counters() - before,
        GpuCounters {
            submissions: 12,
            buffers_created: 0,
            bind_groups_created: 0,
        },
        "3 tracked frames of 4 steps"
    );

    let before = gpu.counters();
    let t0 = std::time::Instant::now();
    for _ in 0..4 {
        opt.step_gaussians(&g, &truth, &opts, &target, &loss, &lr)
            .unwrap();
    }
    gpu.wait();
    let mapping = t0.elapsed().as_secs_f64() / 4.0;
    assert_eq!(
        gpu.counters() - before,
        GpuCounters {
            submissions: 4,
            buffers_created: 0,
            bind_groups_created: 0,
        },
        "4 mapping steps"
    );

    // Two reads of the loss ring and the intersection count: two submissions each, and the
    // staging buffers of the warm-up's sync are reused.
    let before = gpu.counters();
    let losses = opt.sync().unwrap();
    opt.sync().unwrap();
    let d = gpu.counters() - before;
    assert_eq!((d.submissions, d.buffers_created), (4, 0), "{d:?}");
    assert!(losses.iter().all(|l| l.is_finite()), "{losses:?}");
    let mapping_gpu = opt.renderer.last_gpu_times().unwrap();
    track(&mut opt, 1);
    let tracking_gpu = opt.renderer.last_gpu_times().unwrap();
    eprintln!(
        "{}: {} Gaussians at {}x{}, {} intersections: tracking step {:.1} ms (GPU fwd, bwd {:?}), mapping step {:.1} ms (GPU fwd, bwd {:?})",
        gpu.describe(),
        g.len,
        truth.width,
        truth.height,
        opt.renderer.last_stats().intersections,
        tracking * 1e3,
        tracking_gpu,
        mapping * 1e3,
        mapping_gpu,
    );
}
