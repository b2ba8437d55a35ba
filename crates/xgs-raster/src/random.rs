//! Random Gaussians in front of a camera, distributed like gsplat's benchmark scenes (so timings
//! compare on the same kind of scene): depth U(1, 5) m, uniformly across the view, random
//! rotations, scales `exp(N(log_scale, 0.3))` m, opacity `sigmoid(N(0, 1))`, colour U(0, 1).

use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

use crate::scene::{Camera, Gaussians, SH_C0};

/// The camera of gsplat's benchmark: identity pose, 640×480, fx 535.4, fy 539.2.
pub fn bench_camera() -> Camera {
    Camera::identity(640, 480, 535.4, 539.2, 320.1, 247.6)
}

pub fn random_gaussians(
    n: usize,
    channels: u32,
    log_scale: f32,
    cam: &Camera,
    seed: u64,
) -> Gaussians {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut normal = || -> f32 { StandardNormal.sample(&mut rng) };
    let mut g = Gaussians {
        channels,
        ..Default::default()
    };
    let (w, h) = (cam.width as f32, cam.height as f32);
    let mut rng2 = rand::rngs::StdRng::seed_from_u64(seed ^ 0x9e37_79b9);
    for _ in 0..n {
        let z = rng2.random_range(1.0f32..5.0);
        let x = (rng2.random::<f32>() - 0.5) * z * (w / cam.fx);
        let y = (rng2.random::<f32>() - 0.5) * z * (h / cam.fy);
        let q = [normal(), normal(), normal(), normal()];
        let s = [
            normal() * 0.3 + log_scale,
            normal() * 0.3 + log_scale,
            normal() * 0.3 + log_scale,
        ];
        let rgb: [f32; 3] = [rng2.random(), rng2.random(), rng2.random()];
        g.means.push([x, y, z]);
        g.quats.push(q);
        g.log_scales.push(s);
        g.opacity_logits.push(normal());
        g.sh.push(rgb.map(|c| (c - 0.5) / SH_C0));
        for _ in 0..channels {
            g.features.push(rng2.random());
        }
    }
    g
}
