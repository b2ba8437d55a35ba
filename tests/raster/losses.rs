//! GPU loss kernels vs the CPU reference: `loss_rgbd`, `loss_features` and the `reduce_sum`
//! into the loss history, on random inputs of odd sizes (61×37), with masks, invalid depths and
//! feature widths that are not multiples of 4; plus determinism (bit-identical reruns).
//!
//! Tolerances (f32 GPU vs f64 reference): loss values rel 1e-5 (sums of non-negative terms);
//! L1 gradients rel 1e-5 per entry and exactly 0 where the reference is 0; feature gradients
//! `|gpu − ref| ≤ 1e-5·m` with `m` the size of the pixel's gradient terms (the cosine gradient
//! subtracts two terms and cancels to 0 on target).

// common.rs is shared (not ours to change); its NaN-aware `!(d <= tol)` is deliberate.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
mod common;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use xgs_raster::kernels::loss_features::{
    self, FeatureLossWeights, LossFeatures, LossFeaturesBindings, loss_features,
};
use xgs_raster::kernels::loss_rgbd::{self, LossRgbd, LossRgbdBindings, LossRgbdConfig, loss_rgbd};
use xgs_raster::kernels::reduce_sum::{LossHistory, ReduceSum, partial_count, reduce_params};
use xgs_raster::reference;
use xgs_raster::wgpu;

const W: usize = 61;
const H: usize = 37;

fn rel_close(what: &str, got: f32, want: f64, rel: f64) {
    let err = (f64::from(got) - want).abs();
    assert!(
        err <= rel * want.abs() || (want == 0.0 && got == 0.0),
        "{what}: gpu {got:e} vs reference {want:e} (err {err:e})"
    );
}

struct RgbdCase {
    rgbd: Vec<[f32; 4]>,
    t: Vec<f32>,
    target: Vec<[f32; 4]>,
    weight: Vec<f32>,
}

/// Random render and target; some depths invalid (0, negative, inf, NaN), some pixels exactly on target
/// (gradient 0), alpha kept 1e-3 away from the threshold so f32 and f64 masks agree.
fn rgbd_case(rng: &mut StdRng, n: usize, thr: f32) -> RgbdCase {
    let mut c = RgbdCase {
        rgbd: Vec::new(),
        t: Vec::new(),
        target: Vec::new(),
        weight: Vec::new(),
    };
    for p in 0..n {
        let r: [f32; 4] = [
            rng.random(),
            rng.random(),
            rng.random(),
            rng.random_range(0.0..4.0),
        ];
        let mut t: [f32; 4] = [
            rng.random(),
            rng.random(),
            rng.random(),
            rng.random_range(0.1..4.0),
        ];
        match p % 11 {
            0 => t[3] = 0.0,
            1 => t[3] = -1.0,
            3 => t[3] = f32::INFINITY,
            4 => t[3] = f32::NAN,
            2 => t = r,
            _ => {}
        }
        let mut alpha: f32 = rng.random();
        while (alpha - thr).abs() < 1e-3 {
            alpha = rng.random();
        }
        c.rgbd.push(r);
        c.target.push(t);
        c.t.push(1.0 - alpha);
        c.weight.push(rng.random_range(0.0..2.0));
    }
    c
}

fn to64<const N: usize>(v: &[[f32; N]]) -> Vec<[f64; N]> {
    v.iter().map(|a| a.map(f64::from)).collect()
}

