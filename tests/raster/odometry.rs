//! The odometry kernels against their f64 references, the references' Jacobians against
//! central finite differences, and the whole alignment recovering a known motion.
//!
//! Tolerances:
//! - pyramid: 1e-5 absolute (one f32 luma, a 4-term mean, a difference of two f32s);
//! - system: 2e-3 relative to each block's largest entry (sums of ~10³ f32 products in a
//!   tree vs f64), exposure sums likewise;
//! - solve: 1e-4 absolute on the pose entries (a 6×6 f32 Cholesky of a well-conditioned
//!   system);
//! - Jacobians vs finite differences (ε = 1e-6, f64): point-to-plane 1e-5 relative (the
//!   association is fixed under ±ε); photometric 3e-2 relative to the row's largest entry (the
//!   Jacobian uses interpolated central-difference gradients, the finite difference the
//!   bilinear surface itself: they agree to O(h²) on the smooth test image, not exactly).

// Index loops mirror the matrix formulas.
#![allow(clippy::needless_range_loop)]

mod common;

use rand::{Rng, SeedableRng};
use xgs_raster::kernels::layout::{
    ODOMETRY_SYSTEM_LEN, ODOMETRY_UNOBSERVED, OdometryParams, OdometryState,
};
use xgs_raster::kernels::odometry_pyramid::{OdometryPyramid, OdometryPyramidBindings};
use xgs_raster::kernels::odometry_solve::OdometrySolve;
use xgs_raster::kernels::odometry_system::{
    OdometrySystem, OdometrySystemBindings, partials_bytes, system_groups,
};
use xgs_raster::odometry::{Odometry, OdometryConfig, column_major, row_major};
use xgs_raster::reference::odometry_pyramid::{
    odometry_base, odometry_downsample, odometry_gradients,
};
use xgs_raster::reference::odometry_solve::{OdometryState64, odometry_solve, se3_exp_matrix};
use xgs_raster::reference::odometry_system::{
    OdometryLevel, OdometryWeights, odometry_residuals, odometry_system,
};
use xgs_raster::{GpuContext, GpuGaussians, RenderOptions, Renderer, wgpu};

fn buffer(gpu: &GpuContext, bytes: &[u8], usage: wgpu::BufferUsages) -> wgpu::Buffer {
    use wgpu::util::DeviceExt;
    gpu.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: None,
            contents: bytes,
            usage: usage | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        })
}

fn storage(gpu: &GpuContext, bytes: &[u8]) -> wgpu::Buffer {
    buffer(gpu, bytes, wgpu::BufferUsages::STORAGE)
}

fn uniform(gpu: &GpuContext, p: &OdometryParams) -> wgpu::Buffer {
    buffer(gpu, bytemuck::bytes_of(p), wgpu::BufferUsages::UNIFORM)
}

fn run(gpu: &GpuContext, f: impl FnOnce(&mut wgpu::ComputePass)) {
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        f(&mut pass);
    }
    gpu.queue.submit([enc.finish()]);
}

fn weights() -> OdometryWeights {
    OdometryWeights {
        photometric_sigma: 0.03,
        geometric_sigma: 0.01,
        photometric_weight: 1.0,
        geometric_weight: 0.7,
        huber_k: 1.345,
        max_point_distance: 0.3,
        min_depth: 0.05,
    }
}

fn params(w: u32, h: u32, step: u32) -> OdometryParams {
    let wt = weights();
    OdometryParams {
        fx: 0.9 * w as f32,
        fy: 0.9 * w as f32,
        cx: 0.48 * w as f32,
        cy: 0.52 * h as f32,
        width: w,
        height: h,
        step,
        groups: system_groups(w * h),
        partials: system_groups(w * h),
        alpha_threshold: 0.9,
        photometric_sigma: wt.photometric_sigma as f32,
        geometric_sigma: wt.geometric_sigma as f32,
        photometric_weight: wt.photometric_weight as f32,
        geometric_weight: wt.geometric_weight as f32,
        huber_k: wt.huber_k as f32,
        max_point_distance: wt.max_point_distance as f32,
        min_depth: wt.min_depth as f32,
        convergence: 1e-7,
        lambda_init: 1e-3,
        depth_merge: 0.05,
        ..Default::default()
    }
}

