//! GPU Adam vs the CPU reference (`reference::adam::adam_step`) over several steps with two
//! groups at different learning rates and a frozen one, and Adam minimising a quadratic on the
//! GPU with gradients zeroed after each step.
//!
//! Tolerance: the reference rounds each stored value once from f64; the GPU works in f32, so
//! after k steps m and v agree to `1e-5·(|ref| + Σ|terms|)` (m may cancel to near 0) and values
//! to `1e-5·(|p| + k·lr)` (the step is bounded by about lr per iteration).

// common.rs is shared (not ours to change); its NaN-aware `!(d <= tol)` is deliberate.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
mod common;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use xgs_raster::kernels::adam::{Adam, AdamConfig, AdamState, HostGroup, ParamGroup, adam_steps};
use xgs_raster::reference::adam::{AdamGroup, adam_step};
use xgs_raster::wgpu;

fn group(rng: &mut StdRng, n: usize, lr: f32, frozen: bool) -> HostGroup {
    HostGroup {
        values: (0..n).map(|_| rng.random_range(-2.0..2.0)).collect(),
        m: (0..n).map(|_| rng.random_range(-0.1..0.1)).collect(),
        v: (0..n).map(|_| rng.random_range(0.0..0.01)).collect(),
        lr,
        frozen,
    }
}

#[test]
fn adam_matches_reference_over_steps() {
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(21);
    let sizes = [1000usize, 37, 9];
    let mut gpu_groups = vec![
        group(&mut rng, sizes[0], 0.01, false),
        group(&mut rng, sizes[1], 0.003, false),
        group(&mut rng, sizes[2], 0.1, true),
    ];
    let steps = 6;
    // Gradients of every scale, some exactly 0.
    let grads: Vec<Vec<Vec<f32>>> = (0..steps)
        .map(|_| {
            sizes
                .iter()
                .map(|&n| {
                    (0..n)
                        .map(|i| {
                            if i % 13 == 0 {
                                0.0
                            } else {
                                rng.random_range(-1.0..1.0) * 10f32.powi(rng.random_range(-4..2))
                            }
                        })
                        .collect()
                })
                .collect()
        })
        .collect();
    let mut cpu_groups = gpu_groups.clone();
    let starts = gpu_groups.clone();
    let t0 = 3;
    let cfg = AdamConfig::default();
    adam_steps(&gpu, &mut gpu_groups, &grads, t0, &cfg).unwrap();
    for (k, step_grads) in grads.iter().enumerate() {
        let mut refs: Vec<AdamGroup> = cpu_groups
            .iter_mut()
            .zip(step_grads)
            .map(|(h, g)| AdamGroup {
                params: &mut h.values,
                grads: g,
                m: &mut h.m,
                v: &mut h.v,
                lr: h.lr,
                frozen: h.frozen,
            })
            .collect();
        adam_step(&mut refs, t0 + k as u32, &cfg).unwrap();
    }
    for (i, (g, c)) in gpu_groups.iter().zip(&cpu_groups).enumerate() {
        let lr_bound = steps as f32 * g.lr;
        for j in 0..g.values.len() {
            let (gp, cp) = (g.values[j], c.values[j]);
            assert!(
                (gp - cp).abs() <= 1e-5 * (cp.abs() + lr_bound),
                "group {i}, value {j}: gpu {gp} vs reference {cp}"
            );
            // m can cancel to near 0: its error scales with the terms summed, not with m.
            let mag_m = starts[i].m[j].abs() + grads.iter().map(|s| s[i][j].abs()).sum::<f32>();
            let mag_v = starts[i].v[j] + grads.iter().map(|s| s[i][j].powi(2)).sum::<f32>();
            for (what, a, b, mag) in [("m", g.m[j], c.m[j], mag_m), ("v", g.v[j], c.v[j], mag_v)] {
                assert!(
                    (a - b).abs() <= 1e-5 * (b.abs() + mag),
                    "group {i}, {what}[{j}]: gpu {a:e} vs reference {b:e}"
                );
            }
        }
    }
    // The frozen group did not move; the others did.
    assert_eq!(gpu_groups[2], starts[2]);
    for i in 0..2 {
        let moved = gpu_groups[i]
            .values
            .iter()
            .zip(&starts[i].values)
            .filter(|(a, b)| a != b)
            .count();
        assert!(moved > sizes[i] / 2, "group {i}: only {moved} values moved");
    }
}

