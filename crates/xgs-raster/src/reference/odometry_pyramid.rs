//! Reference of `odometry_pyramid`, in f64: level 0 of the reference (rendered) and observed
//! pyramids, the 2×2 merge to the next level and the observed intensity gradients.

pub use crate::kernels::layout::ODOMETRY_UNOBSERVED;

/// Rec. 601 luma, the odometry's intensity.
pub fn luma(c: [f64; 3]) -> f64 {
    0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]
}

/// Level 0: `(intensity, surface depth)` of the render (`rgbd` = colour and alpha-weighted
/// depth, `t` = transmittance; the depth is the alpha-weighted one, as the mapping loss fits it,
/// and 0 where alpha ≤ `alpha_threshold`) and `(intensity, depth)` of the observed frame (depth
/// ≤ 0 or NaN → 0; a negative red channel: [`ODOMETRY_UNOBSERVED`], depth 0).
pub fn odometry_base(
    rgbd: &[[f32; 4]],
    t: &[f32],
    observed: &[[f32; 4]],
    alpha_threshold: f64,
) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let reference = rgbd
        .iter()
        .zip(t)
        .map(|(r, &t)| {
            let alpha = 1.0 - f64::from(t);
            let d = f64::from(r[3]);
            let z = if alpha > alpha_threshold && d > 0.0 {
                d
            } else {
                0.0
            };
            [luma([r[0], r[1], r[2]].map(f64::from)), z]
        })
        .collect();
    let observed = observed
        .iter()
        .map(|o| {
            if o[0] < 0.0 {
                return [ODOMETRY_UNOBSERVED, 0.0];
            }
            let z = f64::from(o[3]);
            [
                luma([o[0], o[1], o[2]].map(f64::from)),
                if z > 0.0 { z } else { 0.0 },
            ]
        })
        .collect();
    (reference, observed)
}

/// The next level of a `width × height` level: intensity averaged over each 2×2 block
/// ([`ODOMETRY_UNOBSERVED`] if any of it is unobserved), depth averaged over the block's depths
/// within `depth_merge` of its nearest (0 if none).
pub fn odometry_downsample(
    level: &[[f64; 2]],
    width: u32,
    height: u32,
    depth_merge: f64,
) -> Vec<[f64; 2]> {
    let (w, h) = (width / 2, height / 2);
    let at = |x: u32, y: u32| level[(y * width + x) as usize];
    let mut out = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        for x in 0..w {
            let block = [
                at(2 * x, 2 * y),
                at(2 * x + 1, 2 * y),
                at(2 * x, 2 * y + 1),
                at(2 * x + 1, 2 * y + 1),
            ];
            let i = if block.iter().all(|b| b[0] >= 0.0) {
                block.iter().map(|b| b[0]).sum::<f64>() / 4.0
            } else {
                ODOMETRY_UNOBSERVED
            };
            let zmin = block
                .iter()
                .map(|b| b[1])
                .filter(|&z| z > 0.0)
                .fold(f64::INFINITY, f64::min);
            let near: Vec<f64> = block
                .iter()
                .map(|b| b[1])
                .filter(|&z| z > 0.0 && z <= zmin * (1.0 + depth_merge))
                .collect();
            let z = if near.is_empty() {
                0.0
            } else {
                near.iter().sum::<f64>() / near.len() as f64
            };
            out.push([i, z]);
        }
    }
    out
}

/// Intensity gradients (per pixel) of a level: central differences inside, one-sided at the
/// borders and beside unobserved pixels, 0 along a side of one pixel and at an unobserved pixel.
pub fn odometry_gradients(level: &[[f64; 2]], width: u32, height: u32) -> Vec<[f64; 2]> {
    let at = |x: u32, y: u32| level[(y * width + x) as usize][0];
    let seen = |x: u32, y: u32| at(x, y) >= 0.0;
    let mut out = Vec::with_capacity(level.len());
    for y in 0..height {
        for x in 0..width {
            if !seen(x, y) {
                out.push([0.0, 0.0]);
                continue;
            }
            let x0 = if x > 0 && seen(x - 1, y) { x - 1 } else { x };
            let x1 = if x + 1 < width && seen(x + 1, y) {
                x + 1
            } else {
                x
            };
            let y0 = if y > 0 && seen(x, y - 1) { y - 1 } else { y };
            let y1 = if y + 1 < height && seen(x, y + 1) {
                y + 1
            } else {
                y
            };
            let gx = if x1 > x0 {
                (at(x1, y) - at(x0, y)) / f64::from(x1 - x0)
            } else {
                0.0
            };
            let gy = if y1 > y0 {
                (at(x, y1) - at(x, y0)) / f64::from(y1 - y0)
            } else {
                0.0
            };
            out.push([gx, gy]);
        }
    }
    out
}
