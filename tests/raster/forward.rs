//! GPU forward pipeline vs the f64 CPU reference, on random scenes with awkward content.
//!
//! Tolerance: the GPU computes in f32 and the reference in f64; a pixel can differ by more than
//! rounding only where a Gaussian sits within rounding of a threshold (alpha = 1/255, T = 1e-4),
//! which flips a blend on one side. So: every output agrees within 1e-5 on ≥ 99.5% of entries,
//! and within 0.05 everywhere (one flipped blend of one Gaussian at a threshold moves a pixel
//! by at most ~ 1/255 plus what it occludes — measured here far below that bound).

mod common;

use xgs_raster::{GpuGaussians, RenderOptions, RenderOutput, Renderer, reference};

fn flat3(v: &[[f32; 3]]) -> Vec<f32> {
    v.iter().flatten().copied().collect()
}

fn assert_close(what: &str, gpu: &RenderOutput, cpu: &RenderOutput) {
    assert_eq!(
        (gpu.width, gpu.height),
        (cpu.width, cpu.height),
        "{what}: size"
    );
    for (name, a, b) in [
        ("rgb", flat3(&gpu.rgb), flat3(&cpu.rgb)),
        ("depth", gpu.depth.clone(), cpu.depth.clone()),
        ("alpha", gpu.alpha.clone(), cpu.alpha.clone()),
        ("final_t", gpu.final_t.clone(), cpu.final_t.clone()),
        ("features", gpu.features.clone(), cpu.features.clone()),
    ] {
        let (max, frac) = common::compare(&a, &b, 1e-5);
        eprintln!(
            "{what} {name}: max |Δ| = {max:.2e}, over 1e-5: {:.3}%",
            frac * 100.0
        );
        assert!(
            frac <= 0.005,
            "{what} {name}: {:.3}% of entries differ by > 1e-5",
            frac * 100.0
        );
        assert!(max <= 0.05, "{what} {name}: max difference {max}");
    }
    let flips = gpu
        .n_contrib
        .iter()
        .zip(&cpu.n_contrib)
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        flips as f64 <= 0.005 * gpu.n_contrib.len() as f64,
        "{what}: n_contrib differs on {flips} pixels"
    );
}

#[test]
fn forward_matches_reference_on_random_scenes() {
    let gpu = common::gpu();
    let mut r = Renderer::new(&gpu);
    for (i, &(w, h, n, ch, deg)) in [
        (64u32, 48u32, 300usize, 0u32, 0u32),
        (61, 37, 400, 5, 1),
        (64, 48, 250, 16, 3),
        (33, 70, 200, 3, 2),
    ]
    .iter()
    .enumerate()
    {
        let g = common::scene(n, ch, deg, 100 + i as u64);
        let cam = common::camera(w, h);
        let opts = RenderOptions {
            background: [0.2, 0.1, 0.3],
            count_touched: true,
            ..Default::default()
        };
        let gg = GpuGaussians::upload(&gpu, &g).unwrap();
        let got = r.render(&gg, &cam, &opts).unwrap();
        let want = reference::render(&g, &cam, &opts);
        assert_close(&format!("{w}x{h} n={n} ch={ch} deg={deg}"), &got, &want);
        let touched_diff: u32 = got
            .touched
            .iter()
            .zip(&want.touched)
            .map(|(a, b)| a.abs_diff(*b))
            .sum();
        let touched_total: u32 = want.touched.iter().sum();
        assert!(touched_total > 0);
        assert!(
            touched_diff as f64 <= 0.005 * touched_total as f64,
            "touched counts differ by {touched_diff} of {touched_total}"
        );
    }
}