#[test]
fn loss_rgbd_matches_reference() {
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(11);
    let thr = 0.5;
    for n in [W * H, 0, 1, 256, 257] {
        let c = rgbd_case(&mut rng, n, thr);
        let t64: Vec<f64> = c.t.iter().map(|&v| f64::from(v)).collect();
        let w64: Vec<f64> = c.weight.iter().map(|&v| f64::from(v)).collect();
        for (rgb_uses_depth_mask, weighted) in [(false, false), (true, true), (false, true)] {
            let cfg = LossRgbdConfig {
                lambda_rgb: 0.9,
                lambda_depth: 0.1,
                alpha_threshold: f64::from(thr),
                rgb_uses_depth_mask,
            };
            let weight = weighted.then_some(c.weight.as_slice());
            let got = loss_rgbd(&gpu, &c.rgbd, &c.t, &c.target, weight, &cfg).unwrap();
            let (want, want_grad) = reference::loss_rgbd::loss_rgbd(
                &to64(&c.rgbd),
                &t64,
                &to64(&c.target),
                weighted.then_some(w64.as_slice()),
                &cfg,
            )
            .unwrap();
            let case =
                format!("n {n}, depth mask on rgb {rgb_uses_depth_mask}, weighted {weighted}");
            assert!(want > 0.0 || n < 100, "{case}: degenerate case");
            rel_close(&format!("{case}: loss"), got.loss, want, 1e-5);
            for (p, (g, w)) in got.v_rgbd.iter().zip(&want_grad).enumerate() {
                for k in 0..4 {
                    rel_close(&format!("{case}: v_rgbd[{p}][{k}]"), g[k], w[k], 1e-5);
                }
            }
            assert_eq!(got.v_rgbd.len(), n);
            assert!(
                got.v_alpha.iter().all(|&a| a == 0.0),
                "{case}: v_alpha not 0"
            );
            // The cases do exercise the masks and the zero subgradient.
            let masked = (0..n).filter(|&p| want_grad[p][3] == 0.0).count();
            if n > 100 {
                assert!(
                    masked > n / 10 && masked < n - n / 10,
                    "{case}: {masked} masked"
                );
            }
        }
    }
}

#[test]
fn loss_rgbd_rejects_mismatched_sizes() {
    let gpu = common::gpu();
    let px = vec![[0.5f32; 4]; 10];
    let err = loss_rgbd(&gpu, &px, &[0.0; 9], &px, None, &LossRgbdConfig::default());
    assert!(err.is_err());
    let err = loss_rgbd(
        &gpu,
        &px,
        &[0.0; 10],
        &px,
        Some(&[1.0; 3]),
        &LossRgbdConfig::default(),
    );
    assert!(err.is_err());
}

struct FeatureCase {
    f: Vec<f32>,
    t: Vec<f32>,
    valid: Vec<f32>,
}

/// Random features; every 5th pixel masked, one pixel with all-zero rendered features (the
/// norm clamp), one on target.
fn feature_case(rng: &mut StdRng, n: usize, ch: usize) -> FeatureCase {
    let mut f: Vec<f32> = (0..n * ch).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut t: Vec<f32> = (0..n * ch).map(|_| rng.random_range(-1.0..1.0)).collect();
    f[3 * ch..4 * ch].iter_mut().for_each(|v| *v = 0.0);
    let (a, b) = (f[ch..2 * ch].to_vec(), &mut t[ch..2 * ch]);
    b.copy_from_slice(&a);
    let valid = (0..n).map(|p| if p % 5 == 2 { 0.0 } else { 1.0 }).collect();
    FeatureCase { f, t, valid }
}

/// Size of the terms a pixel's feature gradient is made of (the cosine gradient
/// `t/(|f||t|) − cos·f/|f|²` cancels to 0 on target, so its error scales with these).
fn term_magnitude(f: &[f32], t: &[f32], w: FeatureLossWeights, n: usize) -> f64 {
    let norm = |v: &[f32]| v.iter().map(|&x| f64::from(x).powi(2)).sum::<f64>().sqrt();
    let eps = reference::losses::COS_EPS;
    let tmax = t.iter().fold(0.0f64, |m, &x| m.max(f64::from(x).abs()));
    let cos = w.cosine * tmax / (norm(f).max(eps) * norm(t).max(eps));
    (cos + w.l1 / f.len() as f64) / n as f64
}

