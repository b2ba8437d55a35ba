//! The `pose_update` kernel against `reference::pose_update::pose_update_scaled` on random
//! steps from random poses, for rotation scales k = 1 and 3 (and 0 / negative, which mean 1):
//! rotation, translation and camera centre, τ[0..6] zeroed, τ[6] kept, τ[7] the applied
//! step's norm ‖(ρ, k·θ)‖. A second dispatch on the zeroed τ must leave the pose and report 0.
//!
//! Tolerance: 1e-5 absolute on rotation entries and translations of order 1 (f32 with
//! re-orthonormalisation, as the optim test's), 1e-6 relative on the norm (one f32 sqrt of a
//! sum of six squares).

mod common;

use rand::{Rng, SeedableRng};
use xgs_raster::kernels::layout::CameraPose;
use xgs_raster::kernels::pose_buffer;
use xgs_raster::kernels::pose_update::PoseUpdate;
use xgs_raster::reference::pose_update::{pose_update, pose_update_scaled};
use xgs_raster::{Camera, GpuContext, wgpu};

const ID: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn tau_buffer(gpu: &GpuContext, tau: &[f32; 8]) -> wgpu::Buffer {
    use wgpu::util::DeviceExt;
    gpu.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("tau"),
            contents: bytemuck::cast_slice(tau),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
        })
}

fn run(gpu: &GpuContext, kernel: &PoseUpdate, pose: &wgpu::Buffer, tau: &wgpu::Buffer) {
    let bg = kernel.bind(gpu, pose, tau);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        kernel.dispatch(&mut pass, &bg);
    }
    gpu.queue.submit([enc.finish()]);
}

/// (row-major rotation, translation, centre) of a pose buffer.
fn read_pose(gpu: &GpuContext, pose: &wgpu::Buffer) -> ([[f32; 3]; 3], [f32; 3], [f32; 3]) {
    let v = gpu.read::<CameraPose>(pose, 1).unwrap()[0];
    let c = v.center;
    let v = v.view;
    let r = [0, 1, 2].map(|i| [v[0][i], v[1][i], v[2][i]]);
    (r, [v[3][0], v[3][1], v[3][2]], [c[0], c[1], c[2]])
}

fn assert_pose(
    what: &str,
    got: &([[f32; 3]; 3], [f32; 3], [f32; 3]),
    rot: &[[f64; 3]; 3],
    t: &[f64; 3],
) {
    for i in 0..3 {
        let centre: f64 = -(0..3).map(|m| rot[m][i] * t[m]).sum::<f64>();
        assert!(
            (f64::from(got.1[i]) - t[i]).abs() < 1e-5,
            "{what}: translation {:?} vs {t:?}",
            got.1
        );
        assert!(
            (f64::from(got.2[i]) - centre).abs() < 1e-5,
            "{what}: centre {:?}, component {i} should be {centre}",
            got.2
        );
        for j in 0..3 {
            assert!(
                (f64::from(got.0[i][j]) - rot[i][j]).abs() < 1e-5,
                "{what}: rotation {:?} vs {rot:?}",
                got.0
            );
        }
    }
}

#[test]
fn scaled_pose_update_matches_reference() {
    let gpu = common::gpu();
    let kernel = PoseUpdate::new(&gpu);
    let mut rng = rand::rngs::StdRng::seed_from_u64(17);
    let cam0 = Camera::identity(8, 8, 8.0, 8.0, 4.0, 4.0);
    for &k in &[1.0f32, 3.0, 0.0, -2.0] {
        for trial in 0..4 {
            // A random start pose, away from the identity.
            let start_tau: [f64; 6] = std::array::from_fn(|_| rng.random_range(-0.8..0.8));
            let (r0, t0) = pose_update(ID, [0.0; 3], start_tau);
            let mut cam = cam0;
            cam.rotation = r0.map(|r| r.map(|v| v as f32));
            cam.translation = t0.map(|v| v as f32);
            // Steps of tracking size, and (last trial) a tiny one on the series branch.
            let mag = if trial == 3 { 1e-5 } else { 0.1 };
            let mut tau8 = [0.0f32; 8];
            for v in tau8.iter_mut().take(6) {
                *v = rng.random_range(-mag..mag);
            }
            tau8[6] = k;
            tau8[7] = 123.0; // must be overwritten
            let pose = pose_buffer(&gpu, &cam);
            let tau = tau_buffer(&gpu, &tau8);
            run(&gpu, &kernel, &pose, &tau);

            let step: [f64; 6] = std::array::from_fn(|i| f64::from(tau8[i]));
            let (rot, t, norm) = pose_update_scaled(
                cam.rotation.map(|r| r.map(f64::from)),
                cam.translation.map(f64::from),
                step,
                f64::from(k),
            );
            let what = format!("k {k}, trial {trial}");
            let got = read_pose(&gpu, &pose);
            assert_pose(&what, &got, &rot, &t);
            let out = gpu.read::<f32>(&tau, 8).unwrap();
            assert_eq!(&out[..6], &[0.0; 6], "{what}: τ not zeroed");
            assert_eq!(out[6].to_bits(), k.to_bits(), "{what}: τ[6] changed");
            assert!(
                (f64::from(out[7]) - norm).abs() <= 1e-6 * norm,
                "{what}: τ[7] = {} vs norm {norm}",
                out[7]
            );
            if k == 3.0 && trial < 3 {
                // The scale did act: the unscaled step lands elsewhere.
                let (r1, _) = pose_update(
                    cam.rotation.map(|r| r.map(f64::from)),
                    cam.translation.map(f64::from),
                    step,
                );
                let diff = (0..9)
                    .map(|e| (r1[e / 3][e % 3] - rot[e / 3][e % 3]).abs())
                    .fold(0.0, f64::max);
                assert!(diff > 1e-3, "{what}: k had no effect ({diff:e})");
            }

            // Again, on the zeroed τ: nothing moves and the step norm reads 0.
            run(&gpu, &kernel, &pose, &tau);
            let again = read_pose(&gpu, &pose);
            assert_pose(&format!("{what}, second step"), &again, &rot, &t);
            let out = gpu.read::<f32>(&tau, 8).unwrap();
            assert_eq!(out[7], 0.0, "{what}: second step norm");
            assert_eq!(out[6].to_bits(), k.to_bits(), "{what}: τ[6] changed");
        }
    }
}