#[test]
fn pyramid_matches_reference() {
    let gpu = common::gpu();
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let (w, h) = (37u32, 22u32);
    let px = (w * h) as usize;
    let rgbd: Vec<[f32; 4]> = (0..px)
        .map(|i| {
            let a: f32 = if i % 7 == 0 {
                0.5
            } else {
                rng.random_range(0.9..1.0)
            };
            [
                rng.random(),
                rng.random(),
                rng.random(),
                a * rng.random_range(0.5..3.0),
            ]
        })
        .collect();
    let t: Vec<f32> = (0..px)
        .map(|i| {
            if i % 7 == 0 {
                0.5
            } else {
                rng.random_range(0.0..0.1)
            }
        })
        .collect();
    let observed: Vec<[f32; 4]> = (0..px)
        .map(|i| {
            let z = match i % 5 {
                0 => 0.0,
                1 => f32::NAN,
                _ => rng.random_range(0.5..3.0),
            };
            // Some pixels without an observation (negative colour).
            let c: f32 = if i % 11 == 3 { -1.0 } else { rng.random() };
            [c, rng.random(), rng.random(), z]
        })
        .collect();
    let (w1, h1) = (w / 2, h / 2);
    let total = px + (w1 * h1) as usize;
    let zeros = vec![0u8; total * 8];
    let b_rgbd = storage(&gpu, bytemuck::cast_slice(&rgbd));
    let b_t = storage(&gpu, bytemuck::cast_slice(&t));
    let b_obs = storage(&gpu, bytemuck::cast_slice(&observed));
    let (b_ref, b_o, b_g) = (
        storage(&gpu, &zeros),
        storage(&gpu, &zeros),
        storage(&gpu, &zeros),
    );
    let kernel = OdometryPyramid::new(&gpu);
    let p0 = uniform(&gpu, &params(w, h, 0));
    let p1 = uniform(
        &gpu,
        &OdometryParams {
            offset: w * h,
            src_width: w,
            src_height: h,
            ..params(w1, h1, 0)
        },
    );
    let b = OdometryPyramidBindings {
        rgbd_from_pixel: &b_rgbd,
        t_from_pixel: &b_t,
        observed_rgbd_from_pixel: &b_obs,
        reference_from_pixel: &b_ref,
        observed_from_pixel: &b_o,
        observed_gradient_from_pixel: &b_g,
    };
    let g0 = kernel.bind(&gpu, p0.as_entire_binding(), &b);
    let g1 = kernel.bind(&gpu, p1.as_entire_binding(), &b);
    run(&gpu, |pass| {
        kernel.dispatch_base(pass, &g0, w * h);
        kernel.dispatch_gradients(pass, &g0, w * h);
        kernel.dispatch_downsample(pass, &g1, w1 * h1);
        kernel.dispatch_gradients(pass, &g1, w1 * h1);
    });
    let gpu_ref: Vec<[f32; 2]> = gpu.read(&b_ref, total).unwrap();
    let gpu_obs: Vec<[f32; 2]> = gpu.read(&b_o, total).unwrap();
    let gpu_grad: Vec<[f32; 2]> = gpu.read(&b_g, total).unwrap();

    let (r0, o0) = odometry_base(&rgbd, &t, &observed, 0.9);
    let r1 = odometry_downsample(&r0, w, h, 0.05);
    let o1 = odometry_downsample(&o0, w, h, 0.05);
    let want_ref: Vec<[f64; 2]> = r0.iter().chain(&r1).copied().collect();
    let want_obs: Vec<[f64; 2]> = o0.iter().chain(&o1).copied().collect();
    let want_grad: Vec<[f64; 2]> = odometry_gradients(&o0, w, h)
        .into_iter()
        .chain(odometry_gradients(&o1, w1, h1))
        .collect();
    for (name, got, want) in [
        ("reference", &gpu_ref, &want_ref),
        ("observed", &gpu_obs, &want_obs),
        ("gradient", &gpu_grad, &want_grad),
    ] {
        for (i, (g, w)) in got.iter().zip(want.iter()).enumerate() {
            for c in 0..2 {
                assert!(
                    (f64::from(g[c]) - w[c]).abs() < 1e-5,
                    "{name}[{i}][{c}]: gpu {} reference {}",
                    g[c],
                    w[c]
                );
            }
        }
    }
    // Some depth edges and holes were exercised, and unobserved pixels on both levels.
    assert!(want_ref.iter().any(|r| r[1] == 0.0) && want_obs.iter().any(|r| r[1] == 0.0));
    assert!(o0.iter().any(|o| o[0] < 0.0) && o1.iter().any(|o| o[0] < 0.0));
    assert!(o1.iter().any(|o| o[0] >= 0.0));
}