/// Both staging strategies (workgroup memory, subgroup shuffles) render the reference's image,
/// whichever one this adapter uses by default; with features and touched counts, full and grid.
#[test]
fn every_staging_strategy_matches_the_reference() {
    use xgs_raster::kernels::rasterize::Staging;
    use xgs_raster::kernels::rasterize_backward::Accumulation;
    let gpu = common::gpu();
    let g = common::scene(400, 6, 1, 181);
    let cam = common::camera(69, 43);
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    for staging in [Staging::SharedMemory, Staging::SubgroupShuffle] {
        let mut r = Renderer::with_paths(&gpu, Accumulation::for_gpu(&gpu), staging);
        for opts in [
            RenderOptions {
                count_touched: true,
                ..Default::default()
            },
            RenderOptions::grid(3, 1, 2),
        ] {
            let got = r.render(&gg, &cam, &opts).unwrap();
            let want = reference::render(&g, &cam, &opts);
            assert_close(&format!("{staging:?} {opts:?}"), &got, &want);
            assert_eq!(got.touched.len(), want.touched.len());
        }
    }
}

/// Every full-render tile side (16 on GPUs, 8 on CPU adapters, 4) matches the reference:
/// binning only prunes, so the side changes the speed, never the image.
#[test]
fn every_tile_side_matches_the_reference() {
    let gpu = common::gpu();
    let g = common::scene(350, 5, 1, 171);
    let cam = common::camera(71, 45);
    let opts = RenderOptions {
        count_touched: true,
        ..Default::default()
    };
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    let want = reference::render(&g, &cam, &opts);
    assert_eq!(
        Renderer::new(&gpu).full_tile(),
        xgs_raster::kernels::full_tile_size(&gpu),
        "a new renderer takes the adapter's tile side"
    );
    for side in [4, 8, 16] {
        let mut r = Renderer::new(&gpu);
        r.set_full_tile(side).unwrap();
        let got = r.render(&gg, &cam, &opts).unwrap();
        assert_close(&format!("tile {side}"), &got, &want);
    }
    assert!(Renderer::new(&gpu).set_full_tile(12).is_err());
}

#[test]
fn grid_mode_equals_full_render_at_grid_pixels() {
    let gpu = common::gpu();
    let mut r = Renderer::new(&gpu);
    let g = common::scene(300, 4, 0, 7);
    let cam = common::camera(67, 45);
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    let full = r.render(&gg, &cam, &RenderOptions::default()).unwrap();
    for (s, oh, ow) in [(2u32, 1u32, 0u32), (3, 2, 1), (4, 0, 3), (8, 5, 7)] {
        let grid = r
            .render(&gg, &cam, &RenderOptions::grid(s, oh, ow))
            .unwrap();
        assert_eq!(grid.width, (67 - ow).div_ceil(s));
        assert_eq!(grid.height, (45 - oh).div_ceil(s));
        // Also the reference, in grid mode, on the same pixels.
        let want = reference::render(&g, &cam, &RenderOptions::grid(s, oh, ow));
        assert_close(&format!("grid s={s}"), &grid, &want);
        for m in 0..grid.height {
            for n in 0..grid.width {
                let gp = (m * grid.width + n) as usize;
                let fp = ((oh + m * s) * full.width + ow + n * s) as usize;
                // Same Gaussians in the same order with the same arithmetic: identical bits.
                assert_eq!(grid.rgb[gp], full.rgb[fp], "s={s} pixel ({m},{n})");
                assert_eq!(grid.depth[gp], full.depth[fp]);
                assert_eq!(grid.final_t[gp], full.final_t[fp]);
                assert_eq!(
                    &grid.features[gp * 4..gp * 4 + 4],
                    &full.features[fp * 4..fp * 4 + 4]
                );
            }
        }
    }
}

/// Non-finite parameters cull their Gaussian: the image equals the image without it.
#[test]
fn non_finite_inputs_are_culled() {
    let gpu = common::gpu();
    let mut r = Renderer::new(&gpu);
    let clean = common::scene(120, 2, 1, 9);
    let cam = common::camera(48, 40);
    let mut dirty = clean.clone();
    let mut expect = clean.clone();
    // Poison every 10th Gaussian in a different field each time; drop it from `expect` by
    // making it fully transparent there.
    for (j, i) in (0..clean.len()).step_by(10).enumerate() {
        match j % 6 {
            0 => dirty.means[i][0] = f32::NAN,
            1 => dirty.quats[i][2] = f32::INFINITY,
            2 => dirty.log_scales[i][1] = f32::NAN,
            3 => dirty.opacity_logits[i] = f32::NAN,
            4 => dirty.sh[i * 4 + 2][0] = f32::NEG_INFINITY,
            _ => dirty.features[i * 2 + 1] = f32::NAN,
        }
        expect.opacity_logits[i] = -100.0;
    }
    let opts = RenderOptions::default();
    let got = r
        .render(&GpuGaussians::upload(&gpu, &dirty).unwrap(), &cam, &opts)
        .unwrap();
    let want = r
        .render(&GpuGaussians::upload(&gpu, &expect).unwrap(), &cam, &opts)
        .unwrap();
    assert!(
        got.rgb
            .iter()
            .flatten()
            .chain(&got.depth)
            .chain(&got.features)
            .all(|v| v.is_finite())
    );
    assert_eq!(got.rgb, want.rgb);
    assert_eq!(got.features, want.features);
    let refr = reference::render(&dirty, &cam, &opts);
    assert_close("nan scene vs reference", &got, &refr);
}

