//! Reference of `relevance`: contrastive prompt relevance of weight rows, in f64, straight
//! from the definition (decoding each row to D dimensions; the kernel's folded tables are not
//! used here, so the test checks them too).
//!
//! `w = softmax(z)` (logit rows) or the row itself (weight rows); `f̂ = Eᵀw`;
//! `f̃ = f̂ / (‖f̂‖ + ε)`; `r = min_n 1 / (1 + exp(τ (f̃·t⁻ₙ − f̃·t⁺)))`; rows whose weights
//! sum below `min_mass` get 0. `t⁺`, `t⁻ₙ` are taken as given (the caller normalises them).

/// The inputs of one relevance evaluation, unpadded, row-major.
pub struct RelevanceInput<'a> {
    /// `rows × L`.
    pub rows: &'a [f32],
    /// L, weights per row.
    pub codewords: usize,
    /// Rows are logits (softmax applied) rather than weights.
    pub logits: bool,
    /// `L × D`.
    pub codebook: &'a [f32],
    /// D, embedding dimension.
    pub dim: usize,
    /// `D`.
    pub positive: &'a [f32],
    /// `K × D`.
    pub negatives: &'a [f32],
    /// τ, the contrast temperature.
    pub tau: f64,
    /// ε of the normalisation `f̂ / (‖f̂‖ + ε)`.
    pub eps: f64,
    /// Rows whose weights sum below this get 0.
    pub min_mass: f64,
}

/// Relevance of every row, as defined in the module docs.
pub fn relevance(x: &RelevanceInput) -> Vec<f64> {
    let (l, d) = (x.codewords, x.dim);
    x.rows
        .chunks_exact(l)
        .map(|row| {
            let mut w: Vec<f64> = row.iter().map(|&v| f64::from(v)).collect();
            if x.logits {
                let m = w.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
                w.iter_mut().for_each(|v| *v = (*v - m).exp());
                let s: f64 = w.iter().sum();
                w.iter_mut().for_each(|v| *v /= s);
            }
            if w.iter().sum::<f64>() < x.min_mass {
                return 0.0;
            }
            let mut f = vec![0.0f64; d];
            for (k, wk) in w.iter().enumerate() {
                for (fj, &e) in f.iter_mut().zip(&x.codebook[k * d..(k + 1) * d]) {
                    *fj += wk * f64::from(e);
                }
            }
            let n = f.iter().map(|v| v * v).sum::<f64>().sqrt() + x.eps;
            let dot = |t: &[f32]| f.iter().zip(t).map(|(a, &b)| a * f64::from(b)).sum::<f64>() / n;
            let pos = dot(x.positive);
            x.negatives
                .chunks_exact(d)
                .map(|t| 1.0 / (1.0 + (x.tau * (dot(t) - pos)).exp()))
                .fold(1.0, f64::min)
        })
        .collect()
}
