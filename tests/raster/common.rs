//! Shared helpers of the GPU tests. A test that needs an adapter FAILS without one: CI must
//! never pass by skipping the GPU.

#![allow(dead_code)]

use xgs_raster::GpuContext;

pub fn gpu() -> GpuContext {
    match GpuContext::new(None) {
        Ok(g) => {
            eprintln!("adapter: {}", g.describe());
            g
        }
        Err(e) => panic!("GPU tests need an adapter (lavapipe on CI): {e}"),
    }
}

use rand::{Rng, SeedableRng};
use xgs_raster::{Camera, Gaussians, SH_C0};

/// A small camera looking down +z, with a slight rotation so no axis is trivial.
pub fn camera(width: u32, height: u32) -> Camera {
    let mut cam = Camera::identity(
        width,
        height,
        0.9 * width as f32,
        0.9 * width as f32,
        width as f32 * 0.47,
        height as f32 * 0.53,
    );
    let (s, c) = (0.1f32.sin(), 0.1f32.cos());
    cam.rotation = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]];
    cam.translation = [0.05, -0.02, 0.1];
    cam.near = 0.2;
    cam
}

/// Random Gaussians in and around the view: some straddle the near plane and the image and
/// tile borders, some have degenerate (tiny or flat) scales, some near-zero opacity.
pub fn scene(n: usize, channels: u32, sh_degree: u32, seed: u64) -> Gaussians {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let k = xgs_raster::sh_coeffs(sh_degree);
    let mut g = Gaussians {
        sh_degree,
        channels,
        ..Default::default()
    };
    for i in 0..n {
        let z = if i % 17 == 0 {
            rng.random_range(0.0..0.4)
        } else {
            rng.random_range(0.6..4.0)
        };
        let x = rng.random_range(-0.8..0.8) * z;
        let y = rng.random_range(-0.6..0.6) * z;
        g.means.push([x, y, z]);
        g.quats.push([
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ]);
        let base = rng.random_range(-4.0..-1.5);
        let mut s = [
            base + rng.random_range(-0.5..0.5),
            base + rng.random_range(-0.5..0.5),
            base + rng.random_range(-0.5..0.5),
        ];
        if i % 23 == 0 {
            s[rng.random_range(0..3)] = -12.0; // flat: a disc
        }
        if i % 29 == 0 {
            s = [-15.0; 3]; // degenerate: smaller than the low-pass filter
        }
        g.log_scales.push(s);
        g.opacity_logits.push(if i % 31 == 0 {
            -9.0
        } else {
            rng.random_range(-2.0..3.0)
        });
        for j in 0..k {
            if j == 0 {
                let rgb: [f32; 3] = [rng.random(), rng.random(), rng.random()];
                g.sh.push(rgb.map(|c| (c - 0.5) / SH_C0));
            } else {
                g.sh.push([
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.3..0.3),
                ]);
            }
        }
        for _ in 0..channels {
            g.features.push(rng.random_range(-1.0..1.0));
        }
    }
    g
}

/// Largest absolute difference and the fraction of entries over `tol`.
pub fn compare(a: &[f32], b: &[f32], tol: f32) -> (f32, f64) {
    assert_eq!(a.len(), b.len());
    let mut max = 0.0f32;
    let mut over = 0usize;
    for (x, y) in a.iter().zip(b) {
        let d = (x - y).abs();
        if d.is_nan() || d > tol {
            over += 1;
        }
        if d > max || d.is_nan() {
            max = if d.is_nan() { f32::INFINITY } else { d };
        }
    }
    (max, over as f64 / a.len().max(1) as f64)
}