#[test]
fn empty_scene_renders_background() {
    let gpu = common::gpu();
    let mut r = Renderer::new(&gpu);
    let g = common::scene(0, 0, 0, 1);
    let cam = common::camera(20, 17);
    let opts = RenderOptions {
        background: [0.25, 0.5, 1.0],
        ..Default::default()
    };
    let out = r
        .render(&GpuGaussians::upload(&gpu, &g).unwrap(), &cam, &opts)
        .unwrap();
    assert_eq!(out.rgb.len(), 20 * 17);
    assert!(out.rgb.iter().all(|p| *p == [0.25, 0.5, 1.0]));
    assert!(out.alpha.iter().all(|&a| a == 0.0));
}

#[test]
fn bad_inputs_are_errors() {
    let gpu = common::gpu();
    let mut r = Renderer::new(&gpu);
    let g = common::scene(5, 0, 0, 1);
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    let cam = common::camera(20, 17);
    assert!(r.render(&gg, &cam, &RenderOptions::grid(0, 0, 0)).is_err());
    assert!(r.render(&gg, &cam, &RenderOptions::grid(2, 2, 0)).is_err());
    let mut bad = cam;
    bad.fx = f32::NAN;
    assert!(r.render(&gg, &bad, &RenderOptions::default()).is_err());
    let mut short = g.clone();
    short.quats.pop();
    assert!(GpuGaussians::upload(&gpu, &short).is_err());
}

/// The projection kernel alone vs `reference::project`, Gaussian by Gaussian.
#[test]
fn project_kernel_matches_reference() {
    let gpu = common::gpu();
    let mut r = Renderer::new(&gpu);
    let g = common::scene(500, 0, 2, 21);
    let cam = common::camera(64, 48);
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    r.render_gpu(&gg, &cam, &RenderOptions::default()).unwrap();
    let (splats, rgb) = r.read_projection(&gg).unwrap();
    let want = reference::project(&(&g).into(), &(&cam).into());
    let mut visible = 0;
    for (i, (s, p)) in splats.iter().zip(&want).enumerate() {
        let gpu_visible = s.tile_rect[0] <= s.tile_rect[2];
        // The GPU also culls Gaussians whose box misses every pixel centre; the reference
        // keeps them visible (they never blend), so compare only where the GPU kept one.
        if !gpu_visible {
            continue;
        }
        assert!(p.visible, "Gaussian {i}: visible on the GPU only");
        visible += 1;
        let rel = |a: f32, b: f64| ((a as f64 - b).abs() / b.abs().max(1.0)) as f32;
        let [x, y, z, o] = s.xy_depth_opacity;
        for (a, b, what) in [
            (x, p.mean2d[0], "x"),
            (y, p.mean2d[1], "y"),
            (z, p.depth, "depth"),
            (o, p.opacity, "opacity"),
        ] {
            assert!(rel(a, b) < 1e-5, "Gaussian {i} {what}: {a} vs {b}");
        }
        #[allow(clippy::needless_range_loop)]
        for k in 0..3 {
            // Conics of thin Gaussians are large and ill-conditioned: relative tolerance 1e-3.
            assert!(
                rel(s.conic[k], p.conic[k]) < 1e-3,
                "Gaussian {i} conic[{k}]: {} vs {}",
                s.conic[k],
                p.conic[k]
            );
            assert!(rel(rgb[i][k], p.rgb[k]) < 1e-5, "Gaussian {i} rgb[{k}]");
        }
    }
    assert!(visible > 100, "only {visible} visible");
    // And every Gaussian the reference sees inside the image is visible on the GPU too.
    let lost = want.iter().zip(&splats).filter(|(p, s)| {
        p.visible
            && p.mean2d[0] > 2.0
            && p.mean2d[0] < 62.0
            && p.mean2d[1] > 2.0
            && p.mean2d[1] < 46.0
            && s.tile_rect[0] > s.tile_rect[2]
    });
    assert_eq!(lost.count(), 0);
}