#[test]
fn loss_features_matches_reference() {
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(12);
    let weights = FeatureLossWeights {
        cosine: 0.7,
        l1: 0.3,
    };
    for ch in [3usize, 16, 64, 5] {
        let n = W * H;
        let c = feature_case(&mut rng, n, ch);
        let got = loss_features(&gpu, &c.f, &c.t, &c.valid, ch as u32, weights).unwrap();
        let f64s = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<_>>();
        let (want, want_grad) = reference::loss_features::loss_features(
            &f64s(&c.f),
            &f64s(&c.t),
            &f64s(&c.valid),
            ch,
            weights,
        )
        .unwrap();
        rel_close(&format!("C {ch}: loss"), got.loss, want, 1e-5);
        let fv = ch.div_ceil(4) * 4;
        assert_eq!(got.v_features.len(), n * fv);
        for p in 0..n {
            let r = &want_grad[p * ch..(p + 1) * ch];
            let g = &got.v_features[p * fv..(p + 1) * fv];
            let scale = term_magnitude(
                &c.f[p * ch..(p + 1) * ch],
                &c.t[p * ch..(p + 1) * ch],
                weights,
                n,
            );
            for k in 0..ch {
                let err = (f64::from(g[k]) - r[k]).abs();
                assert!(
                    err <= 1e-5 * scale,
                    "C {ch}, pixel {p}, channel {k}: gpu {:e} vs reference {:e}",
                    g[k],
                    r[k]
                );
            }
            assert!(
                g[ch..].iter().all(|&x| x == 0.0),
                "C {ch}, pixel {p}: padding lane"
            );
            if c.valid[p] == 0.0 {
                assert!(g.iter().all(|&x| x == 0.0), "C {ch}, masked pixel {p}");
            }
        }
    }
}

#[test]
fn loss_features_rejects_bad_input() {
    let gpu = common::gpu();
    let w = FeatureLossWeights {
        cosine: 1.0,
        l1: 0.0,
    };
    assert!(loss_features(&gpu, &[0.0; 9], &[0.0; 9], &[1.0; 3], 0, w).is_err());
    assert!(loss_features(&gpu, &[0.0; 9], &[0.0; 8], &[1.0; 3], 3, w).is_err());
    assert!(loss_features(&gpu, &[0.0; 8], &[0.0; 9], &[1.0; 3], 3, w).is_err());
}

/// Same input twice → bit-identical loss and gradients (no float atomics).
#[test]
fn losses_are_deterministic() {
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(13);
    let n = W * H;
    let c = rgbd_case(&mut rng, n, 0.5);
    let cfg = LossRgbdConfig {
        alpha_threshold: 0.5,
        ..LossRgbdConfig::default()
    };
    let a = loss_rgbd(&gpu, &c.rgbd, &c.t, &c.target, Some(&c.weight), &cfg).unwrap();
    let b = loss_rgbd(&gpu, &c.rgbd, &c.t, &c.target, Some(&c.weight), &cfg).unwrap();
    assert_eq!(a.loss.to_bits(), b.loss.to_bits());
    let bits = |v: &[[f32; 4]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.v_rgbd), bits(&b.v_rgbd));

    let fc = feature_case(&mut rng, n, 16);
    let w = FeatureLossWeights {
        cosine: 0.5,
        l1: 0.5,
    };
    let a = loss_features(&gpu, &fc.f, &fc.t, &fc.valid, 16, w).unwrap();
    let b = loss_features(&gpu, &fc.f, &fc.t, &fc.valid, 16, w).unwrap();
    assert_eq!(a.loss.to_bits(), b.loss.to_bits());
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.v_features), bits(&b.v_features));
}

fn uniform<T: bytemuck::Pod>(gpu: &xgs_raster::GpuContext, value: &T) -> wgpu::Buffer {
    use wgpu::util::DeviceExt;
    gpu.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("test uniform"),
            contents: bytemuck::bytes_of(value),
            usage: wgpu::BufferUsages::UNIFORM,
        })
}

