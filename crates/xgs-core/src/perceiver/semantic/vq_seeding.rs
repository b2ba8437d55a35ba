//! Where codewords start and restart: rows drawn by k-means++'s D² rule (Arthur and
//! Vassilvitskii 2007), each with probability proportional to its squared distance to the
//! nearest codeword kept or row already drawn. Drawing uniformly hands codewords out in
//! proportion to how often a feature occurs, so a class seen in a few percent of the pixels
//! (a thin column) may never get one, and no relevance query can then find it; D² draws go
//! to the features the codebook serves worst.

use rand::Rng;

/// At most this many candidate rows are weighed (a uniform subset past it): the cost per
/// draw is `candidates × dim`.
pub const MAX_CANDIDATES: usize = 512;

/// `count` row indices of `rows` (`dim` floats each), drawn one after another by the D² rule
/// against `kept` (codewords that stay, `dim` floats each; may be empty) and the rows drawn
/// before. The first draw without `kept` is uniform; once every candidate is at distance 0
/// (the codebook serves them all) the draws are `None`. Empty when `rows` is.
pub fn d2_picks(
    rows: &[f32],
    dim: usize,
    kept: &[f32],
    count: usize,
    rng: &mut impl Rng,
) -> Vec<Option<u32>> {
    let n = rows.len().checked_div(dim).unwrap_or(0);
    if n == 0 {
        return Vec::new();
    }
    let candidates: Vec<usize> = if n <= MAX_CANDIDATES {
        (0..n).collect()
    } else {
        (0..MAX_CANDIDATES)
            .map(|_| rng.random_range(0..n))
            .collect()
    };
    let row = |i: usize| &rows[i * dim..(i + 1) * dim];
    let mut nearest: Vec<f64> = candidates
        .iter()
        .map(|&i| {
            kept.chunks_exact(dim)
                .map(|c| squared_distance(row(i), c))
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let mut picks = Vec::with_capacity(count);
    for _ in 0..count {
        let total: f64 = nearest.iter().filter(|d| d.is_finite()).sum();
        let pick = if nearest.iter().any(|d| d.is_infinite()) {
            rng.random_range(0..candidates.len())
        } else if total <= 0.0 {
            picks.push(None);
            continue;
        } else {
            let mut u = rng.random::<f64>() * total;
            let mut chosen = candidates.len() - 1;
            for (k, d) in nearest.iter().enumerate() {
                if u < *d {
                    chosen = k;
                    break;
                }
                u -= d;
            }
            chosen
        };
        let drawn = row(candidates[pick]);
        for (k, &i) in candidates.iter().enumerate() {
            nearest[k] = nearest[k].min(squared_distance(row(i), drawn));
        }
        picks.push(Some(candidates[pick] as u32));
    }
    picks
}

fn squared_distance(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let d = f64::from(*x) - f64::from(*y);
            d * d
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    /// 2-D rows: 97 at (0, 0), 2 at (1, 0) and 1 at (0, 1): a rare cluster of one row.
    fn clustered() -> Vec<f32> {
        let mut rows = Vec::new();
        for i in 0..100 {
            rows.extend_from_slice(match i {
                40 | 70 => &[1.0, 0.0],
                55 => &[0.0, 1.0],
                _ => &[0.0, 0.0],
            });
        }
        rows
    }

    #[test]
    fn three_draws_find_three_clusters_however_rare() {
        let rows = clustered();
        for seed in 0..20 {
            let mut rng = StdRng::seed_from_u64(seed);
            let picks = d2_picks(&rows, 2, &[], 3, &mut rng);
            let mut seen: Vec<[u32; 2]> = picks
                .iter()
                .map(|p| p.expect("three clusters, three draws") as usize)
                .map(|p| [rows[p * 2] as u32, rows[p * 2 + 1] as u32])
                .collect();
            seen.sort();
            seen.dedup();
            // The first draw is uniform (almost surely the big cluster); each later one
            // has probability 0 of landing where a draw already is.
            assert_eq!(seen.len(), 3, "seed {seed}: {picks:?}");
        }
    }

    #[test]
    fn kept_codewords_steer_draws_to_what_they_miss() {
        let rows = clustered();
        let kept = [0.0, 0.0, 1.0, 0.0];
        let mut rng = StdRng::seed_from_u64(1);
        assert_eq!(d2_picks(&rows, 2, &kept, 1, &mut rng), vec![Some(55)]);
    }

    #[test]
    fn served_rows_and_empty_input_fall_back() {
        let rows = clustered();
        let mut rng = StdRng::seed_from_u64(2);
        // Everything at distance 0 from the kept codewords: no draw is worth it.
        let kept = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0];
        assert_eq!(d2_picks(&rows, 2, &kept, 3, &mut rng), vec![None; 3]);
        // Without kept codewords the first draw is uniform, then D² until all are served.
        let picks = d2_picks(&rows, 2, &[], 5, &mut rng);
        assert_eq!(picks.iter().filter(|p| p.is_some()).count(), 3, "{picks:?}");
        assert!(d2_picks(&[], 2, &kept, 3, &mut rng).is_empty());
        // Past MAX_CANDIDATES, draws still index the full rows.
        let many: Vec<f32> = (0..2 * 5000).map(|i| (i % 7) as f32).collect();
        let picks = d2_picks(&many, 2, &[], 8, &mut rng);
        assert!(picks.len() == 8 && picks.iter().flatten().all(|&p| p < 5000));
    }
}
