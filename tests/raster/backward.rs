//! GPU backward vs the f64 CPU reference backward (itself checked against central finite
//! differences in `reference::tests::fd`), on random scenes, for every parameter kind and the
//! camera pose, full and grid mode.
//!
//! Tolerance: per parameter kind, |gpu − ref| ≤ 1e-4·max|ref| + 1e-6 for ≥ 99% of entries
//! and ≤ 1e-3·max|ref| for all (measured: ~1e-6 relative). The GPU sums contributions in f32 with atomics, in no fixed
//! order, and rebuilds transmittance by division, so it agrees to f32 rounding of sums, not to
//! f64 precision; a Gaussian at the alpha cut-off can flip on one side.

mod common;

use rand::{Rng, SeedableRng};
use xgs_raster::{
    Camera, Gaussians, GpuGaussians, Gradients, OutputGrads, RenderOptions, Renderer, reference,
};

fn random_grads(px: usize, channels: usize, seed: u64) -> OutputGrads {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut r = || rng.random_range(-1.0f32..1.0);
    OutputGrads {
        rgb: (0..px).map(|_| [r(), r(), r()]).collect(),
        depth: (0..px).map(|_| r()).collect(),
        alpha: (0..px).map(|_| r()).collect(),
        features: (0..px * channels).map(|_| r()).collect(),
    }
}

fn check(what: &str, got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    if want.is_empty() {
        return;
    }
    let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let tight = 1e-4 * scale + 1e-6;
    let loose = 1e-3 * scale + 1e-6;
    let mut over = 0;
    let mut worst = 0.0f32;
    for (g, w) in got.iter().zip(want) {
        let d = (g - w).abs();
        assert!(d.is_finite(), "{what}: non-finite gradient");
        worst = worst.max(d);
        if d > tight {
            over += 1;
        }
    }
    eprintln!(
        "{what}: max |ref| {scale:.3e}, worst |Δ| {worst:.3e}, {over}/{} over tight",
        got.len()
    );
    assert!(
        worst <= loose,
        "{what}: worst difference {worst} (scale {scale})"
    );
    assert!(
        over as f64 <= 0.01 * got.len() as f64,
        "{what}: {over} of {} entries off",
        got.len()
    );
}

fn compare(label: &str, got: &Gradients, want: &Gradients) {
    let f3 = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<_>>();
    let f4 = |v: &[[f32; 4]]| v.iter().flatten().copied().collect::<Vec<_>>();
    check(&format!("{label} means"), &f3(&got.means), &f3(&want.means));
    check(&format!("{label} quats"), &f4(&got.quats), &f4(&want.quats));
    check(
        &format!("{label} log_scales"),
        &f3(&got.log_scales),
        &f3(&want.log_scales),
    );
    check(
        &format!("{label} opacity"),
        &got.opacity_logits,
        &want.opacity_logits,
    );
    check(&format!("{label} sh"), &f3(&got.sh), &f3(&want.sh));
    check(&format!("{label} features"), &got.features, &want.features);
    check(&format!("{label} pose"), &got.pose, &want.pose);
}

fn run(label: &str, g: &Gaussians, cam: &Camera, opts: &RenderOptions, seed: u64) {
    let gpu = common::gpu();
    run_with(label, g, cam, opts, seed, Renderer::new(&gpu));
}

fn run_with(
    label: &str,
    g: &Gaussians,
    cam: &Camera,
    opts: &RenderOptions,
    seed: u64,
    mut r: Renderer,
) {
    let gpu = r.gpu.clone();
    let (w, h) = opts.output_size(cam);
    let grads = random_grads((w * h) as usize, g.channels as usize, seed);
    let gg = GpuGaussians::upload(&gpu, g).unwrap();
    let got = r.backward(&gg, cam, opts, &grads).unwrap();
    let want = reference::render_backward(g, cam, opts, &grads);
    compare(label, &got, &want);
}