fn storage_init(gpu: &xgs_raster::GpuContext, data: &[f32]) -> wgpu::Buffer {
    use wgpu::util::DeviceExt;
    gpu.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("test partials"),
            contents: bytemuck::cast_slice(data),
            usage: wgpu::BufferUsages::STORAGE,
        })
}

/// `reduce_sum` over partial counts around the workgroup size, into the ring slot of the
/// iteration, overwriting or accumulating: vs the f64 reference (rel 1e-6), other slots
/// untouched, and two reductions into one slot add up.
#[test]
fn reduce_sum_fills_the_loss_history() {
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(14);
    let reduce = ReduceSum::new(&gpu);
    let history = LossHistory::new(&gpu);
    let mut want = vec![0.0f64; LossHistory::SLOTS as usize];
    let mut iteration = 0u64;
    for count in [1usize, 255, 256, 257, 1000, 4099] {
        let partials: Vec<f32> = (0..count).map(|_| rng.random_range(0.0..1.0)).collect();
        let extra: Vec<f32> = (0..7).map(|_| rng.random_range(0.0..1.0)).collect();
        let slot = LossHistory::slot(iteration) as usize;
        let bufs = [storage_init(&gpu, &partials), storage_init(&gpu, &extra)];
        let params = [
            uniform(&gpu, &reduce_params(count as u32, iteration, false)),
            uniform(&gpu, &reduce_params(7, iteration, true)),
        ];
        let bgs = [
            reduce.bind(&gpu, params[0].as_entire_binding(), &bufs[0], &history),
            reduce.bind(&gpu, params[1].as_entire_binding(), &bufs[1], &history),
        ];
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            reduce.dispatch(&mut pass, &bgs[0]);
            reduce.dispatch(&mut pass, &bgs[1]);
        }
        gpu.queue.submit([enc.finish()]);
        want[slot] = reference::reduce_sum::reduce_sum(&partials)
            + reference::reduce_sum::reduce_sum(&extra);
        let got = history.read(&gpu).unwrap();
        for (s, (&g, &w)) in got.iter().zip(&want).enumerate() {
            rel_close(&format!("count {count}, slot {s}"), g, w, 1e-6);
        }
        // Iterations 0, 37, 74 (→ slot 10), …: the ring wraps.
        iteration += 37;
    }
    assert_eq!(LossHistory::slot(64), 0);
    assert_eq!(LossHistory::slot(130), 2);
}

/// `P·C` values → `P·⌈C/4⌉·4` with zero padding lanes (the GPU feature layout).
fn pad(v: &[f32], ch: usize) -> Vec<f32> {
    let fv = ch.div_ceil(4) * 4;
    v.chunks_exact(ch)
        .flat_map(|px| (0..fv).map(move |k| px.get(k).copied().unwrap_or(0.0)))
        .collect()
}

fn storage_zeroed(gpu: &xgs_raster::GpuContext, bytes: usize) -> wgpu::Buffer {
    storage_init(gpu, &vec![0.0f32; bytes / 4])
}

