//! Reference of `prefix_sum`: exclusive scan and total (wrapping, as u32 on the GPU).

/// Exclusive prefix sum of `values` and their total.
pub fn prefix_sum(values: &[u32]) -> (Vec<u32>, u32) {
    let mut acc = 0u32;
    let out = values
        .iter()
        .map(|&v| {
            let before = acc;
            acc = acc.wrapping_add(v);
            before
        })
        .collect();
    (out, acc)
}
