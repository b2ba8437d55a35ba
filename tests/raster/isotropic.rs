//! The `isotropic` kernel against `reference::isotropic::isotropic` on random log-scales, added
//! into random pre-existing gradients (so overwriting instead of adding fails), with NaN in
//! the padding lane of the log-scales (never read) and a marker in the gradient's (kept).
//! Isotropic Gaussians get exactly nothing added; two dispatches add twice; bad inputs are
//! errors.
//!
//! Tolerance: `|gpu − (pre + ref)| ≤ 1e-5·(|pre| + |ref|)`: f32 `exp` (a few ulps over
//! log-scales in [−6, 1]) and one rounding per product and sum. Random rows keep every
//! deviation `s_j − s̄` beyond 1e-3·s̄ (checked), so f32 rounding cannot flip a sign.

mod common;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use xgs_raster::kernels::isotropic::{Isotropic, isotropic};
use xgs_raster::reference::isotropic::{deviations, isotropic as reference};
use xgs_raster::{GpuContext, wgpu};

/// Random vec4-padded log-scales (w = NaN): mostly smooth rows, every 7th isotropic, every
/// 11th with two equal axes.
fn log_scales(rng: &mut StdRng, n: usize) -> Vec<[f32; 4]> {
    (0..n)
        .map(|i| {
            if i % 7 == 3 {
                let v = rng.random_range(-6.0..1.0);
                return [v, v, v, f32::NAN];
            }
            if i % 11 == 5 {
                let (a, b) = (rng.random_range(-6.0..1.0), rng.random_range(-6.0..1.0));
                return [a, b, a, f32::NAN];
            }
            loop {
                let ls: [f32; 3] = std::array::from_fn(|_| rng.random_range(-6.0..1.0));
                let s = ls.map(|v| f64::from(v).exp());
                let mean = (s[0] + s[1] + s[2]) / 3.0;
                if deviations(s).iter().all(|d| d.abs() > 1e-3 * mean) {
                    return [ls[0], ls[1], ls[2], f32::NAN];
                }
            }
        })
        .collect()
}

fn storage_init(gpu: &GpuContext, data: &[[f32; 4]]) -> wgpu::Buffer {
    use wgpu::util::DeviceExt;
    gpu.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("test buffer"),
            contents: bytemuck::cast_slice(data),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
        })
}

#[test]
fn isotropic_adds_the_reference_gradient() {
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(31);
    // More than one workgroup of 256, with a partial last one.
    let n = 300;
    let weight = 10.0f32;
    let ls = log_scales(&mut rng, n);
    let ls64: Vec<[f64; 3]> = ls
        .iter()
        .map(|l| [0, 1, 2].map(|j| f64::from(l[j])))
        .collect();
    let (value, grad) = reference(&ls64, f64::from(weight));
    assert!(value > 0.0);
    // Pre-existing gradients of the same size as the added ones, and a marker in lane 3.
    let k = f64::from(weight) / (3 * n) as f64;
    let pre: Vec<[f32; 4]> = ls64
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let mut p = [0, 1, 2].map(|j| (rng.random_range(-1.0..1.0) * k * l[j].exp()) as f32);
            if i % 13 == 0 {
                p = [0.0; 3];
            }
            if i % 11 == 5 {
                p[2] = p[0];
            }
            [p[0], p[1], p[2], 1000.0 + i as f32]
        })
        .collect();
    let got = isotropic(&gpu, &ls, &pre, weight).unwrap();
    assert_eq!(got.len(), n);
    let mut changed = 0;
    for i in 0..n {
        assert_eq!(got[i][3], pre[i][3], "{i}: padding lane changed");
        for j in 0..3 {
            let (p, r) = (f64::from(pre[i][j]), grad[i][j]);
            let want = p + r;
            let g = f64::from(got[i][j]);
            assert!(
                (g - want).abs() <= 1e-5 * (p.abs() + r.abs()),
                "[{i}][{j}]: gpu {g:e} vs pre {p:e} + reference {r:e}"
            );
            if i % 7 == 3 {
                assert_eq!(got[i][j], pre[i][j], "[{i}][{j}]: isotropic got a gradient");
            }
            if r.abs() > 0.1 * p.abs() && got[i][j] != pre[i][j] {
                changed += 1;
            }
        }
        if i % 11 == 5 && i % 7 != 3 {
            // Two equal axes (and equal pre-existing values): the same arithmetic on both.
            assert_eq!(got[i][0], got[i][2], "row {i}");
        }
    }
    assert!(
        changed > 2 * n,
        "only {changed} entries received a gradient"
    );
}

/// `encode` twice into the same buffer (two submissions) adds twice; count 0 and weight 0
/// record nothing; short buffers and bad weights are errors.
#[test]
fn isotropic_encode_accumulates_and_checks_inputs() {
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(32);
    let n = 20;
    let ls = log_scales(&mut rng, n);
    let zeros = vec![[0.0f32; 4]; n];
    let once = isotropic(&gpu, &ls, &zeros, 2.0).unwrap();
    let ls_buf = storage_init(&gpu, &ls);
    let v_buf = storage_init(&gpu, &zeros);
    let mut kernel = Isotropic::new(&gpu);
    for (weight, count) in [(2.0, n as u32), (0.0, n as u32), (5.0, 0), (2.0, n as u32)] {
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        kernel
            .encode(&gpu, &mut enc, &ls_buf, &v_buf, count, weight)
            .unwrap();
        gpu.queue.submit([enc.finish()]);
    }
    let twice = gpu.read::<[f32; 4]>(&v_buf, n).unwrap();
    for i in 0..n {
        for j in 0..3 {
            let want = 2.0 * once[i][j];
            assert!(
                (twice[i][j] - want).abs() <= 1e-6 * want.abs(),
                "[{i}][{j}]: {} vs 2·{}",
                twice[i][j],
                once[i][j]
            );
        }
    }
    assert!(twice.iter().any(|v| v[0] != 0.0));

    let mut enc = gpu.device.create_command_encoder(&Default::default());
    let short = storage_init(&gpu, &zeros[..4]);
    let n32 = n as u32;
    assert!(
        kernel
            .encode(&gpu, &mut enc, &short, &v_buf, n32, 1.0)
            .is_err()
    );
    assert!(
        kernel
            .encode(&gpu, &mut enc, &ls_buf, &short, n32, 1.0)
            .is_err()
    );
    for bad in [f32::NAN, f32::INFINITY, -1.0] {
        assert!(
            kernel
                .encode(&gpu, &mut enc, &ls_buf, &v_buf, n32, bad)
                .is_err()
        );
    }
    assert!(isotropic(&gpu, &ls, &zeros[..3], 1.0).is_err());
}
