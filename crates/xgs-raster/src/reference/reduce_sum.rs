//! Reference of `reduce_sum`: the sum of the loss partials, in f64 (the GPU sums in f32 in a
//! fixed order, so it agrees to rounding and is bit-identical with itself).

/// The sum of the partials in f64.
pub fn reduce_sum(partials: &[f32]) -> f64 {
    partials.iter().map(|&v| f64::from(v)).sum()
}
