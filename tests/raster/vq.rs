//! The EMA vector quantiser on the GPU (`vq_assign` → `vq_accumulate` → `vq_update`) against
//! its f64 reference, and its behaviour: convergence to known clusters, dead-code revival.
//!
//! Tolerances (f32 GPU vs f64 reference on the same f32 inputs): assignments identical except
//! where the reference's two nearest distances are within 1e-4 (a tie in f32); confidences
//! within 1e-4 relative; counts exact; sums, EMA state and codebook within 1e-4 relative to
//! the row's magnitude.

// Index loops mirror the reference formulas.
#![allow(clippy::needless_range_loop)]

mod common;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use xgs_raster::kernels::rasterize::Staging;
use xgs_raster::kernels::vq_assign::NONE;
use xgs_raster::reference::vq_accumulate::vq_accumulate;
use xgs_raster::reference::vq_assign::vq_assign;
use xgs_raster::reference::vq_update::{VqState, VqUpdateConfig, vq_update};
use xgs_raster::vq::{GpuVq, VqConfig};

fn f64s(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

fn dist(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f32>()
        .sqrt()
}

#[test]
fn vq_gpu_matches_reference() {
    // Odd sizes (D not a multiple of the 64-component blocks, L < one block of threads), two
    // accumulate chunks; then L past one block and several chunks; each with both stagings.
    for staging in [Staging::SharedMemory, Staging::SubgroupShuffle] {
        check_against_reference(300, 37, 13, staging, 7);
        check_against_reference(1100, 70, 100, staging, 8);
    }
}

/// Masked assignments against the reference of the first codebook, one EMA update against the
/// reference update, then a second batch assigned against the updated codebook (which
/// `vq_assign` reads in its transposed copy, so this checks that copy too).
fn check_against_reference(n: usize, d: usize, l: usize, staging: Staging, seed: u64) {
    let gpu = common::gpu();
    if staging == Staging::SubgroupShuffle && !gpu.features.contains(wgpu::Features::SUBGROUP) {
        panic!("the adapter has no subgroups: the shuffle staging cannot be tested");
    }
    let mut rng = StdRng::seed_from_u64(seed);
    let features: Vec<f32> = (0..n * d).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut initial: Vec<f32> = (0..l * d).map(|_| rng.random_range(-0.5..0.5)).collect();
    // Codewords from 11 on far away: never nearest, so they decay under δ and restart, but
    // for 11, which has no row worth restarting from (NO_RESTART) and keeps its plain EMA.
    for v in &mut initial[11 * d..] {
        *v = 50.0;
    }
    let reservoir: Vec<f32> = (0..20 * d).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut rows: Vec<u32> = (0..l as u32).map(|i| (i * 7) % 20).collect();
    rows[11] = xgs_raster::reference::vq_update::NO_RESTART;
    // γ at the median confidence, so about half the features are masked.
    let mut conf: Vec<f64> = vq_assign(&f64s(&features), &f64s(&initial), d, 0.7, 0.0)
        .iter()
        .map(|a| a.1)
        .collect();
    conf.sort_by(f64::total_cmp);
    let gamma = conf[n / 2] as f32;
    let cfg = VqConfig {
        codewords: l as u32,
        dim: d as u32,
        temperature: 0.7,
        min_confidence: gamma,
        decay: 0.96,
        eps: 1e-5,
        dead_threshold: 0.97,
    };
    let mut vq = GpuVq::new(&gpu, cfg, &initial).unwrap();
    vq.set_staging(staging);
    vq.update(&features, &reservoir, &rows).unwrap();

    let want = vq_assign(&f64s(&features), &f64s(&initial), d, 0.7, gamma as f64);
    let (got_a, got_p) = vq.read_assignments().unwrap();
    let mut masked = 0;
    for i in 0..n {
        let x = &features[i * d..(i + 1) * d];
        let mut ds: Vec<f32> = (0..l)
            .map(|k| dist(x, &initial[k * d..(k + 1) * d]))
            .collect();
        ds.sort_by(f32::total_cmp);
        let tie = ds[1] - ds[0] < 1e-4;
        let (wa, wp) = want[i];
        assert!(
            (got_p[i] as f64 - wp).abs() <= 1e-4 * wp,
            "confidence {i}: {} vs {wp}",
            got_p[i]
        );
        if !tie && (got_p[i] - gamma).abs() > 1e-5 {
            assert_eq!(got_a[i], wa.map_or(NONE, |a| a as u32), "assignment {i}");
        }
        masked += (got_a[i] == NONE) as usize;
    }
    assert!(
        masked > 0 && masked < n,
        "{masked} of {n} masked: the mask is not exercised"
    );

    let gpu_assign: Vec<Option<usize>> = got_a
        .iter()
        .map(|&a| (a != NONE).then_some(a as usize))
        .collect();
    let (c, s) = vq_accumulate(&f64s(&features), &gpu_assign, d, l);
    let (gc, gs) = vq.read_batch_stats().unwrap();
    for k in 0..l {
        assert_eq!(gc[k] as f64, c[k], "count {k}");
        for j in 0..d {
            let e = (gs[k * d + j] as f64 - s[k * d + j]).abs();
            assert!(e <= 1e-4 * (1.0 + c[k]), "sum {k},{j}: {e}");
        }
    }
    let mut state = VqState {
        dim: d,
        ema_count: vec![1.0; l],
        ema_sum: f64s(&initial),
        codebook: f64s(&initial),
    };
    vq_update(
        &mut state,
        &c,
        &s,
        &f64s(&reservoir),
        &rows,
        &VqUpdateConfig {
            decay: 0.96,
            eps: 1e-5,
            dead_threshold: 0.97,
        },
    );
    let (counts, sums, book) = (
        vq.read_counts().unwrap(),
        vq.read_sums().unwrap(),
        vq.read_codebook().unwrap(),
    );
    for k in 0..l {
        assert!((counts[k] as f64 - state.ema_count[k]).abs() <= 1e-5 * (1.0 + state.ema_count[k]));
        for j in 0..d {
            let i = k * d + j;
            assert!(
                (sums[i] as f64 - state.ema_sum[i]).abs() <= 1e-4 * (1.0 + state.ema_sum[i].abs())
            );
            assert!(
                (book[i] as f64 - state.codebook[i]).abs()
                    <= 1e-4 * (1.0 + state.codebook[i].abs())
            );
        }
    }
    // The far codeword restarted from its reservoir row.
    let row = rows[12] as usize;
    assert!(dist(&book[12 * d..], &reservoir[row * d..(row + 1) * d]) < 1e-3);
    assert!((counts[12] - 1.0).abs() < 1e-4);
    // NO_RESTART: still far, its count decayed (0.96 · 1) under δ = 0.97.
    assert!(
        book[11 * d] > 40.0 && (counts[11] - 0.96).abs() < 1e-4,
        "{}",
        counts[11]
    );

    // A second batch against the updated codebook.
    let second: Vec<f32> = (0..n * d).map(|_| rng.random_range(-1.0..1.0)).collect();
    vq.update(&second, &reservoir, &rows).unwrap();
    let want = vq_assign(&f64s(&second), &f64s(&book), d, 0.7, gamma as f64);
    let (got_a, got_p) = vq.read_assignments().unwrap();
    let mut checked = 0;
    for i in 0..n {
        let x = &second[i * d..(i + 1) * d];
        let mut ds: Vec<f32> = (0..l).map(|k| dist(x, &book[k * d..(k + 1) * d])).collect();
        ds.sort_by(f32::total_cmp);
        let (wa, wp) = want[i];
        assert!(
            (got_p[i] as f64 - wp).abs() <= 1e-4 * wp,
            "second batch, confidence {i}"
        );
        if ds[1] - ds[0] >= 1e-4 && (got_p[i] - gamma).abs() > 1e-5 {
            assert_eq!(
                got_a[i],
                wa.map_or(NONE, |a| a as u32),
                "second batch, assignment {i}"
            );
            checked += 1;
        }
    }
    assert!(
        checked > n / 2,
        "only {checked} of {n} assignments compared"
    );
}

/// Samples around `centres` (`k × d`), σ = 0.02.
fn samples(rng: &mut StdRng, centres: &[f32], d: usize, n: usize) -> Vec<f32> {
    let k = centres.len() / d;
    let noise = Normal::new(0.0, 0.02).unwrap();
    (0..n)
        .flat_map(|_| {
            let c = rng.random_range(0..k);
            centres[c * d..(c + 1) * d]
                .iter()
                .map(|&v| v + noise.sample(rng))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Runs `updates` EMA updates on fresh samples, keeping a reservoir of the last batch.
fn run(vq: &mut GpuVq, rng: &mut StdRng, centres: &[f32], d: usize, updates: usize) {
    let l = vq.cfg.codewords;
    for _ in 0..updates {
        let batch = samples(rng, centres, d, 400);
        let rows: Vec<u32> = (0..l).map(|_| rng.random_range(0..400)).collect();
        vq.update(&batch, &batch, &rows).unwrap();
    }
}

fn random_centres(rng: &mut StdRng, k: usize, d: usize) -> Vec<f32> {
    (0..k * d).map(|_| rng.random_range(-1.0..1.0)).collect()
}

#[test]
fn codebook_converges_to_known_clusters() {
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(11);
    let (k, d, l) = (5usize, 16usize, 12u32);
    let centres = random_centres(&mut rng, k, d);
    let init = samples(&mut rng, &centres, d, l as usize);
    let cfg = VqConfig {
        codewords: l,
        ..VqConfig::paper(d as u32)
    };
    let mut vq = GpuVq::new(&gpu, cfg, &init).unwrap();
    let buffer = samples(&mut rng, &centres, d, 400);
    let rows: Vec<u32> = (0..l).map(|i| i * 31 % 400).collect();
    vq.warm_start(&buffer, &buffer, &rows).unwrap();
    run(&mut vq, &mut rng, &centres, d, 30);
    let book = vq.read_codebook().unwrap();
    let counts = vq.read_counts().unwrap();
    for c in 0..k {
        let best = (0..l as usize)
            .map(|j| dist(&centres[c * d..(c + 1) * d], &book[j * d..(j + 1) * d]))
            .fold(f32::INFINITY, f32::min);
        assert!(best < 0.02, "cluster {c}: nearest codeword {best} away");
    }
    for j in 0..l as usize {
        let near = (0..k)
            .map(|c| dist(&centres[c * d..(c + 1) * d], &book[j * d..(j + 1) * d]))
            .fold(f32::INFINITY, f32::min);
        assert!(
            near < 0.05,
            "codeword {j} (N = {}) sits {near} from every cluster",
            counts[j]
        );
    }
}

#[test]
fn dead_codes_revive() {
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(5);
    let (k, d, l) = (4usize, 8usize, 8u32);
    let centres = random_centres(&mut rng, k, d);
    // Every codeword far from the data: one takes all, the rest die and must restart.
    let init: Vec<f32> = (0..l as usize * d).map(|i| 20.0 + (i / d) as f32).collect();
    let cfg = VqConfig {
        codewords: l,
        ..VqConfig::paper(d as u32)
    };
    let mut vq = GpuVq::new(&gpu, cfg, &init).unwrap();
    // Without a reservoir nothing can restart: all data on one codeword.
    let batch = samples(&mut rng, &centres, d, 400);
    vq.warm_start(&batch, &[], &vec![0; l as usize]).unwrap();
    let alive = |c: &[f32]| c.iter().filter(|&&n| n >= 1.0).count();
    assert_eq!(alive(&vq.read_counts().unwrap()), 1);
    run(&mut vq, &mut rng, &centres, d, 20);
    let book = vq.read_codebook().unwrap();
    assert!(
        alive(&vq.read_counts().unwrap()) >= k,
        "{:?}",
        vq.read_counts().unwrap()
    );
    for c in 0..k {
        let best = (0..l as usize)
            .map(|j| dist(&centres[c * d..(c + 1) * d], &book[j * d..(j + 1) * d]))
            .fold(f32::INFINITY, f32::min);
        assert!(best < 0.03, "cluster {c}: nearest codeword {best} away");
    }
}
