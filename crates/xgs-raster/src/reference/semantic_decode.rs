//! Reference of `shaders/semantic_decode.wgsl`: decoding rendered weights with the codebook,
//! `F = Eᵀw`, and the masked cos + L1 loss against a target table with its gradient to `w`.

/// `F` (`P×dim`) of weights `w` (`P×l`) with codebook `E` (`l×dim`).
pub fn semantic_decode(weights: &[f64], codebook: &[f64], l: usize, dim: usize) -> Vec<f64> {
    let p = weights.len() / l.max(1);
    let mut out = vec![0.0; p * dim];
    for s in 0..p {
        for c in 0..l {
            let w = weights[s * l + c];
            for d in 0..dim {
                out[s * dim + d] += w * codebook[c * dim + d];
            }
        }
    }
    out
}

/// Loss weights of the semantic term: `λ_cos·Σ(1 − cos)/V + λ_l1·Σ|F − t|/(D·V)` over the V
/// valid (unmasked) samples, so a mostly masked view weighs as much per valid sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SemanticLossConfig {
    /// λ_cos.
    pub lambda_cos: f64,
    /// λ_l1.
    pub lambda_l1: f64,
}

/// `(loss, dL/dw per sample (P×l))`; `row_from_sample[p] = None` masks sample `p`.
pub fn semantic_loss(
    weights: &[f64],
    codebook: &[f64],
    l: usize,
    dim: usize,
    table: &[f64],
    row_from_sample: &[Option<usize>],
    cfg: &SemanticLossConfig,
) -> (f64, Vec<f64>) {
    let p_count = row_from_sample.len();
    let valid = row_from_sample
        .iter()
        .filter(|r| r.is_some())
        .count()
        .max(1);
    let f = semantic_decode(weights, codebook, l, dim);
    let scale_cos = cfg.lambda_cos / valid as f64;
    let scale_l1 = cfg.lambda_l1 / (dim * valid) as f64;
    let mut loss = 0.0;
    let mut v_w = vec![0.0; p_count * l];
    for (p, row) in row_from_sample.iter().enumerate() {
        let Some(r) = *row else { continue };
        let fs = &f[p * dim..(p + 1) * dim];
        let t = &table[r * dim..(r + 1) * dim];
        let ft: f64 = fs.iter().zip(t).map(|(a, b)| a * b).sum();
        let nf_raw = fs.iter().map(|a| a * a).sum::<f64>().sqrt();
        let nf = nf_raw.max(1e-8);
        let nt = t.iter().map(|a| a * a).sum::<f64>().sqrt().max(1e-8);
        let cos = ft / (nf * nt);
        let l1: f64 = fs.iter().zip(t).map(|(a, b)| (a - b).abs()).sum();
        loss += scale_cos * (1.0 - cos) + scale_l1 * l1;
        let a = -scale_cos / (nf * nt);
        let b = if nf_raw > 1e-8 {
            scale_cos * cos / (nf * nf)
        } else {
            0.0
        };
        for d in 0..dim {
            let diff = fs[d] - t[d];
            let sign = if diff > 0.0 {
                1.0
            } else if diff < 0.0 {
                -1.0
            } else {
                0.0
            };
            let g = a * t[d] + b * fs[d] + scale_l1 * sign;
            for c in 0..l {
                v_w[p * l + c] += g * codebook[c * dim + d];
            }
        }
    }
    (loss, v_w)
}
