//! What a query returns: the Gaussians above the threshold, their centroid and box, the map
//! subset; heatmap images; views around the match.

use serde::Serialize;
use xgs_raster::{Camera, Gaussians};

use super::gpu::RelevanceImage;
use crate::camera::to_gpu_camera;
use crate::map::MapData;

/// The Gaussians whose relevance exceeds δ.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Selection {
    /// δ.
    pub threshold: f32,
    /// Gaussians selected.
    pub count: usize,
    /// Their indices.
    pub indices: Vec<u32>,
    /// Opacity-weighted mean of the selected centres (None when nothing is selected).
    pub centroid: Option<[f32; 3]>,
    /// Axis-aligned box of the selected centres: per axis the 2nd..98th percentile once 50 or
    /// more are selected (so a few stray Gaussians do not stretch it), else min..max.
    pub box_min: Option<[f32; 3]>,
    /// Upper corner of that box.
    pub box_max: Option<[f32; 3]>,
    /// The largest relevance of any Gaussian.
    pub max_relevance: f32,
}

impl Selection {
    /// Selects the Gaussians of `g` whose `relevance` exceeds `threshold`.
    pub fn new(g: &Gaussians, relevance: &[f32], threshold: f32) -> Selection {
        let indices: Vec<u32> = relevance
            .iter()
            .enumerate()
            .filter(|(_, r)| **r > threshold)
            .map(|(i, _)| i as u32)
            .collect();
        let max_relevance = relevance.iter().copied().fold(0.0, f32::max);
        if indices.is_empty() {
            return Selection {
                threshold,
                max_relevance,
                ..Default::default()
            };
        }
        let (mut c, mut wsum) = ([0.0f64; 3], 0.0f64);
        for &i in &indices {
            let w = 1.0 / (1.0 + (-f64::from(g.opacity_logits[i as usize])).exp());
            for (a, &m) in c.iter_mut().zip(&g.means[i as usize]) {
                *a += w * f64::from(m);
            }
            wsum += w;
        }
        let (mut lo, mut hi) = ([0.0f32; 3], [0.0f32; 3]);
        for axis in 0..3 {
            let mut v: Vec<f32> = indices.iter().map(|&i| g.means[i as usize][axis]).collect();
            v.sort_by(f32::total_cmp);
            let n = v.len();
            let (a, b) = if n >= 50 {
                (n * 2 / 100, n - 1 - n * 2 / 100)
            } else {
                (0, n - 1)
            };
            lo[axis] = v[a];
            hi[axis] = v[b];
        }
        Selection {
            threshold,
            count: indices.len(),
            indices,
            centroid: Some(c.map(|x| (x / wsum.max(1e-12)) as f32)),
            box_min: Some(lo),
            box_max: Some(hi),
            max_relevance,
        }
    }
}

/// The Gaussians at `indices` (semantics kept).
pub fn subset(map: &MapData, indices: &[u32]) -> MapData {
    let g = &map.gaussians;
    let (k, c) = (g.sh_coeffs(), g.channels as usize);
    let mut out = Gaussians {
        sh_degree: g.sh_degree,
        channels: g.channels,
        ..Default::default()
    };
    for &i in indices {
        let i = i as usize;
        out.means.push(g.means[i]);
        out.quats.push(g.quats[i]);
        out.log_scales.push(g.log_scales[i]);
        out.opacity_logits.push(g.opacity_logits[i]);
        out.sh.extend_from_slice(&g.sh[i * k..(i + 1) * k]);
        out.features
            .extend_from_slice(&g.features[i * c..(i + 1) * c]);
    }
    let semantic = map.semantic.as_ref().map(|s| crate::map::Semantic {
        supervision: s
            .supervision
            .as_ref()
            .map(|v| indices.iter().map(|&i| v[i as usize]).collect()),
        ..s.clone()
    });
    MapData {
        gaussians: out,
        semantic,
    }
}

/// Google's Turbo colour map (polynomial fit), `t` in [0, 1].
pub fn turbo(t: f32) -> [f32; 3] {
    let t = t.clamp(0.0, 1.0);
    let p = |c: [f32; 6]| c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))));
    [
        p([
            0.135_721_38,
            4.615_392_6,
            -42.660_324,
            132.131_08,
            -152.942_4,
            59.286_38,
        ]),
        p([
            0.091_402_61,
            2.194_188_4,
            4.842_966_6,
            -14.185_033,
            4.277_298_6,
            2.829_566,
        ]),
        p([
            0.106_673_3,
            12.641_946,
            -60.582_047,
            110.362_77,
            -89.903_11,
            27.348_25,
        ]),
    ]
    .map(|v| v.clamp(0.0, 1.0))
}

/// RGB8 pixels of the relevance colour-mapped over the render: `0.45·render + 0.55·turbo(r)`
/// where the render is covered (alpha ≥ 0.5), the render alone elsewhere.
pub fn heatmap_overlay(img: &RelevanceImage) -> Vec<u8> {
    img.relevance
        .iter()
        .zip(&img.rgb)
        .zip(&img.alpha)
        .flat_map(|((&r, rgb), &a)| {
            let c = turbo(r);
            let px: [f32; 3] = std::array::from_fn(|k| {
                if a >= 0.5 {
                    0.45 * rgb[k] + 0.55 * c[k]
                } else {
                    rgb[k]
                }
            });
            px.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        })
        .collect()
}

/// `count` cameras on a circle around `center` (world z up), 30° above it, each looking at
/// it from `distance`, `width × height` with a ~62° horizontal field of view.
pub fn orbit_cameras(
    center: [f32; 3],
    distance: f32,
    count: usize,
    width: u32,
    height: u32,
) -> Vec<Camera> {
    let c = nalgebra::Point3::new(
        f64::from(center[0]),
        f64::from(center[1]),
        f64::from(center[2]),
    );
    let d = f64::from(distance.max(1e-3));
    let k = crate::camera::Intrinsics {
        fx: 0.83 * f64::from(width),
        fy: 0.83 * f64::from(width),
        cx: (f64::from(width) - 1.0) / 2.0,
        cy: (f64::from(height) - 1.0) / 2.0,
        width,
        height,
        distortion: None,
    };
    (0..count)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / count.max(1) as f64
                - std::f64::consts::FRAC_PI_2;
            let e = 30f64.to_radians();
            let eye = c + nalgebra::Vector3::new(a.cos() * e.cos(), a.sin() * e.cos(), e.sin()) * d;
            let pose = crate::camera::look_at(eye, c);
            to_gpu_camera(&pose, &k, 0.01, 1000.0)
        })
        .collect()
}
