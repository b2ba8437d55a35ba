//! The Thinker's kernels against their f64 references on random inputs:
//! `relevance` (rows of logits and rows of splatted weights, padding lanes NaN so a kernel
//! reading them fails) and `entropy` with its descending order.
//!
//! Tolerances: relevance `|gpu − ref| ≤ 1e-4` (f32 tables, a quadratic form of ≤ 128 terms and
//! one exp; dr/dcos ≤ τ/4 = 2.5 turns the ~1e-6 error of the cosines into ≤ 1e-5);
//! entropy `|gpu − ref| ≤ 1e-5` nats (f32 exp/log over ≤ 128 terms; H ≤ ln 128 ≈ 4.85).

mod common;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use xgs_raster::kernels::entropy::{entropy_top_m, entropy_top_m_supervised};
use xgs_raster::kernels::relevance::{MAX_CODEWORDS, relevance, tables};
use xgs_raster::reference::entropy::{entropy as entropy_ref, top_m, top_m_supervised};
use xgs_raster::reference::relevance::{RelevanceInput, relevance as relevance_ref};

fn normal(rng: &mut StdRng, n: usize, scale: f32) -> Vec<f32> {
    (0..n)
        .map(|_| {
            // Box–Muller keeps this free of rand_distr's version.
            let (u, v): (f32, f32) = (rng.random_range(1e-6..1.0), rng.random_range(0.0..1.0));
            scale * (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
        })
        .collect()
}

fn unit(v: Vec<f32>) -> Vec<f32> {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    v.into_iter().map(|x| x / n).collect()
}

struct Case {
    l: usize,
    d: usize,
    codebook: Vec<f32>,
    positive: Vec<f32>,
    negatives: Vec<f32>,
}

/// A codebook whose codeword 0 is the prompt and codeword 1 the first negative, so rows that
/// favour them have relevance near 1 and near 0: the test sees the whole range.
fn case(rng: &mut StdRng, l: usize, d: usize, k: usize) -> Case {
    let positive = unit(normal(rng, d, 1.0));
    let negatives: Vec<f32> = (0..k).flat_map(|_| unit(normal(rng, d, 1.0))).collect();
    let mut codebook = normal(rng, l * d, 0.3);
    codebook[..d].copy_from_slice(&positive);
    codebook[d..2 * d].copy_from_slice(&negatives[..d]);
    Case {
        l,
        d,
        codebook,
        positive,
        negatives,
    }
}

fn check(c: &Case, rows: &[f32], logits: bool, min_mass: f32) -> Vec<f64> {
    let gpu = common::gpu();
    let got = relevance(
        &gpu,
        rows,
        logits,
        &c.codebook,
        c.l,
        c.d,
        &c.positive,
        &c.negatives,
        10.0,
        1e-6,
        min_mass,
    )
    .unwrap();
    let want = relevance_ref(&RelevanceInput {
        rows,
        codewords: c.l,
        logits,
        codebook: &c.codebook,
        dim: c.d,
        positive: &c.positive,
        negatives: &c.negatives,
        tau: 10.0,
        eps: 1e-6,
        min_mass: f64::from(min_mass),
    });
    assert_eq!(got.len(), want.len());
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert!(
            (f64::from(*g) - w).abs() <= 1e-4,
            "row {i}: gpu {g} vs reference {w}"
        );
    }
    want
}

#[test]
fn relevance_of_logit_rows_matches_reference() {
    let mut rng = StdRng::seed_from_u64(11);
    // L = 13 leaves three padding lanes; 300 rows span three workgroups, the last partial.
    let c = case(&mut rng, 13, 24, 4);
    let mut rows = normal(&mut rng, 300 * c.l, 2.0);
    for i in 0..300 {
        match i % 5 {
            0 => rows[i * c.l] += 12.0,     // mostly codeword 0: the prompt
            1 => rows[i * c.l + 1] += 12.0, // mostly the first negative
            _ => {}
        }
    }
    let want = check(&c, &rows, true, 0.0);
    assert!(want.iter().filter(|&&r| r > 0.9).count() >= 50);
    assert!(want.iter().filter(|&&r| r < 0.1).count() >= 50);
}