/// A smooth level: a tilted, bumpy surface seen by both cameras, with a smooth texture.
struct Scene {
    w: u32,
    h: u32,
    reference: Vec<[f64; 2]>,
    observed: Vec<[f64; 2]>,
    gradient: Vec<[f64; 2]>,
}

fn smooth_scene(w: u32, h: u32, linear: bool) -> Scene {
    let tex = |x: f64, y: f64| 0.5 + 0.25 * (0.21 * x).sin() + 0.2 * (0.17 * y + 0.3).cos();
    // Linear where the Jacobian test looks: bilinear interpolation and central differences are
    // exact for it, so analytic and finite-difference Jacobians must agree to rounding.
    let tex = |x: f64, y: f64| {
        if linear {
            0.1 + 0.011 * x + 0.007 * y
        } else {
            tex(x, y)
        }
    };
    let depth = |x: f64, y: f64| 1.5 + 0.004 * x - 0.003 * y + 0.05 * (0.1 * x).sin();
    let mut reference = Vec::new();
    let mut observed = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let (xf, yf) = (f64::from(x), f64::from(y));
            reference.push([tex(xf + 0.4, yf - 0.3), depth(xf, yf)]);
            let z = if (x + 3 * y) % 13 == 0 {
                0.0
            } else {
                depth(xf + 0.3, yf)
            };
            // Not where the Jacobians are checked: a border and a corner without observations
            // (an undistorted frame's), which no photometric footprint may touch.
            if !linear && (x < 3 || (x + 6 > w && y + 5 > h)) {
                observed.push([ODOMETRY_UNOBSERVED, 0.0]);
                continue;
            }
            observed.push([tex(xf, yf), z]);
        }
    }
    let gradient = odometry_gradients(&observed, w, h);
    Scene {
        w,
        h,
        reference,
        observed,
        gradient,
    }
}

fn level<'a>(s: &'a Scene, p: &OdometryParams) -> OdometryLevel<'a> {
    OdometryLevel {
        fx: f64::from(p.fx),
        fy: f64::from(p.fy),
        cx: f64::from(p.cx),
        cy: f64::from(p.cy),
        width: s.w,
        height: s.h,
        reference: &s.reference,
        observed: &s.observed,
        gradient: &s.gradient,
    }
}

fn small_pose() -> [[f64; 4]; 4] {
    se3_exp_matrix([0.004, -0.003, 0.006, 0.003, -0.004, 0.002])
}

fn f32s(v: &[[f64; 2]]) -> Vec<[f32; 2]> {
    v.iter().map(|p| p.map(|x| x as f32)).collect()
}

fn flat(v: &[[f32; 4]]) -> Vec<f64> {
    v.iter().flatten().map(|&x| f64::from(x)).collect()
}

