//! Reference of `shaders/semantic_softmax.wgsl`: per-Gaussian softmax over L logits, and its
//! backward. Rows are `l` values each (no padding here).

/// `softmax(z_i)` for each row of `logits` (`N×l`).
pub fn semantic_softmax(logits: &[f64], l: usize) -> Vec<f64> {
    let mut out = vec![0.0; logits.len()];
    for (z, w) in logits
        .chunks_exact(l.max(1))
        .zip(out.chunks_exact_mut(l.max(1)))
    {
        let m = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let s: f64 = z.iter().map(|v| (v - m).exp()).sum();
        for (wi, zi) in w.iter_mut().zip(z) {
            *wi = (zi - m).exp() / s;
        }
    }
    out
}

/// `dL/dz = w ⊙ (dL/dw − ⟨dL/dw, w⟩)` per row.
pub fn semantic_softmax_backward(weights: &[f64], v_weights: &[f64], l: usize) -> Vec<f64> {
    let mut out = vec![0.0; weights.len()];
    for ((w, v), o) in weights
        .chunks_exact(l.max(1))
        .zip(v_weights.chunks_exact(l.max(1)))
        .zip(out.chunks_exact_mut(l.max(1)))
    {
        let dot: f64 = w.iter().zip(v).map(|(a, b)| a * b).sum();
        for i in 0..w.len() {
            o[i] = w[i] * (v[i] - dot);
        }
    }
    out
}
