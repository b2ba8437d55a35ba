//! Reference of `shaders/vq_assign.wgsl`: hard nearest-codeword assignment with the paper's
//! confidence `p_n = max_k softmax(−‖x_n − e_k‖/τ)_k`; features below `min_confidence` are
//! masked (`None`). Ties go to the lowest index.

/// `(codeword or None, confidence)` per feature; `features` is `N×dim`, `codebook` `L×dim`.
pub fn vq_assign(
    features: &[f64],
    codebook: &[f64],
    dim: usize,
    temperature: f64,
    min_confidence: f64,
) -> Vec<(Option<usize>, f64)> {
    let l_count = codebook.len().checked_div(dim).unwrap_or(0);
    features
        .chunks_exact(dim.max(1))
        .map(|x| {
            let dists: Vec<f64> = (0..l_count)
                .map(|l| {
                    let e = &codebook[l * dim..(l + 1) * dim];
                    x.iter()
                        .zip(e)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f64>()
                        .sqrt()
                })
                .collect();
            let Some((best, &m)) = dists
                .iter()
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(b.1).then(a.0.cmp(&b.0)))
            else {
                return (None, 0.0);
            };
            let s: f64 = dists.iter().map(|d| (-(d - m) / temperature).exp()).sum();
            let p = 1.0 / s.max(1.0);
            ((p >= min_confidence).then_some(best), p)
        })
        .collect()
}
