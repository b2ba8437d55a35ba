//! Reference of `entropy`: Shannon entropy (nats) of each row's softmax, in f64, and the
//! order the kernel's keys sort rows into (descending entropy, ties by ascending index).

/// `H = −Σ_k p_k ln p_k`, `p = softmax(z)`, per `L`-long row of `logits`.
pub fn entropy(logits: &[f32], codewords: usize) -> Vec<f64> {
    logits
        .chunks_exact(codewords)
        .map(|z| {
            let m = z
                .iter()
                .fold(f64::NEG_INFINITY, |a, &b| a.max(f64::from(b)));
            let e: Vec<f64> = z.iter().map(|&v| (f64::from(v) - m).exp()).collect();
            let s: f64 = e.iter().sum();
            e.iter()
                .map(|&v| v / s)
                .filter(|&p| p > 0.0)
                .map(|p| -p * p.ln())
                .sum()
        })
        .collect()
}

/// Row indices of the `m` largest entropies, largest first, ties by ascending index.
pub fn top_m(entropy: &[f64], m: usize) -> Vec<u32> {
    let mut idx: Vec<u32> = (0..entropy.len() as u32).collect();
    idx.sort_by(|&a, &b| {
        entropy[b as usize]
            .total_cmp(&entropy[a as usize])
            .then(a.cmp(&b))
    });
    idx.truncate(m);
    idx
}

/// [`top_m`] with supervision: rows below `min_supervision` rank after every other row, in
/// ascending index order (the kernel's `masked` keys).
pub fn top_m_supervised(
    entropy: &[f64],
    supervision: &[f32],
    min_supervision: f32,
    m: usize,
) -> Vec<u32> {
    let trained = |i: u32| supervision[i as usize] >= min_supervision;
    let mut idx: Vec<u32> = (0..entropy.len() as u32).collect();
    idx.sort_by(|&a, &b| {
        trained(b)
            .cmp(&trained(a))
            .then_with(|| match trained(a) {
                true => entropy[b as usize].total_cmp(&entropy[a as usize]),
                false => std::cmp::Ordering::Equal,
            })
            .then(a.cmp(&b))
    });
    idx.truncate(m);
    idx
}