#[test]
fn relevance_of_weight_rows_matches_reference() {
    let mut rng = StdRng::seed_from_u64(12);
    // The paper's sizes: L = 64 codewords of D = 512.
    let c = case(&mut rng, 64, 512, 4);
    let n = 200;
    let mut rows = Vec::with_capacity(n * c.l);
    for i in 0..n {
        // Splatted weights: a softmax scaled by the pixel's alpha; some pixels empty.
        let z = normal(&mut rng, c.l, 2.5);
        let m = z.iter().cloned().fold(f32::MIN, f32::max);
        let e: Vec<f32> = z.iter().map(|v| (v - m).exp()).collect();
        let s: f32 = e.iter().sum();
        let alpha = if i % 10 == 0 {
            0.0
        } else {
            rng.random_range(0.05..1.0)
        };
        rows.extend(e.iter().map(|v| alpha * v / s));
        if i % 4 == 1 {
            rows[i * c.l] += alpha * 3.0;
        }
    }
    let want = check(&c, &rows, false, 0.01);
    for i in (0..n).step_by(10) {
        assert_eq!(want[i], 0.0, "empty pixel {i} must have relevance 0");
    }
    assert!(want.iter().filter(|&&r| r > 0.5).count() >= 20);
}

#[test]
fn relevance_at_most_codewords_and_bad_inputs() {
    let mut rng = StdRng::seed_from_u64(13);
    let c = case(&mut rng, MAX_CODEWORDS, 8, 1);
    let rows = normal(&mut rng, 5 * c.l, 1.0);
    check(&c, &rows, true, 0.0);
    let e = vec![0.0f32; (MAX_CODEWORDS + 1) * 8];
    assert!(tables(&e, MAX_CODEWORDS + 1, 8, &c.positive, &c.negatives).is_err());
    assert!(tables(&c.codebook, c.l, 8, &c.positive, &[]).is_err());
    assert!(tables(&c.codebook, c.l, 8, &c.positive[..7], &c.negatives).is_err());
    let gpu = common::gpu();
    let r = relevance(
        &gpu,
        &rows[..c.l + 1],
        true,
        &c.codebook,
        c.l,
        8,
        &c.positive,
        &c.negatives,
        10.0,
        1e-6,
        0.0,
    );
    assert!(r.is_err(), "a partial row must be refused");
}

#[test]
fn entropy_and_its_order_match_reference() {
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(14);
    let (n, l) = (1500, 13);
    let mut logits = Vec::with_capacity(n * l);
    for i in 0..n {
        // Peaked to flat rows, so entropies span [~0, ln L].
        let scale = [0.2f32, 1.0, 3.0, 8.0][i % 4];
        logits.extend(normal(&mut rng, l, scale));
    }
    // Three identical uniform rows: the maximum entropy, tied; they must come first, in order.
    for i in [30, 10, 20] {
        logits[i * l..(i + 1) * l].fill(0.25);
    }
    let m = 100;
    let (h, top) = entropy_top_m(&gpu, &logits, l, m).unwrap();
    let want = entropy_ref(&logits, l);
    for i in 0..n {
        assert!(
            (f64::from(h[i]) - want[i]).abs() <= 1e-5,
            "row {i}: gpu {} vs reference {}",
            h[i],
            want[i]
        );
    }
    assert_eq!(&top[..3], &[10, 20, 30]);
    let reference = top_m(&want, m);
    let cut = want[reference[m - 1] as usize];
    let chosen: std::collections::HashSet<u32> = top.iter().copied().collect();
    assert_eq!(chosen.len(), m, "indices repeat");
    for i in 0..n as u32 {
        let hi = want[i as usize];
        if chosen.contains(&i) {
            assert!(
                hi >= cut - 1e-5,
                "row {i} (H = {hi}) chosen below the cut {cut}"
            );
        } else {
            assert!(
                hi <= cut + 1e-5,
                "row {i} (H = {hi}) left out above the cut {cut}"
            );
        }
    }
    for w in top.windows(2) {
        assert!(
            h[w[0] as usize] >= h[w[1] as usize],
            "order not descending at {w:?}"
        );
    }
    assert!(entropy_top_m(&gpu, &logits, l, n + 1).is_err());
    assert!(entropy_top_m(&gpu, &logits[..l + 2], l, 1).is_err());

    // With supervision: rows below the minimum (every 3rd, the uniform rows among them) rank
    // after every supervised row, in index order; the rest by entropy as before.
    let sup: Vec<f32> = (0..n).map(|i| if i % 3 == 0 { 0.0 } else { 1.0 }).collect();
    let (_, order) = entropy_top_m_supervised(&gpu, &logits, l, Some((&sup, 0.5)), n).unwrap();
    let reference = top_m_supervised(&want, &sup, 0.5, n);
    let trained = n - n.div_ceil(3);
    let cut = want[reference[trained - 1] as usize];
    for (k, &i) in order.iter().enumerate() {
        if k < trained {
            assert!(i % 3 != 0, "untrained row {i} at rank {k}");
            let hi = want[i as usize];
            assert!(
                hi >= cut - 1e-5,
                "row {i} (H = {hi}) ranked above the cut {cut}"
            );
        } else {
            assert_eq!(i, reference[k], "rank {k}");
        }
    }
    assert!(entropy_top_m_supervised(&gpu, &logits, l, Some((&sup[1..], 0.5)), 1).is_err());
}
