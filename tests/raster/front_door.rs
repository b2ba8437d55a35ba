//! The front door (`xgs_raster::render` and `Rendered::backward`) against the `Renderer`
//! methods it is built on: the same images, the same gradients, and misuse as an `Err`.
//!
//! Forward outputs must match bit for bit (one pipeline, run the same way). Gradients are
//! summed with float atomics in no fixed order, so they agree to f32 rounding of the sums:
//! |Δ| ≤ 1e-4·max|g| + 1e-6 per parameter kind.

mod common;

use rand::{Rng, SeedableRng};
use xgs_raster::{
    Gaussians, GpuGaussians, GpuGradients, Gradients, OutputGrads, RenderOptions, Renderer,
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

fn flat(g: &Gradients) -> Vec<(&'static str, Vec<f32>)> {
    let f3 = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<_>>();
    vec![
        ("means", f3(&g.means)),
        ("quats", g.quats.iter().flatten().copied().collect()),
        ("log_scales", f3(&g.log_scales)),
        ("opacity_logits", g.opacity_logits.clone()),
        ("sh", f3(&g.sh)),
        ("features", g.features.clone()),
        ("pose", g.pose.to_vec()),
    ]
}

fn assert_same_gradients(label: &str, got: &Gradients, want: &Gradients) {
    for ((name, a), (_, b)) in flat(got).into_iter().zip(flat(want)) {
        assert_eq!(a.len(), b.len(), "{label} {name}: length");
        let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        let (worst, _) = common::compare(&a, &b, 0.0);
        assert!(
            worst <= 1e-4 * scale + 1e-6,
            "{label} {name}: worst |Δ| {worst} (scale {scale})"
        );
    }
}

fn scene() -> Gaussians {
    common::scene(150, 3, 1, 7)
}

#[test]
fn front_door_render_equals_renderer_render() {
    let gpu = common::gpu();
    let g = scene();
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    let cam = common::camera(40, 30);
    let mut front = Renderer::new(&gpu);
    let mut plain = Renderer::new(&gpu);
    for opts in [
        RenderOptions::default(),
        RenderOptions {
            background: [0.2, 0.4, 0.6],
            count_touched: true,
            ..RenderOptions::grid(3, 1, 2)
        },
    ] {
        let want = plain.render(&gg, &cam, &opts).unwrap();
        let got = xgs_raster::render(&mut front, &gg, &cam, &opts).unwrap();
        assert_eq!(got.stats().out_width, want.width);
        assert_eq!(got.stats().out_height, want.height);
        assert!(want.alpha.iter().any(|&a| a > 0.1), "the scene is visible");
        assert_eq!(got.output(), &want, "{opts:?}");
        assert_eq!(got.into_output(), want);
    }
}

#[test]
fn front_door_backward_equals_renderer_backward() {
    let gpu = common::gpu();
    let g = scene();
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    let cam = common::camera(40, 30);
    let mut r = Renderer::new(&gpu);
    for (i, opts) in [RenderOptions::default(), RenderOptions::grid(2, 1, 0)]
        .into_iter()
        .enumerate()
    {
        let (w, h) = opts.output_size(&cam);
        let grads = random_grads((w * h) as usize, 3, 11 + i as u64);
        let want = r.backward(&gg, &cam, &opts, &grads).unwrap();
        assert!(
            want.means.iter().flatten().any(|v| v.abs() > 1e-3),
            "gradients are not all zero"
        );

        let got = xgs_raster::render(&mut r, &gg, &cam, &opts)
            .unwrap()
            .backward(&grads)
            .unwrap();
        assert_same_gradients(&format!("{opts:?} backward"), &got, &want);

        let out = GpuGradients::new(&gpu, &gg);
        xgs_raster::render(&mut r, &gg, &cam, &opts)
            .unwrap()
            .backward_into(&grads, &out)
            .unwrap();
        let on_gpu = out.download(&gpu).unwrap();
        assert_same_gradients(&format!("{opts:?} backward_into"), &on_gpu, &want);
    }

    // Empty output gradients mean zero: every parameter gradient is zero.
    let zero = xgs_raster::render(&mut r, &gg, &cam, &RenderOptions::default())
        .unwrap()
        .backward(&OutputGrads::default())
        .unwrap();
    for (name, v) in flat(&zero) {
        assert!(v.iter().all(|&x| x == 0.0), "{name} of a zero loss");
    }
}

#[test]
fn misuse_is_an_error_not_a_panic() {
    let gpu = common::gpu();
    let g = scene();
    let gg = GpuGaussians::upload(&gpu, &g).unwrap();
    let cam = common::camera(40, 30);
    let opts = RenderOptions::default();
    let mut r = Renderer::new(&gpu);

    let px = 40 * 30;
    let short = random_grads(px - 1, 3, 1);
    let rendered = xgs_raster::render(&mut r, &gg, &cam, &opts).unwrap();
    assert!(rendered.backward(&short).is_err(), "rgb one pixel short");
    let mut features = random_grads(px, 3, 2);
    features.features.pop();
    let rendered = xgs_raster::render(&mut r, &gg, &cam, &opts).unwrap();
    assert!(rendered.backward(&features).is_err(), "features short");

    let other = GpuGaussians::upload(&gpu, &common::scene(20, 3, 1, 8)).unwrap();
    let wrong = GpuGradients::new(&gpu, &other);
    let rendered = xgs_raster::render(&mut r, &gg, &cam, &opts).unwrap();
    assert!(
        rendered
            .backward_into(&random_grads(px, 3, 3), &wrong)
            .is_err(),
        "gradient buffers of other Gaussians"
    );

    let mut bad_cams = Vec::new();
    for (w, h) in [(0, 30), (40, 0), (70_000, 70_000), (30_000, 30_000)] {
        bad_cams.push(("size", common::camera(w, h)));
    }
    let mut c = cam;
    c.fx = f32::NAN;
    bad_cams.push(("NaN fx", c));
    let mut c = cam;
    c.translation[1] = f32::NAN;
    bad_cams.push(("NaN translation", c));
    let mut c = cam;
    c.rotation[2][0] = f32::INFINITY;
    bad_cams.push(("infinite rotation", c));
    let mut c = cam;
    c.near = f32::NAN;
    bad_cams.push(("NaN near", c));
    for (what, c) in bad_cams {
        assert!(
            xgs_raster::render(&mut r, &gg, &c, &opts).is_err(),
            "{what} {}×{}",
            c.width,
            c.height
        );
    }
    assert!(
        xgs_raster::render(&mut r, &gg, &cam, &RenderOptions::grid(2, 0, 2)).is_err(),
        "offset past the stride"
    );

    // After every refusal the renderer still renders and back-propagates.
    let grads = xgs_raster::render(&mut r, &gg, &cam, &opts)
        .unwrap()
        .backward(&random_grads(px, 3, 4))
        .unwrap();
    assert_eq!(grads.means.len(), g.len());
}
