//! A semantic map made from a synthetic scene's ground truth (no optimisation): one Gaussian
//! per sampled depth pixel, its class's codeword favoured in its logits. It lets the Thinker
//! and its evaluation be tested without semantic distillation; it is not a Perceiver output.

use xgs_raster::Gaussians;

use super::grounding::Scene;
use crate::map::{MapData, Semantic};
use crate::synth::NO_INSTANCE;
use crate::{Error, Result};

/// Back-projects every `stride`-th pixel (both axes) of `frames`. Codeword k is the k-th
/// class (sorted) embedding; a Gaussian's logits are `peak` at its class, 0 elsewhere.
pub fn oracle_map(scene: &Scene, frames: &[usize], stride: usize, peak: f32) -> Result<MapData> {
    let classes: Vec<&String> = scene.embeddings.keys().collect();
    let l = classes.len();
    let dim = scene.embeddings.values().next().map_or(0, Vec::len);
    let k = &scene.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    let mut g = Gaussians {
        channels: l as u32,
        ..Default::default()
    };
    for &f in frames {
        let depth = scene.depth(f)?;
        let mask = scene.instance_mask(f)?;
        let p = scene.dir.join(format!("rgb/{}.png", scene.stems[f]));
        let rgb = image::open(&p)
            .map_err(|e| Error::corrupt(&p, e.to_string()))?
            .into_rgb8();
        let pose = &scene.trajectory.poses[f];
        for v in (0..h).step_by(stride.max(1)) {
            for u in (0..w).step_by(stride.max(1)) {
                let i = v * w + u;
                let (z, id) = (depth[i], mask[i]);
                if z <= 0.0 || id == NO_INSTANCE {
                    continue;
                }
                let Some(class) = scene.instance_classes.get(id as usize) else {
                    continue;
                };
                let c = nalgebra::Point3::new(
                    (u as f64 - k.cx) / k.fx * z,
                    (v as f64 - k.cy) / k.fy * z,
                    z,
                );
                let p = pose * c;
                let s = (0.7 * stride as f64 * z / k.fx).ln() as f32;
                let mut z_logits = vec![0.0f32; l];
                if let Some(ci) = classes.iter().position(|c| *c == class) {
                    z_logits[ci] = peak;
                }
                let px = rgb
                    .get_pixel(u as u32, v as u32)
                    .0
                    .map(|c| f32::from(c) / 255.0);
                g.push_rgb(
                    [p.x as f32, p.y as f32, p.z as f32],
                    [1.0, 0.0, 0.0, 0.0],
                    [s; 3],
                    3.0,
                    px,
                    &z_logits,
                );
            }
        }
    }
    let codebook = classes
        .iter()
        .flat_map(|c| scene.embeddings[*c].iter().copied())
        .collect();
    Ok(MapData {
        gaussians: g,
        semantic: Some(Semantic {
            dim,
            encoder: "oracle".into(),
            codebook,
            ..Default::default()
        }),
    })
}
