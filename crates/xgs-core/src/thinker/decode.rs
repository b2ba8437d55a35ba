//! Codebook weights and decoded features on the CPU (the small-map path and the reference the
//! GPU kernels are checked against).

use crate::map::MapData;
use crate::{Error, Result};

/// `softmax(z)` of one row, in f64 (max-subtracted, so any finite logits are safe).
pub fn softmax_f64(z: &[f32]) -> Vec<f64> {
    let m = z
        .iter()
        .fold(f64::NEG_INFINITY, |m, &v| m.max(f64::from(v)));
    let e: Vec<f64> = z.iter().map(|&v| (f64::from(v) - m).exp()).collect();
    let s: f64 = e.iter().sum();
    e.into_iter().map(|v| v / s).collect()
}

/// Shannon entropy (nats) of `softmax(z)`: `H = −Σ_k p_k ln p_k`.
pub fn entropy_f64(z: &[f32]) -> f64 {
    softmax_f64(z)
        .into_iter()
        .filter(|&p| p > 0.0)
        .map(|p| -p * p.ln())
        .sum()
}

fn semantic(map: &MapData) -> Result<&crate::map::Semantic> {
    map.semantic
        .as_ref()
        .ok_or_else(|| Error::Config("the map has no semantics (no codebook)".into()))
}

/// `N×L` codebook weights `wᵢ = softmax(zᵢ)`, row-major.
pub fn codebook_weights(map: &MapData) -> Result<Vec<f32>> {
    semantic(map)?;
    let l = map.gaussians.channels as usize;
    Ok(map
        .gaussians
        .features
        .chunks_exact(l)
        .flat_map(|z| softmax_f64(z).into_iter().map(|p| p as f32))
        .collect())
}

/// `N×D` decoded features `f̂ᵢ = Eᵀ softmax(zᵢ)` (not normalised), row-major.
pub fn decode_features(map: &MapData) -> Result<Vec<f32>> {
    let s = semantic(map)?;
    let l = map.gaussians.channels as usize;
    let d = s.dim;
    let mut out = vec![0.0f32; map.gaussians.len() * d];
    for (z, row) in map
        .gaussians
        .features
        .chunks_exact(l)
        .zip(out.chunks_exact_mut(d))
    {
        let w = softmax_f64(z);
        let mut acc = vec![0.0f64; d];
        for (k, wk) in w.iter().enumerate() {
            for (a, &e) in acc.iter_mut().zip(&s.codebook[k * d..(k + 1) * d]) {
                *a += wk * f64::from(e);
            }
        }
        for (o, a) in row.iter_mut().zip(acc) {
            *o = a as f32;
        }
    }
    Ok(out)
}

/// `rows×D` features `Eᵀw` of `rows×L` weight rows (e.g. the per-pixel weights of a render).
pub fn decode_weights(weights: &[f32], l: usize, codebook: &[f32], d: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; (weights.len() / l.max(1)) * d];
    for (w, f) in weights.chunks_exact(l).zip(out.chunks_exact_mut(d)) {
        for (k, &wk) in w.iter().enumerate() {
            for (o, &e) in f.iter_mut().zip(&codebook[k * d..(k + 1) * d]) {
                *o += wk * e;
            }
        }
    }
    out
}
