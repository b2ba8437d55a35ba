//! Reference of `isotropic`: MonoGS's isotropic scale regulariser for mapping, in f64.
//!
//! `L = w/(3N) · Σ_i Σ_j |s_ij − s̄_i|` with `s_ij = exp(log_scale_ij)`, `s̄_i` the mean of the
//! three axes and `N` the count. It keeps mapped Gaussians from growing into needles that only
//! look right from the keyframes' viewpoints. The kernel adds `dL/dlog_scale` into the
//! gradient the rasterizer's backward wrote; the subgradient of `|x|` at 0 is 0 (`sign`).
//!
//! The deviations are computed as `((s_j − s_k) + (s_j − s_l))/3` rather than `s_j − s̄`: equal
//! axes then give an exact 0 (so an isotropic Gaussian gets no gradient at all) whatever the
//! rounding of the division, on the GPU as here.

use super::losses::sign;

/// `s_j − s̄` of the three axes of `s`, exactly 0 where axes are equal.
pub fn deviations(s: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|j| ((s[j] - s[(j + 1) % 3]) + (s[j] - s[(j + 2) % 3])) / 3.0)
}

/// `(L, dL/dlog_scales)` of the regulariser over `log_scales` with `weight` (0 Gaussians: 0).
pub fn isotropic(log_scales: &[[f64; 3]], weight: f64) -> (f64, Vec<[f64; 3]>) {
    let n = log_scales.len();
    if n == 0 {
        return (0.0, Vec::new());
    }
    let k = weight / (3 * n) as f64;
    let mut value = 0.0;
    let grads = log_scales
        .iter()
        .map(|ls| {
            let s = ls.map(f64::exp);
            let d = deviations(s);
            value += d.iter().map(|x| x.abs()).sum::<f64>();
            // d(s_j − s̄)/ds_m = δ_jm − 1/3, so dL/ds_m = k·(sign d_m − Σ_j sign d_j / 3).
            let sg = d.map(sign);
            let mean_sign = (sg[0] + sg[1] + sg[2]) / 3.0;
            [0, 1, 2].map(|m| k * (sg[m] - mean_sign) * s[m])
        })
        .collect();
    (k * value, grads)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, rngs::StdRng};

    /// Random log-scales whose deviations are all at least 1e-3·s̄ from 0, so central
    /// differences with step 1e-6 never cross the kink of `|x|`.
    fn smooth_scales(rng: &mut StdRng, n: usize) -> Vec<[f64; 3]> {
        let mut out = Vec::new();
        while out.len() < n {
            let ls: [f64; 3] = std::array::from_fn(|_| rng.random_range(-5.0..1.0));
            let s = ls.map(f64::exp);
            let mean = (s[0] + s[1] + s[2]) / 3.0;
            if deviations(s).iter().all(|d| d.abs() > 1e-3 * mean) {
                out.push(ls);
            }
        }
        out
    }

    #[test]
    fn gradient_matches_central_differences() {
        let mut rng = StdRng::seed_from_u64(41);
        let x = smooth_scales(&mut rng, 7);
        let weight = 13.0;
        let (value, grad) = isotropic(&x, weight);
        assert!(value > 0.0);
        let h = 1e-6;
        for i in 0..x.len() {
            for j in 0..3 {
                let mut xp = x.clone();
                let mut xm = x.clone();
                xp[i][j] += h;
                xm[i][j] -= h;
                let fd = (isotropic(&xp, weight).0 - isotropic(&xm, weight).0) / (2.0 * h);
                let a = grad[i][j];
                assert!(
                    (a - fd).abs() <= 1e-6 * (1e-3 + fd.abs()),
                    "[{i}][{j}]: analytic {a:e} vs fd {fd:e}"
                );
            }
        }
    }

    /// The value against the formula written directly (mean, then absolute deviations).
    #[test]
    fn value_is_the_mean_absolute_deviation() {
        let mut rng = StdRng::seed_from_u64(42);
        let x = smooth_scales(&mut rng, 5);
        let weight = 0.7;
        let direct: f64 = x
            .iter()
            .map(|ls| {
                let s = ls.map(f64::exp);
                let mean = (s[0] + s[1] + s[2]) / 3.0;
                s.iter().map(|v| (v - mean).abs()).sum::<f64>()
            })
            .sum::<f64>()
            * weight
            / (3.0 * x.len() as f64);
        let (value, _) = isotropic(&x, weight);
        assert!(
            (value - direct).abs() <= 1e-12 * direct,
            "{value} vs {direct}"
        );
    }

    /// An isotropic Gaussian costs nothing and gets no gradient; two equal axes share theirs;
    /// the gradient scales with the weight, and `dL/ds` sums to 0 over the axes (adding the
    /// same amount to every axis moves the mean with them and leaves the deviations).
    #[test]
    fn kinks_and_symmetries() {
        let (v, g) = isotropic(&[[-2.3; 3], [0.4; 3]], 5.0);
        assert_eq!(v, 0.0);
        assert!(g.iter().flatten().all(|&x| x == 0.0));

        let (v, g) = isotropic(&[[-1.0, -1.0, 0.5]], 3.0);
        assert!(v > 0.0);
        assert_eq!(g[0][0], g[0][1]);
        // The large axis is pulled down, the two small ones up.
        assert!(g[0][2] > 0.0 && g[0][0] < 0.0);

        let mut rng = StdRng::seed_from_u64(43);
        let x = smooth_scales(&mut rng, 4);
        let (v1, g1) = isotropic(&x, 1.0);
        let (v2, g2) = isotropic(&x, 2.5);
        assert!((v2 - 2.5 * v1).abs() <= 1e-12 * v2);
        for (a, b) in g1.iter().flatten().zip(g2.iter().flatten()) {
            assert!((b - 2.5 * a).abs() <= 1e-12 * b.abs().max(1e-300));
        }
        // Σ_m dL/ds_m = 0: dL/dlog_m / s_m sums to zero per Gaussian.
        for (ls, g) in x.iter().zip(&g1) {
            let sum: f64 = (0..3).map(|m| g[m] / ls[m].exp()).sum();
            assert!(sum.abs() <= 1e-12, "{sum:e}");
        }
    }

    #[test]
    fn empty_is_zero() {
        assert_eq!(isotropic(&[], 1.0), (0.0, Vec::new()));
    }
}