#[test]
fn system_and_solve_match_reference() {
    let gpu = common::gpu();
    let s = smooth_scene(41, 33, false);
    let p = params(s.w, s.h, 0);
    let pose = small_pose();
    // The unobserved pixels cost photometric residuals the fully observed scene has.
    let photometric = |s: &Scene| {
        odometry_residuals(&level(s, &p), &weights(), &pose)
            .iter()
            .filter(|r| !r.geometric)
            .count()
    };
    let seen = smooth_scene(41, 33, true);
    let seen = Scene {
        observed: s
            .observed
            .iter()
            .zip(&seen.observed)
            .map(|(a, b)| if a[0] < 0.0 { [0.5, b[1]] } else { *a })
            .collect(),
        ..seen
    };
    assert!(
        photometric(&s) + 100 < photometric(&seen),
        "{} vs {}",
        photometric(&s),
        photometric(&seen)
    );
    let b_ref = storage(&gpu, bytemuck::cast_slice(&f32s(&s.reference)));
    let b_obs = storage(&gpu, bytemuck::cast_slice(&f32s(&s.observed)));
    let b_grad = storage(&gpu, bytemuck::cast_slice(&f32s(&s.gradient)));
    let state = OdometryState {
        pose: column_major(&pose),
        accepted: column_major(&pose),
        ..Default::default()
    };
    let b_state = storage(&gpu, bytemuck::bytes_of(&state));
    let b_partials = storage(&gpu, &vec![0u8; partials_bytes() as usize]);
    let (system, solve) = (OdometrySystem::new(&gpu), OdometrySolve::new(&gpu));
    let mut want = OdometryState64::new(pose);
    let l = level(&s, &p);
    // The reference linearises where the GPU did (its proposals drift from the reference's
    // by f32 rounding, and a system is only comparable at one pose).
    let mut evaluated_at = pose;
    // Step 0 (accepted unconditionally), then two more: the LM logic runs both ways.
    for step in 0..3 {
        let pu = uniform(&gpu, &OdometryParams { step, ..p });
        let sbg = system.bind(
            &gpu,
            OdometrySystemBindings {
                params: pu.as_entire_binding(),
                reference_from_pixel: &b_ref,
                observed_from_pixel: &b_obs,
                observed_gradient_from_pixel: &b_grad,
                state: &b_state,
                system_partial_from_workgroup: &b_partials,
            },
        );
        let vbg = solve.bind(&gpu, pu.as_entire_binding(), &b_partials, &b_state);
        run(&gpu, |pass| {
            system.dispatch(pass, &sbg, p.groups);
            solve.dispatch(pass, &vbg);
        });
        let got: OdometryState = gpu.read::<OdometryState>(&b_state, 1).unwrap()[0];
        let g_sys = flat(&got.system);
        // The system is compared where both linearise at the same pose (step 0); later steps
        // feed the GPU's own system to the reference solve, so the LM logic is compared
        // without the f32 drift of the poses between them.
        let sys = if step == 0 {
            odometry_system(&l, &weights(), &evaluated_at)
        } else {
            std::array::from_fn(|i| g_sys[i])
        };
        // The inlier count can differ by a pixel whose residual sits on the threshold.
        let blocks: [(&str, std::ops::Range<usize>); 5] = [
            ("H", 0..21),
            ("g", 21..27),
            ("cost,count", 27..29),
            ("exposure", 29..34),
            ("inliers,candidates", 34..36),
        ];
        for (name, r) in blocks {
            let scale = sys[r.clone()].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for i in r {
                assert!(
                    (g_sys[i] - sys[i]).abs() <= 2e-3 * scale + 1e-9,
                    "step {step} {name}[{i}]: gpu {} reference {}",
                    g_sys[i],
                    sys[i]
                );
            }
        }
        assert!(sys[28] > 500.0, "too few residuals: {}", sys[28]);
        assert!(
            sys[34] > 100.0 && sys[34] < sys[35],
            "inliers {} of {} candidates",
            sys[34],
            sys[35]
        );
        want.pose = evaluated_at;
        odometry_solve(&mut want, &sys, step, 1e-7, 1e-3);
        let g_pose = row_major(&got.pose);
        evaluated_at = g_pose;
        for i in 0..3 {
            for j in 0..4 {
                assert!(
                    (g_pose[i][j] - want.pose[i][j]).abs() < 1e-4,
                    "step {step} pose[{i}][{j}]: gpu {} reference {}",
                    g_pose[i][j],
                    want.pose[i][j]
                );
            }
        }
        assert_eq!(got.counters[0], want.steps);
        assert_eq!(
            got.counters[2], want.rejected,
            "rejections differ at step {step}"
        );
    }
    assert_eq!(ODOMETRY_SYSTEM_LEN, 36);
}

