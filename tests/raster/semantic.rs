//! The semantic phase's kernels over a frozen view (`semantic_softmax`, `semantic_rasterize`,
//! `semantic_decode`, `semantic_rasterize_backward`) against the f64 reference, the reference
//! backward against central finite differences, and the frozen-view forward against the
//! ordinary N-channel rasterizer's grid render of the same weights; the tiled decode against
//! the f64 product (decoded features within 1e-5: |F| ≤ 1, sums of L products).
//!
//! Tolerances: blended weights within 1e-5 of the rasterizer's and 1e-5 of the reference (they
//! are convex combinations, ≤ 1); loss within 1e-4 relative; gradients within
//! 1e-4·max|reference| + 1e-7 (f32 sums over a few hundred terms, atomics in any order); the
//! reference gradient within 1e-5 relative (+1e-9) of central differences with h = 1e-6.

mod common;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use xgs_raster::kernels::rasterize::Staging;
use xgs_raster::reference::semantic_decode::{SemanticLossConfig, semantic_decode, semantic_loss};
use xgs_raster::reference::semantic_rasterize::{
    FrozenView64, SampleGrid, semantic_rasterize, semantic_rasterize_backward,
};
use xgs_raster::reference::semantic_softmax::{semantic_softmax, semantic_softmax_backward};
use xgs_raster::semantic::{
    FrozenView, NO_TARGET, SemanticField, SemanticLoss, SemanticStep, TargetTable, upload_f32,
};
use xgs_raster::{GpuGaussians, RenderOptions, Renderer};