fn storage_init(gpu: &xgs_raster::GpuContext, data: &[f32]) -> wgpu::Buffer {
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

/// Minimises `Σ a_k (p_k − c_k)²` with two GPU groups at different learning rates; a frozen
/// third group keeps its values. The gradient buffer is zeroed by each step (checked), then
/// the host writes the next gradient into it.
#[test]
fn adam_minimises_a_quadratic_on_the_gpu() {
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(22);
    let n = 12;
    let a: Vec<f32> = (0..2 * n).map(|_| rng.random_range(0.5..3.0)).collect();
    let c: Vec<f32> = (0..2 * n).map(|_| rng.random_range(-2.0..2.0)).collect();
    let p0: Vec<f32> = (0..2 * n).map(|_| rng.random_range(-2.0..2.0)).collect();
    let values = [storage_init(&gpu, &p0[..n]), storage_init(&gpu, &p0[n..])];
    let grads = [
        storage_init(&gpu, &[0.0; 12]),
        storage_init(&gpu, &[0.0; 12]),
    ];
    let states = [
        AdamState::new(&gpu, n as u32),
        AdamState::new(&gpu, n as u32),
    ];
    let frozen_values = storage_init(&gpu, &[1.5; 4]);
    let frozen_grads = storage_init(&gpu, &[1.0; 4]);
    let frozen_state = AdamState::new(&gpu, 4);
    let loss = |p: &[f32]| -> f32 { (0..2 * n).map(|k| a[k] * (p[k] - c[k]).powi(2)).sum() };
    let start = loss(&p0);
    let mut adam = Adam::new(&gpu);
    let cfg = AdamConfig::default();
    let mut p = p0.clone();
    for t in 1..=3000u32 {
        let g: Vec<f32> = (0..2 * n).map(|k| 2.0 * a[k] * (p[k] - c[k])).collect();
        gpu.queue
            .write_buffer(&grads[0], 0, bytemuck::cast_slice(&g[..n]));
        gpu.queue
            .write_buffer(&grads[1], 0, bytemuck::cast_slice(&g[n..]));
        let decay = 0.999f32.powi(t as i32);
        let groups = [
            ParamGroup {
                values: &values[0],
                grads: &grads[0],
                state: &states[0],
                lr: 0.05 * decay,
                frozen: false,
            },
            ParamGroup {
                values: &values[1],
                grads: &grads[1],
                state: &states[1],
                lr: 0.02 * decay,
                frozen: false,
            },
            ParamGroup {
                values: &frozen_values,
                grads: &frozen_grads,
                state: &frozen_state,
                lr: 0.1,
                frozen: true,
            },
        ];
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        adam.step(&gpu, &mut enc, &groups, t, &cfg, true).unwrap();
        gpu.queue.submit([enc.finish()]);
        p = [
            gpu.read::<f32>(&values[0], n).unwrap(),
            gpu.read::<f32>(&values[1], n).unwrap(),
        ]
        .concat();
        if t == 1 {
            let zeroed = [
                gpu.read::<f32>(&grads[0], n).unwrap(),
                gpu.read::<f32>(&grads[1], n).unwrap(),
            ];
            assert!(
                zeroed.iter().flatten().all(|&x| x == 0.0),
                "grads not zeroed"
            );
            assert_eq!(gpu.read::<f32>(&frozen_grads, 4).unwrap(), vec![1.0; 4]);
        }
    }
    let end = loss(&p);
    assert!(end < 1e-6 * start.max(1.0), "loss {start} -> {end}");
    for k in 0..2 * n {
        assert!((p[k] - c[k]).abs() < 1e-3, "p[{k}] = {} vs {}", p[k], c[k]);
    }
    assert_eq!(gpu.read::<f32>(&frozen_values, 4).unwrap(), vec![1.5; 4]);
    let m = gpu.read::<f32>(&frozen_state.m, 4).unwrap();
    assert!(m.iter().all(|&x| x == 0.0));
}

#[test]
fn adam_rejects_short_buffers() {
    let gpu = common::gpu();
    let values = storage_init(&gpu, &[0.0; 4]);
    let grads = storage_init(&gpu, &[0.0; 4]);
    let state = AdamState::new(&gpu, 100);
    let mut adam = Adam::new(&gpu);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    let group = ParamGroup {
        values: &values,
        grads: &grads,
        state: &state,
        lr: 0.1,
        frozen: false,
    };
    assert!(
        adam.step(&gpu, &mut enc, &[group], 1, &AdamConfig::default(), false)
            .is_err()
    );
    let mut hg = vec![HostGroup {
        values: vec![0.0; 3],
        m: vec![0.0; 2],
        v: vec![0.0; 3],
        lr: 0.1,
        frozen: false,
    }];
    assert!(
        adam_steps(
            &gpu,
            &mut hg,
            &[vec![vec![0.0; 3]]],
            1,
            &AdamConfig::default()
        )
        .is_err()
    );
}
