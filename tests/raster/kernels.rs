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

/// `densify_stats` against `reference::densify_stats` on random splats (every 5th culled)
/// and gradients, added twice into random prior statistics. Tolerance: 1e-5 relative on the
/// sums (an f32 `length` and two additions), exact on the view counts.
#[test]
fn densify_stats_matches_reference() {
    use xgs_raster::kernels::densify_stats::densify_stats;
    use xgs_raster::kernels::layout::Splat;
    let gpu = common::gpu();
    let mut rng = rand::rngs::StdRng::seed_from_u64(17);
    for n in [1usize, 255, 257, 3000] {
        let splats: Vec<Splat> = (0..n)
            .map(|i| Splat {
                xy_depth_opacity: [0.0; 4],
                conic: [0.0; 4],
                tile_rect: if i % 5 == 2 {
                    [3, 1, 2, 4]
                } else {
                    [0, 0, 1, 1]
                },
            })
            .collect();
        let v: Vec<[f32; 8]> = (0..n)
            .map(|_| std::array::from_fn(|_| rng.random_range(-1e-3..1e-3)))
            .collect();
        let prior: Vec<[f32; 2]> = (0..n)
            .map(|_| [rng.random_range(0.0..1.0), rng.random_range(0..4) as f32])
            .collect();
        let size = (640, 480);
        let once = densify_stats(&gpu, &splats, &v, &prior, size).unwrap();
        let twice = densify_stats(&gpu, &splats, &v, &once, size).unwrap();
        let mut want: Vec<[f64; 2]> = prior.iter().map(|p| p.map(f64::from)).collect();
        let visible: Vec<bool> = (0..n).map(|i| i % 5 != 2).collect();
        let v_xy: Vec<[f64; 2]> = v.iter().map(|g| [g[0] as f64, g[1] as f64]).collect();
        for _ in 0..2 {
            reference::densify_stats::densify_stats(&mut want, &visible, &v_xy, [320.0, 240.0]);
        }
        for i in 0..n {
            let (got, want) = (twice[i], want[i]);
            assert!(
                (got[0] as f64 - want[0]).abs() <= 1e-5 * want[0].abs().max(1e-6),
                "n {n} [{i}]: sum {} vs {}",
                got[0],
                want[0]
            );
            assert_eq!(got[1] as f64, want[1], "n {n} [{i}]: views");
        }
    }
}

/// One submission reads several buffers back, each exactly, whatever their sizes (an empty
/// one, one not a multiple of the 8-byte packing).
#[test]
fn read_buffers_returns_each_buffer_exactly() {
    use xgs_raster::wgpu;
    let gpu = common::gpu();
    let make = |words: &[u32]| {
        let b = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("read_buffers test"),
            size: (words.len() as u64 * 4).max(4),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        gpu.queue.write_buffer(&b, 0, bytemuck::cast_slice(words));
        b
    };
    let a: Vec<u32> = (0..3).collect();
    let b: Vec<u32> = (100..1100).collect();
    let c: Vec<u32> = vec![7];
    let (ba, bb, bc) = (make(&a), make(&b), make(&c));
    let got = gpu
        .read_buffers(&[(&ba, 12), (&bb, 0), (&bb, 4000), (&bc, 4)])
        .unwrap();
    let words: Vec<Vec<u32>> = got
        .iter()
        .map(|v| bytemuck::pod_collect_to_vec(v))
        .collect();
    assert_eq!(words, vec![a, vec![], b, c]);
    assert!(gpu.read_buffers(&[]).unwrap().is_empty());
}