/// The optimiser's use: several iterations recorded into one submission, each summing the RGB-D
/// and the feature loss into its history slot (the second accumulates), with no readback in
/// between; one read of the history at the end matches the reference per iteration.
#[test]
fn losses_accumulate_into_the_history_without_readback() {
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(15);
    let (n, ch) = (W * H, 6usize);
    let pixels = n as u32;
    let fv = ch.div_ceil(4) * 4;
    let rgbd_kernel = LossRgbd::new(&gpu);
    let feature_kernel = LossFeatures::new(&gpu);
    let reduce = ReduceSum::new(&gpu);
    let history = LossHistory::new(&gpu);
    let cfg = LossRgbdConfig {
        alpha_threshold: 0.5,
        ..LossRgbdConfig::default()
    };
    let weights = FeatureLossWeights {
        cosine: 1.0,
        l1: 0.5,
    };
    let first = 70u64; // slots 6, 7, 8
    let mut keep = Vec::new();
    let mut want = Vec::new();
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    for it in first..first + 3 {
        let c = rgbd_case(&mut rng, n, 0.5);
        let fc = feature_case(&mut rng, n, ch);
        let (padded, padded_t) = (pad(&fc.f, ch), pad(&fc.t, ch));
        let rgbd_flat: Vec<f32> = c.rgbd.iter().flatten().copied().collect();
        let target_flat: Vec<f32> = c.target.iter().flatten().copied().collect();
        let partials = partial_count(pixels) as usize * 4;
        let b = [
            storage_init(&gpu, &rgbd_flat),
            storage_init(&gpu, &c.t),
            storage_init(&gpu, &target_flat),
            storage_zeroed(&gpu, n * 16),
            storage_zeroed(&gpu, n * 4),
            storage_zeroed(&gpu, partials),
            storage_init(&gpu, &padded),
            storage_init(&gpu, &padded_t),
            storage_init(&gpu, &fc.valid),
            storage_zeroed(&gpu, n * fv * 4),
            storage_zeroed(&gpu, partials),
        ];
        let u = [
            uniform(&gpu, &loss_rgbd::loss_params(&cfg, pixels, false)),
            uniform(&gpu, &reduce_params(partial_count(pixels), it, false)),
            uniform(
                &gpu,
                &loss_features::loss_params(weights, pixels, ch as u32),
            ),
            uniform(&gpu, &reduce_params(partial_count(pixels), it, true)),
        ];
        let bgs = [
            rgbd_kernel.bind(
                &gpu,
                LossRgbdBindings {
                    params: u[0].as_entire_binding(),
                    rgbd_from_pixel: &b[0],
                    t_from_pixel: &b[1],
                    target_rgbd_from_pixel: &b[2],
                    weight_from_pixel: None,
                    v_rgbd_from_pixel: &b[3],
                    v_alpha_from_pixel: &b[4],
                    loss_partial_from_workgroup: &b[5],
                },
            ),
            reduce.bind(&gpu, u[1].as_entire_binding(), &b[5], &history),
            feature_kernel.bind(
                &gpu,
                LossFeaturesBindings {
                    params: u[2].as_entire_binding(),
                    features_from_pixel: &b[6],
                    target_features_from_pixel: &b[7],
                    feature_valid_from_pixel: &b[8],
                    v_features_from_pixel: &b[9],
                    loss_partial_from_workgroup: &b[10],
                },
            ),
            reduce.bind(&gpu, u[3].as_entire_binding(), &b[10], &history),
        ];
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            rgbd_kernel.dispatch(&mut pass, &bgs[0], pixels);
            reduce.dispatch(&mut pass, &bgs[1]);
            feature_kernel.dispatch(&mut pass, &bgs[2], pixels);
            reduce.dispatch(&mut pass, &bgs[3]);
        }
        let f64s = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<_>>();
        let t64 = f64s(&c.t);
        let (l_rgbd, _) =
            reference::loss_rgbd::loss_rgbd(&to64(&c.rgbd), &t64, &to64(&c.target), None, &cfg)
                .unwrap();
        let (l_feat, _) = reference::loss_features::loss_features(
            &f64s(&fc.f),
            &f64s(&fc.t),
            &f64s(&fc.valid),
            ch,
            weights,
        )
        .unwrap();
        want.push((LossHistory::slot(it) as usize, l_rgbd + l_feat));
        keep.push((b, u, bgs));
    }
    gpu.queue.submit([enc.finish()]);
    let got = history.read(&gpu).unwrap();
    for (slot, w) in want {
        rel_close(&format!("slot {slot}"), got[slot], w, 1e-5);
    }
    assert!(got[..6].iter().chain(&got[9..]).all(|&x| x == 0.0));
}
