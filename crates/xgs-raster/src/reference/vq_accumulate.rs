//! Reference of `shaders/vq_accumulate.wgsl`: per-codeword counts `c_l` and sums `s_l` of the
//! features assigned to it.

/// `(counts (L), sums (L×dim))` of `features` (`N×dim`) under `assignment` (one per feature).
pub fn vq_accumulate(
    features: &[f64],
    assignment: &[Option<usize>],
    dim: usize,
    codewords: usize,
) -> (Vec<f64>, Vec<f64>) {
    let mut counts = vec![0.0; codewords];
    let mut sums = vec![0.0; codewords * dim];
    for (x, a) in features.chunks_exact(dim.max(1)).zip(assignment) {
        if let Some(l) = *a
            && l < codewords
        {
            counts[l] += 1.0;
            for (s, v) in sums[l * dim..(l + 1) * dim].iter_mut().zip(x) {
                *s += v;
            }
        }
    }
    (counts, sums)
}