/// Binning, the tile sort and the tile ranges together against their references
/// (`reference::emit_isects`, `reference::radix_sort`, `reference::tile_ranges`), fed the GPU's
/// own splats: every tile's list is exactly the Gaussians whose box overlaps the tile, in
/// (depth, index) order.
#[test]
fn tile_lists_are_complete_and_depth_ordered() {
    let gpu = common::gpu();
    let mut r = Renderer::new(&gpu);
    let g = common::scene(700, 0, 0, 5);
    let cam = common::camera(150, 90);
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    for side in [16, 8] {
        r.set_full_tile(side).unwrap();
        check_tile_lists(&mut r, &g, &gg, &cam, side);
    }
}

fn check_tile_lists(
    r: &mut Renderer,
    g: &xgs_raster::Gaussians,
    gg: &GpuGaussians,
    cam: &xgs_raster::Camera,
    side: u32,
) {
    let stats = r.render_gpu(gg, cam, &RenderOptions::default()).unwrap();
    let (splats, _) = r.read_projection(gg).unwrap();
    let (tx, ty) = (cam.width.div_ceil(side), cam.height.div_ceil(side));
    let tiles = (tx * ty) as usize;
    let lists = r.read_tile_lists(tiles).unwrap();
    let mut order: Vec<u32> = (0..g.len() as u32).collect();
    order.sort_by(|&a, &b| {
        let (da, db) = (
            splats[a as usize].xy_depth_opacity[2],
            splats[b as usize].xy_depth_opacity[2],
        );
        da.total_cmp(&db).then(a.cmp(&b))
    });
    let rects: Vec<[u32; 4]> = splats.iter().map(|s| s.tile_rect).collect();
    let (tile_keys, gaussians) = reference::emit_isects::emit_isects(&rects, &order, tx);
    assert_eq!(tile_keys.len(), stats.intersections as usize);
    let (sorted_tiles, sorted_gaussians) =
        reference::radix_sort::radix_sort(&tile_keys, &gaussians, 32);
    let ranges = reference::tile_ranges::tile_ranges(&sorted_tiles, tiles);
    for (t, list) in lists.iter().enumerate() {
        let [a, b] = ranges[t];
        assert_eq!(
            list.as_slice(),
            &sorted_gaussians[a as usize..b as usize],
            "tile {t}"
        );
    }
}

/// GPU-driven renders (no count readback) equal exact-sized ones while the capacity suffices;
/// past it they drop intersections without failing, and the count tells.
#[test]
fn gpu_driven_render_matches_and_reports_overflow() {
    let gpu = common::gpu();
    let mut r = Renderer::new(&gpu);
    let g = common::scene(400, 3, 1, 12);
    let cam = common::camera(70, 50);
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    let opts = RenderOptions::default();
    let exact = r.render(&gg, &cam, &opts).unwrap();
    let m = r.last_stats().intersections;
    assert!(m > 100);
    r.set_gpu_driven(Some(m + m / 3));
    let driven = r.render(&gg, &cam, &opts).unwrap();
    assert_eq!(driven, exact);
    assert_eq!(r.read_isect_count().unwrap(), m);
    r.set_gpu_driven(Some(m / 2));
    let cut = r.render(&gg, &cam, &opts).unwrap();
    assert!(cut.rgb.iter().flatten().all(|v| v.is_finite()));
    assert_ne!(cut.rgb, exact.rgb);
    assert!(r.read_isect_count().unwrap() > m / 2);
}