#[test]
fn jacobians_match_finite_differences() {
    let s = smooth_scene(41, 33, true);
    let p = params(s.w, s.h, 0);
    let l = level(&s, &p);
    let wt = weights();
    let pose = small_pose();
    let base = odometry_residuals(&l, &wt, &pose);
    let (mut photometric, mut geometric) = (0, 0);
    let eps = 1e-6;
    let key = |r: &xgs_raster::reference::odometry_system::Residual| (r.pixel, r.geometric);
    let mut plus_minus = Vec::new();
    for k in 0..6 {
        let mut xi = [0.0; 6];
        xi[k] = eps;
        let plus = odometry_residuals(&l, &wt, &mul(&se3_exp_matrix(xi), &pose));
        xi[k] = -eps;
        let minus = odometry_residuals(&l, &wt, &mul(&se3_exp_matrix(xi), &pose));
        plus_minus.push((plus, minus));
    }
    for r in &base {
        // Border pixels' gradients are one-sided: a first-order approximation, not checked.
        let (x, y) = (r.pixel % s.w, r.pixel / s.w);
        if x < 3 || y < 3 || x + 4 > s.w || y + 4 > s.h {
            continue;
        }
        let mut fd = [0.0; 6];
        let mut ok = true;
        for (k, (plus, minus)) in plus_minus.iter().enumerate() {
            let (Some(a), Some(b)) = (
                plus.iter().find(|q| key(q) == key(r)),
                minus.iter().find(|q| key(q) == key(r)),
            ) else {
                ok = false;
                break;
            };
            fd[k] = (a.r - b.r) / (2.0 * eps);
        }
        if !ok {
            continue;
        }
        let scale = r
            .jacobian
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(1e-12);
        let tol = 1e-5;
        for k in 0..6 {
            assert!(
                (fd[k] - r.jacobian[k]).abs() <= tol * scale,
                "pixel {} {} ∂r/∂ξ{k}: analytic {} finite difference {}",
                r.pixel,
                if r.geometric {
                    "geometric"
                } else {
                    "photometric"
                },
                r.jacobian[k],
                fd[k]
            );
        }
        if r.geometric {
            geometric += 1;
        } else {
            photometric += 1;
        }
    }
    assert!(
        photometric > 500 && geometric > 500,
        "{photometric} / {geometric}"
    );
}

fn mul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut m = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            m[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// World-to-camera of a `Camera`, row-major.
fn world_to_camera(cam: &xgs_raster::Camera) -> [[f64; 4]; 4] {
    let mut m = [[0.0; 4]; 4];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = f64::from(cam.rotation[i][j]);
        }
        m[i][3] = f64::from(cam.translation[i]);
    }
    m[3][3] = 1.0;
    m
}

fn inverse(t: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut m = [[0.0; 4]; 4];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = t[j][i];
        }
        m[i][3] = -(0..3).map(|k| t[k][i] * t[k][3]).sum::<f64>();
    }
    m[3][3] = 1.0;
    m
}