fn f64s(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

#[test]
fn frozen_view_blends_what_the_rasterizer_blends() {
    let gpu = common::gpu();
    let (w, h, l) = (37u32, 29u32, 7u32);
    let cam = common::camera(w, h);
    let mut g = common::scene(250, l, 0, 3);
    let logits = g.features.clone();
    // The rasterizer blends the softmax weights as ordinary feature channels.
    g.features = semantic_softmax(&f64s(&logits), l as usize)
        .iter()
        .map(|&v| v as f32)
        .collect();
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    let mut renderer = Renderer::new(&gpu);
    let view = FrozenView::capture(&mut renderer, &gg, &cam).unwrap();
    let mut field = SemanticField::new(&gpu, gg.len, l).unwrap();
    field.set_logits(&logits).unwrap();
    for (stride, offset) in [(1u32, [0u32, 0u32]), (2, [1, 0]), (3, [2, 1]), (4, [3, 3])] {
        let grid = SampleGrid { stride, offset };
        let (weights, _) = field.render(&view, grid, None).unwrap();
        let opts = RenderOptions {
            stride,
            offset,
            ..Default::default()
        };
        let r = renderer.render(&gg, &cam, &opts).unwrap();
        let (ow, _) = grid.size(w, h);
        let mut worst = 0.0f32;
        for m in 0..r.height {
            for n in 0..r.width {
                let p = (m * ow + n) as usize;
                let q = (m * r.width + n) as usize;
                for c in 0..l as usize {
                    worst = worst
                        .max((weights[p * l as usize + c] - r.features[q * l as usize + c]).abs());
                }
            }
        }
        assert!(worst <= 1e-5, "stride {stride}: differs by {worst}");
        assert!(r.features.iter().any(|&v| v > 0.1), "nothing rendered");
    }
}

#[test]
fn decode_matches_reference() {
    // F = Eᵀw of the rendered weights against the f64 product, with both stagings: L = 13 (a
    // padded last vec4), D = 70 (two 64-component blocks, the second partial), 11×8 = 88
    // samples (not a multiple of the 16 per workgroup).
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(9);
    let (w, h, l, d) = (32u32, 24u32, 13usize, 70usize);
    let cam = common::camera(w, h);
    let g = common::scene(200, 0, 0, 6);
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    let mut renderer = Renderer::new(&gpu);
    let view = FrozenView::capture(&mut renderer, &gg, &cam).unwrap();
    let book: Vec<f32> = (0..l * d).map(|_| rng.random_range(-1.0..1.0)).collect();
    let codebook = upload_f32(&gpu, "codebook", &book);
    let logits: Vec<f32> = (0..gg.len as usize * l)
        .map(|_| rng.random_range(-2.0..2.0))
        .collect();
    let grid = SampleGrid {
        stride: 3,
        offset: [1, 2],
    };
    for staging in [Staging::SharedMemory, Staging::SubgroupShuffle] {
        let mut field = SemanticField::new(&gpu, gg.len, l as u32).unwrap();
        field.set_logits(&logits).unwrap();
        field.set_decode_staging(staging);
        let (weights, feats) = field
            .render(&view, grid, Some((&codebook, d as u32)))
            .unwrap();
        assert_eq!(weights.len(), 88 * l);
        let want = semantic_decode(&f64s(&weights), &f64s(&book), l, d);
        assert_eq!(feats.len(), want.len());
        let worst = feats
            .iter()
            .zip(&want)
            .fold(0.0f64, |m, (a, b)| m.max((*a as f64 - b).abs()));
        // |F| ≤ Σw·max|E| ≤ 1: f32 sums of 13 products.
        assert!(worst <= 1e-5, "{staging:?}: decode differs by {worst}");
        assert!(max_abs(&want) > 0.05, "nothing decoded");
    }
}

struct Case {
    view64: FrozenView64,
    logits: Vec<f32>,
    codebook: Vec<f32>,
    table: Vec<f32>,
    rows: Vec<u32>,
    grid: SampleGrid,
    l: usize,
    d: usize,
    loss: SemanticLossConfig,
}

impl Case {
    fn reference(&self, z: &[f64]) -> (f64, Vec<f64>, Vec<f64>) {
        let n = self.view64.xy.len();
        let w = semantic_softmax(z, self.l);
        let wx = semantic_rasterize(&self.view64, &w, self.l, self.grid);
        let rows: Vec<Option<usize>> = self
            .rows
            .iter()
            .map(|&r| (r != NO_TARGET).then_some(r as usize))
            .collect();
        let (loss, v_wx) = semantic_loss(
            &wx,
            &f64s(&self.codebook),
            self.l,
            self.d,
            &f64s(&self.table),
            &rows,
            &self.loss,
        );
        let v_w = semantic_rasterize_backward(&self.view64, &v_wx, self.l, self.grid, n);
        (loss, v_wx, semantic_softmax_backward(&w, &v_w, self.l))
    }
}

#[test]
fn semantic_gradients_match_reference_and_finite_differences() {
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(21);
    // D = 70: the tiled loss's 64-component blocks, the second partial; L = 20: past the 16
    // threads of a CPU adapter's loss_backward, so its second codeword per thread is used.
    let (w, h, l, d) = (26u32, 21u32, 20usize, 70usize);
    let cam = common::camera(w, h);
    let g = common::scene(60, 0, 0, 9);
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    let mut renderer = Renderer::new(&gpu);
    let view = FrozenView::capture(&mut renderer, &gg, &cam).unwrap();
    let grid = SampleGrid {
        stride: 2,
        offset: [1, 0],
    };
    let (ow, oh) = grid.size(w, h);
    let rows_n = 4;
    let case = Case {
        view64: view.download(&gpu).unwrap(),
        logits: (0..60 * l).map(|_| rng.random_range(-2.0..2.0)).collect(),
        codebook: (0..l * d).map(|_| rng.random_range(-1.0..1.0)).collect(),
        table: (0..rows_n * d)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect(),
        rows: (0..ow * oh)
            .map(|_| {
                if rng.random_bool(0.2) {
                    NO_TARGET
                } else {
                    rng.random_range(0..rows_n as u32)
                }
            })
            .collect(),
        grid,
        l,
        d,
        loss: SemanticLossConfig {
            lambda_cos: 1.0,
            lambda_l1: 0.7,
        },
    };
    let z = f64s(&case.logits);
    let (loss, v_wx, v_z) = case.reference(&z);
    assert!(max_abs(&v_z) > 1e-6, "no gradient reaches the logits");

    // Reference backward vs central differences of the reference loss.
    let h_fd = 1e-6;
    let mut checked = 0;
    for i in (0..z.len()).step_by(7) {
        let mut zp = z.clone();
        zp[i] += h_fd;
        let mut zm = z.clone();
        zm[i] -= h_fd;
        let fd = (case.reference(&zp).0 - case.reference(&zm).0) / (2.0 * h_fd);
        assert!(
            (fd - v_z[i]).abs() <= 1e-5 * v_z[i].abs().max(fd.abs()) + 1e-9,
            "logit {i}: analytic {} vs finite difference {fd}",
            v_z[i]
        );
        checked += (v_z[i].abs() > 1e-8) as usize;
    }
    assert!(checked > 5, "only {checked} non-zero gradients checked");

    let codebook = upload_f32(&gpu, "codebook", &case.codebook);
    let table = TargetTable::upload(&gpu, &case.table, d as u32).unwrap();
    // (CAS atomics, tiled loss, staging of the tiled passes).
    for (cas, tiled, staging) in [
        (false, false, Staging::SharedMemory),
        (true, false, Staging::SharedMemory),
        (false, true, Staging::SharedMemory),
        (true, true, Staging::SubgroupShuffle),
    ] {
        let mut field = SemanticField::new(&gpu, gg.len, l as u32).unwrap();
        if cas {
            field.force_cas_atomics();
        }
        field.set_tiled_loss(tiled);
        field.set_decode_staging(staging);
        field.set_logits(&case.logits).unwrap();
        let step = SemanticStep {
            view: &view,
            codebook: &codebook,
            table: &table,
            rows: &case.rows,
            grid,
            loss: SemanticLoss {
                lambda_cos: 1.0,
                lambda_l1: 0.7,
            },
            lr: 0.01,
        };
        let (gl, g_vwx, g_vz) = field.gradients(&step).unwrap();
        assert!(
            (gl - loss).abs() <= 1e-4 * loss,
            "loss {gl} vs {loss} (tiled {tiled})"
        );
        let tol = |r: &[f64]| 1e-4 * max_abs(r) + 1e-7;
        for (i, (a, b)) in g_vwx.iter().zip(&v_wx).enumerate() {
            assert!(
                (*a as f64 - b).abs() <= tol(&v_wx),
                "dL/dw(x) {i} (tiled {tiled}, {staging:?}): {a} vs {b}"
            );
        }
        for (i, (a, b)) in g_vz.iter().zip(&v_z).enumerate() {
            assert!(
                (*a as f64 - b).abs() <= tol(&v_z),
                "dL/dz {i} (cas {cas}, tiled {tiled}, {staging:?}): {a} vs {b}"
            );
        }
    }
}

#[test]
fn semantic_steps_fit_targets() {
    let gpu = common::gpu();
    let mut rng = StdRng::seed_from_u64(4);
    let (w, h, l, d) = (32u32, 24u32, 8usize, 6usize);
    let cam = common::camera(w, h);
    let g = common::scene(200, 0, 0, 5);
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    let mut renderer = Renderer::new(&gpu);
    let view = FrozenView::capture(&mut renderer, &gg, &cam).unwrap();
    let book: Vec<f32> = (0..l * d).map(|_| rng.random_range(-1.0..1.0)).collect();
    let codebook = upload_f32(&gpu, "codebook", &book);
    // Target: left half codeword 0, right half codeword 5.
    let mut table = book[..d].to_vec();
    table.extend_from_slice(&book[5 * d..6 * d]);
    let table = TargetTable::upload(&gpu, &table, d as u32).unwrap();
    let mut field = SemanticField::new(&gpu, gg.len, l as u32).unwrap();
    // Zero logits blend to alpha/L per channel: supervise only where the view is opaque.
    let full = SampleGrid {
        stride: 1,
        offset: [0, 0],
    };
    let (w0, _) = field.render(&view, full, None).unwrap();
    let opaque: Vec<bool> = w0.chunks(l).map(|c| c.iter().sum::<f32>() > 0.5).collect();
    assert!(opaque.iter().filter(|&&o| o).count() > (w * h / 4) as usize);
    let mut first = None;
    let mut last = 0.0;
    for it in 0..60u32 {
        let stride = 2;
        let grid = SampleGrid {
            stride,
            offset: [it % 2, (it / 2) % 2],
        };
        let (ow, oh) = grid.size(w, h);
        let rows: Vec<u32> = (0..ow * oh)
            .map(|p| {
                let (u, v) = (
                    grid.offset[0] + (p / ow) * stride,
                    grid.offset[1] + (p % ow) * stride,
                );
                if u >= h || v >= w || !opaque[(u * w + v) as usize] {
                    NO_TARGET
                } else {
                    u32::from(v >= w / 2)
                }
            })
            .collect();
        let step = SemanticStep {
            view: &view,
            codebook: &codebook,
            table: &table,
            rows: &rows,
            grid,
            loss: SemanticLoss {
                lambda_cos: 1.0,
                lambda_l1: 1.0,
            },
            lr: 0.1,
        };
        field.step(&step).unwrap();
        last = field.read_loss().unwrap();
        first.get_or_insert(last);
    }
    let first = first.unwrap();
    assert!(last < 0.5 * first, "loss {first} → {last}");
}
