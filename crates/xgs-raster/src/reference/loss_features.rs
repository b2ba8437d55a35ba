//! Reference of `loss_features`: masked `(1 − cosine)` + L1 between rendered and target
//! features, normalised by the constant pixel count `P` (as `loss_rgbd`):
//! `L = λ_cos·Σ_p valid_p·(1 − cos(f_p, t_p))/P + λ_l1·Σ_p valid_p·Σ_c |f − t|/(C·P)`, norms
//! clamped at [`COS_EPS`](super::losses::COS_EPS). `valid` is a per-pixel weight (1 valid,
//! 0 masked), not differentiated.

use super::losses::{FeatureLossWeights, SizeError, check, feature_pixel};

/// `(L, dL/df)` for `P = valid.len()` pixels of `channels` channels each (pixel-major).
pub fn loss_features(
    features: &[f64],
    target: &[f64],
    valid: &[f64],
    channels: usize,
    weights: FeatureLossWeights,
) -> Result<(f64, Vec<f64>), SizeError> {
    let n = valid.len();
    check("loss_features render", features.len(), n * channels)?;
    check("loss_features target", target.len(), n * channels)?;
    let mut grad = vec![0.0; n * channels];
    if n == 0 || channels == 0 {
        return Ok((0.0, grad));
    }
    let mut value = 0.0;
    for p in (0..n).filter(|&p| valid[p] != 0.0) {
        let span = p * channels..(p + 1) * channels;
        value += feature_pixel(
            &features[span.clone()],
            &target[span.clone()],
            weights,
            valid[p] / n as f64,
            &mut grad[span],
        );
    }
    Ok((value, grad))
}