fn with_pose(cam: &xgs_raster::Camera, world_to_cam: &[[f64; 4]; 4]) -> xgs_raster::Camera {
    let mut c = *cam;
    for i in 0..3 {
        for j in 0..3 {
            c.rotation[i][j] = world_to_cam[i][j] as f32;
        }
        c.translation[i] = world_to_cam[i][3] as f32;
    }
    c
}

/// A dense scene of opaque Gaussians covering the view (a wall with bumps).
fn wall(n_side: usize) -> xgs_raster::Gaussians {
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let mut g = xgs_raster::Gaussians::default();
    for i in 0..n_side {
        for j in 0..n_side {
            let x = -1.4 + 2.8 * i as f32 / (n_side - 1) as f32;
            let y = -1.1 + 2.2 * j as f32 / (n_side - 1) as f32;
            let z = 2.0 + 0.25 * (1.7 * x).sin() * (1.3 * y).cos() + 0.1 * x;
            let rgb = [
                0.5 + 0.4 * (3.0 * x).sin(),
                0.5 + 0.4 * (2.5 * y + 1.0).cos(),
                rng.random_range(0.2..0.8),
            ];
            g.push_rgb([x, y, z], [1.0, 0.0, 0.0, 0.0], [-3.3; 3], 4.0, rgb, &[]);
        }
    }
    g
}

/// The observed frame of a render: its colour and depth where alpha > 0.5 — the rendered,
/// alpha-weighted depth, which is what the mapping loss fits to a sensor's depth.
fn observed_of(out: &xgs_raster::RenderOutput) -> Vec<[f32; 4]> {
    out.rgb
        .iter()
        .zip(&out.depth)
        .zip(&out.alpha)
        .map(|((c, &d), &a)| [c[0], c[1], c[2], if a > 0.5 { d } else { 0.0 }])
        .collect()
}

/// Mean image distance (pixels) between the wall's points moved by `a` and by `b`.
fn reprojection_px(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4], cam: &xgs_raster::Camera) -> f64 {
    let (fx, fy, cx, cy) = [cam.fx, cam.fy, cam.cx, cam.cy].map(f64::from).into();
    let mut sum = 0.0;
    let mut n = 0.0;
    for v in (4..cam.height - 4).step_by(4) {
        for u in (4..cam.width - 4).step_by(4) {
            let z = 2.0;
            let p = [
                (f64::from(u) - cx) / fx * z,
                (f64::from(v) - cy) / fy * z,
                z,
                1.0,
            ];
            let proj = |t: &[[f64; 4]; 4]| {
                let q: Vec<f64> = (0..3)
                    .map(|i| (0..4).map(|k| t[i][k] * p[k]).sum())
                    .collect();
                (fx * q[0] / q[2] + cx, fy * q[1] / q[2] + cy)
            };
            let (pa, pb) = (proj(a), proj(b));
            sum += ((pa.0 - pb.0).powi(2) + (pa.1 - pb.1).powi(2)).sqrt();
            n += 1.0;
        }
    }
    sum / n
}