#[test]
fn backward_matches_reference() {
    for (i, &(w, h, n, ch, deg)) in [
        (40u32, 32u32, 120usize, 0u32, 0u32),
        (37, 29, 150, 5, 1),
        (48, 33, 100, 8, 3),
        (33, 40, 90, 3, 2),
    ]
    .iter()
    .enumerate()
    {
        let g = common::scene(n, ch, deg, 300 + i as u64);
        let cam = common::camera(w, h);
        let opts = RenderOptions {
            background: [0.3, 0.2, 0.1],
            ..Default::default()
        };
        run(
            &format!("{w}x{h} ch={ch} deg={deg}"),
            &g,
            &cam,
            &opts,
            i as u64,
        );
    }
}

#[test]
fn grid_backward_matches_reference() {
    let g = common::scene(150, 4, 0, 77);
    let cam = common::camera(53, 41);
    for (s, oh, ow) in [(2u32, 1u32, 0u32), (3, 0, 2)] {
        run(
            &format!("grid s={s}"),
            &g,
            &cam,
            &RenderOptions::grid(s, oh, ow),
            9,
        );
    }
}

/// Pose-only backward gives the same dL/dτ as the full one.
#[test]
fn pose_only_backward_gives_the_same_pose_gradient() {
    let gpu = common::gpu();
    let mut r = Renderer::new(&gpu);
    let g = common::scene(200, 0, 0, 5);
    let cam = common::camera(48, 36);
    let opts = RenderOptions::default();
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    let grads = random_grads(48 * 36, 0, 3);
    let full = r.backward(&gg, &cam, &opts, &grads).unwrap();
    r.render_gpu(&gg, &cam, &opts).unwrap();
    r.upload_output_grads(&gg, &grads).unwrap();
    let out = xgs_raster::GpuGradients::new(&gpu, &gg);
    r.backward_gpu(&gg, &out, true).unwrap();
    let pose_only = out.download(&gpu).unwrap();
    check("pose-only pose", &pose_only.pose, &full.pose);
}

/// Every accumulation strategy (subgroup pre-sum or not, float atomics or the CAS loop) gives
/// the same gradients, so adapters without subgroups or f32 atomics are covered on CI.
#[test]
fn every_accumulation_strategy_agrees() {
    use xgs_raster::kernels::rasterize_backward::Accumulation;
    let gpu = common::gpu();
    let g = common::scene(100, 3, 1, 55);
    let cam = common::camera(35, 30);
    for (subgroups, float_atomics) in [(false, true), (true, false), (false, false)] {
        let acc = Accumulation {
            subgroups: subgroups && gpu.features.contains(xgs_raster::wgpu::Features::SUBGROUP),
            float_atomics: float_atomics && gpu.has_f32_atomics(),
        };
        let r = Renderer::with_accumulation(&gpu, acc);
        run_with(
            &format!("{acc:?}"),
            &g,
            &cam,
            &RenderOptions::default(),
            4,
            r,
        );
    }
}

/// Every full-render tile side (16 on GPUs, 8 on CPU adapters, 4) and both staging strategies
/// (workgroup memory, subgroup shuffles) give the reference's gradients, whichever ones this
/// adapter uses by default.
#[test]
fn every_tile_side_and_staging_matches_the_reference() {
    use xgs_raster::kernels::rasterize::Staging;
    use xgs_raster::kernels::rasterize_backward::Accumulation;
    let gpu = common::gpu();
    let g = common::scene(140, 3, 1, 91);
    let cam = common::camera(47, 35);
    for staging in [Staging::SharedMemory, Staging::SubgroupShuffle] {
        for side in [4, 8, 16] {
            let mut r = Renderer::with_paths(&gpu, Accumulation::for_gpu(&gpu), staging);
            r.set_full_tile(side).unwrap();
            run_with(
                &format!("{staging:?} tile {side}"),
                &g,
                &cam,
                &RenderOptions::default(),
                6,
                r,
            );
        }
    }
}
