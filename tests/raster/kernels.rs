//! GPU vs CPU reference for the building-block kernels: prefix sum and radix sort, on random
//! inputs of awkward sizes (0, 1, block boundaries ± 1, multi-level recursion).

mod common;

use rand::{Rng, SeedableRng};
use xgs_raster::kernels::{prefix_sum::exclusive_scan, radix_sort::sort_pairs};
use xgs_raster::reference;

const SIZES: [usize; 9] = [0, 1, 7, 1023, 1024, 1025, 4096, 70_001, 1_100_000];

#[test]
fn prefix_sum_matches_reference() {
    let gpu = common::gpu();
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    for n in SIZES {
        let v: Vec<u32> = (0..n).map(|_| rng.random_range(0..50)).collect();
        let (got, total) = exclusive_scan(&gpu, &v).unwrap();
        let (want, want_total) = reference::prefix_sum::prefix_sum(&v);
        assert_eq!(got, want, "n = {n}");
        assert_eq!(total, want_total, "n = {n}");
    }
}

/// Property: every (key, value) pair survives, keys come out ordered, and equal keys keep
/// their input order (stability) — checked by comparing with a stable CPU sort exactly.
#[test]
fn radix_sort_is_a_stable_permutation() {
    let gpu = common::gpu();
    let mut rng = rand::rngs::StdRng::seed_from_u64(2);
    for (n, bits, range) in [
        (0usize, 32u32, u32::MAX),
        (1, 32, u32::MAX),
        (1025, 32, u32::MAX),
        (5000, 11, 1200),
        (70_001, 32, 1000),
        (300_000, 12, 4095),
        (1_100_000, 32, u32::MAX),
    ] {
        let keys: Vec<u32> = (0..n).map(|_| rng.random_range(0..=range)).collect();
        let values: Vec<u32> = (0..n as u32).collect();
        let (gk, gv) = sort_pairs(&gpu, &keys, &values, bits).unwrap();
        let (rk, rv) = reference::radix_sort::radix_sort(&keys, &values, bits);
        assert!(
            gk.windows(2).all(|w| w[0] <= w[1]),
            "n = {n}: keys out of order"
        );
        assert_eq!(gk, rk, "n = {n}, bits = {bits}");
        assert_eq!(gv, rv, "n = {n}, bits = {bits}: not stable or pairs lost");
    }
}

/// Float depths as keys: bit patterns of positive floats sort like the floats.
#[test]
fn radix_sort_orders_positive_float_bits() {
    let gpu = common::gpu();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let depths: Vec<f32> = (0..10_000)
        .map(|_| rng.random_range(0.01f32..100.0))
        .collect();
    let keys: Vec<u32> = depths.iter().map(|d| d.to_bits()).collect();
    let (gk, _) = sort_pairs(&gpu, &keys, &(0..10_000).collect::<Vec<_>>(), 32).unwrap();
    let got: Vec<f32> = gk.iter().map(|&k| f32::from_bits(k)).collect();
    assert!(got.windows(2).all(|w| w[0] <= w[1]));
}