fn pose_error(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> (f64, f64) {
    let d = mul(a, &inverse(b));
    let t = (0..3).map(|i| d[i][3] * d[i][3]).sum::<f64>().sqrt();
    let tr = d[0][0] + d[1][1] + d[2][2];
    (t, ((tr - 1.0) / 2.0).clamp(-1.0, 1.0).acos())
}

#[test]
fn alignment_recovers_a_known_motion() {
    let gpu = common::gpu();
    let (w, h) = (64u32, 48u32);
    let g = GpuGaussians::upload(&gpu, &wall(48)).unwrap();
    let mut renderer = Renderer::new(&gpu);
    let cam = common::camera(w, h);
    let current = world_to_camera(&cam);
    let observed = observed_of(
        &renderer
            .render(&g, &cam, &RenderOptions::default())
            .unwrap(),
    );
    let mut odo = Odometry::new(&gpu, w, h, 3);
    assert_eq!(odo.levels(), 2, "48 rows: levels of ≥ 16 pixels");
    odo.write_observed(&observed).unwrap();

    // One level, a small motion: Gauss–Newton converges within 10 steps.
    let motion = se3_exp_matrix([0.01, -0.008, 0.015, 0.006, -0.008, 0.004]);
    let reference = mul(&motion, &current);
    let ref_cam = with_pose(&cam, &reference);
    renderer
        .render_gpu(&g, &ref_cam, &RenderOptions::default())
        .unwrap();
    let truth = mul(&current, &inverse(&reference));
    let identity = se3_exp_matrix([0.0; 6]);
    let cfg = OdometryConfig {
        iterations: vec![10],
        convergence: 1e-5,
        ..OdometryConfig::default()
    };
    let r = odo
        .align(&renderer, &ref_cam, &identity, &cfg, &[])
        .unwrap();
    let (et, er) = pose_error(&r.current_from_reference, &truth);
    let (t0, r0) = pose_error(&identity, &truth);
    eprintln!(
        "one level: {} steps, {} rejected, converged {}\nerror {et:.2e} m {er:.2e} rad (start {t0:.2e} m {r0:.2e} rad)",
        r.steps, r.rejected, r.converged
    );
    assert!(r.converged, "did not converge in 10 steps");
    assert!(r.steps <= 10);
    // The observed frame is a render from another pose: splats look slightly different, which
    // leaves a floor of about a millimetre (0.04 pixels here) that no step can remove.
    assert!(et < 3e-3 && er < 3e-3, "error {et} m {er} rad");

    // Photometric alone (RGB-only tracking), coarse to fine.
    let cfg = OdometryConfig {
        iterations: vec![10, 10],
        geometric_weight: 0.0,
        ..OdometryConfig::default()
    };
    let r = odo
        .align(&renderer, &ref_cam, &identity, &cfg, &[])
        .unwrap();
    let (et, er) = pose_error(&r.current_from_reference, &truth);
    let px = reprojection_px(&r.current_from_reference, &truth, &cam);
    let px0 = reprojection_px(&identity, &truth, &cam);
    eprintln!(
        "photometric: error {et:.2e} m {er:.2e} rad, {px:.3} px (start {px0:.3} px), {} steps",
        r.steps
    );
    // Colour alone cannot tell a sideways slide from a turn in front of this nearly flat wall
    // (9 mm vs 4.5 mrad at 2 m move it alike): the pose error stays along that direction, the
    // image motion is what it recovers.
    assert!(
        px < 0.1 * px0 && px < 0.1,
        "photometric: {px} px from {px0} px"
    );

    // Coarse to fine from a larger motion.
    let motion = se3_exp_matrix([0.04, -0.03, 0.05, 0.02, -0.03, 0.015]);
    let reference = mul(&motion, &current);
    let ref_cam = with_pose(&cam, &reference);
    renderer
        .render_gpu(&g, &ref_cam, &RenderOptions::default())
        .unwrap();
    let truth = mul(&current, &inverse(&reference));
    // 7 cm and 2° at 2 m is 2 pixels of this 64×48 view: the floor of the render-to-render
    // mismatch is larger here (about 6 mm), still an eighth of the start.
    let (name, tol) = ("rgbd", 1e-2);
    let cfg = OdometryConfig {
        iterations: vec![15, 10],
        geometric_weight: 1.0,
        ..OdometryConfig::default()
    };
    let r = odo
        .align(&renderer, &ref_cam, &identity, &cfg, &[])
        .unwrap();
    let (et, er) = pose_error(&r.current_from_reference, &truth);
    eprintln!("{name}: error {et:.2e} m {er:.2e} rad, {} steps", r.steps);
    assert!(et < tol && er < 0.3 * tol, "{name}: error {et} m {er} rad");
    // The exposure sums see the same radiometry: rendered ≈ observed.
    let [sr, so, _, _, n] = r.exposure_sums;
    assert!(
        n > 100.0 && (sr - so).abs() / n < 0.02,
        "{:?}",
        r.exposure_sums
    );
}
