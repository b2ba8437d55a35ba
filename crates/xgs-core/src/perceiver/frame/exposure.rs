//! Exposure compensation (SLAM logic, CPU only), in one place: the affine brightness change
//! `observed ≈ a·render + b` (one `a` and one `b` shared by all channels) of a frame, its
//! least-squares fits, and its correction of an observed colour.
//!
//! The model is MonoGS's. Instead of optimising (a, b) inside the tracking loss it is fitted in
//! closed form against the converged render and applied to the *target* (`(observed − b) / a`),
//! so the GPU loss kernels stay exposure-free; the next frame starts from this frame's fit.
//! Auto-exposure makes a camera's frames brighter or darker as a whole; fitting `(a, b)` and
//! comparing `a·render + b` with the frame keeps such changes from being explained away by
//! moving the camera or recolouring the map. The gain is clamped to [`GAIN_RANGE`], a band real
//! exposure changes between neighbouring frames stay inside (a change larger than a stop is a
//! tracking failure, not lighting), so a bad fit (few or textureless pixels) cannot blow the
//! comparison up; `b` is then the best offset for the clamped gain, which makes `(a, b)` the
//! exact least-squares optimum under that constraint. Pixels with any non-finite value are
//! skipped.

/// Inputs whose sizes disagree.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{what}: {got} entries, expected {want}")]
pub struct SizeError {
    /// Which input.
    pub what: &'static str,
    /// Its length.
    pub got: usize,
    /// The length it must have.
    pub want: usize,
}

fn check(what: &'static str, got: usize, want: usize) -> Result<(), SizeError> {
    if got == want {
        Ok(())
    } else {
        Err(SizeError { what, got, want })
    }
}

/// Bounds of the fitted gain `a`.
pub const GAIN_RANGE: (f64, f64) = (0.5, 2.0);

/// Least-squares `(a, b)` with `target ≈ a·render + b` over every channel of the pixels where
/// `mask` is true (all pixels without one), `a` clamped to [`GAIN_RANGE`]. No usable pixel:
/// `(1, 0)`, the identity. A constant render (no gain information): `a = 1`, `b` the mean
/// difference. Mismatched lengths are an error.
pub fn fit_affine(
    render: &[[f32; 3]],
    target: &[[f32; 3]],
    mask: Option<&[bool]>,
) -> Result<(f32, f32), SizeError> {
    check("exposure target", target.len(), render.len())?;
    if let Some(m) = mask {
        check("exposure mask", m.len(), render.len())?;
    }
    let used = || {
        render
            .iter()
            .zip(target)
            .enumerate()
            .filter(move |(i, (r, t))| {
                mask.is_none_or(|m| m.get(*i).copied().unwrap_or(false))
                    && r.iter().chain(t.iter()).all(|v| v.is_finite())
            })
            .flat_map(|(_, (r, t))| (0..3).map(move |c| (f64::from(r[c]), f64::from(t[c]))))
    };
    let (mut n, mut sum_r, mut sum_t) = (0usize, 0.0, 0.0);
    for (r, t) in used() {
        n += 1;
        sum_r += r;
        sum_t += t;
    }
    if n == 0 {
        return Ok((1.0, 0.0));
    }
    let (mean_r, mean_t) = (sum_r / n as f64, sum_t / n as f64);
    // Centred sums: the raw normal equations lose the gain to cancellation when the render is
    // bright and nearly uniform.
    let (mut var_r, mut cov) = (0.0, 0.0);
    for (r, t) in used() {
        var_r += (r - mean_r) * (r - mean_r);
        cov += (r - mean_r) * (t - mean_t);
    }
    let a = gain(n as f64, var_r, cov).map_or(1.0, clamp_gain);
    Ok((a as f32, (mean_t - a * mean_r) as f32))
}

/// The least-squares gain `cov / var_r` of `n` pairs with centred sums `var_r = Σ(r − r̄)²` and
/// `cov = Σ(r − r̄)(t − t̄)`, unclamped; `None` when the render carries no gain information
/// (constant, to within 1e-12 per pair).
fn gain(n: f64, var_r: f64, cov: f64) -> Option<f64> {
    (var_r > 1e-12 * n).then(|| cov / var_r)
}

fn clamp_gain(a: f64) -> f64 {
    a.clamp(GAIN_RANGE.0, GAIN_RANGE.1)
}

/// Affine exposure `observed ≈ a · rendered + b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exposure {
    /// Gain.
    pub a: f32,
    /// Offset.
    pub b: f32,
}

impl Default for Exposure {
    fn default() -> Self {
        Exposure { a: 1.0, b: 0.0 }
    }
}

impl Exposure {
    /// The observed colour mapped into the map's radiometry.
    pub fn correct(&self, c: [f32; 3]) -> [f32; 3] {
        c.map(|v| (v - self.b) / self.a)
    }

    /// A rendered colour as the camera would see it, clamped to [0, 1] (evaluation).
    pub fn apply(&self, c: [f32; 3]) -> [f32; 3] {
        c.map(|v| (self.a * v + self.b).clamp(0.0, 1.0))
    }

    /// [`Exposure::fit`] over the pixels a render covers (alpha above `alpha_threshold`) and
    /// the image observes (`seen`; `None`: all), needing a tenth of the image.
    pub fn fit_opaque(
        rendered: &[[f32; 3]],
        alpha: &[f32],
        observed: &[[f32; 3]],
        alpha_threshold: f32,
        seen: Option<&[bool]>,
    ) -> Exposure {
        let mask: Vec<bool> = alpha
            .iter()
            .enumerate()
            .map(|(i, &a)| a > alpha_threshold && seen.is_none_or(|m| m[i]))
            .collect();
        Exposure::fit(rendered, observed, &mask, observed.len() / 10)
    }

    /// [`fit_affine`] over the pixels in `mask`; the identity when fewer than `min_pixels`
    /// qualify.
    pub fn fit(
        rendered: &[[f32; 3]],
        observed: &[[f32; 3]],
        mask: &[bool],
        min_pixels: usize,
    ) -> Exposure {
        if mask.iter().filter(|&&m| m).count() < min_pixels.max(1) {
            return Exposure::default();
        }
        match fit_affine(rendered, observed, Some(mask)) {
            Ok((a, b)) => Exposure { a, b },
            Err(_) => Exposure::default(),
        }
    }

    /// The exposure from the tracker's raw sums `[Σr, Σo, Σr², Σro, n]` over its photometric
    /// pairs, which compared the frame *corrected by `self`* `(observed − b₀)/a₀` with the
    /// render: that fit `(a′, b′)` composes with `self` (`a = a₀a′`, clamped; `b = a₀b′ + b₀`).
    /// Fewer than `min_pairs` pairs, or a render without gain information, keep `self`.
    pub fn refit_from_sums(self, sums: &[f64; 5], min_pairs: f64) -> Exposure {
        let [sr, so, srr, sro, n] = *sums;
        if n < min_pairs.max(1.0) {
            return self;
        }
        let (mean_r, mean_o) = (sr / n, so / n);
        let Some(a1) = gain(n, srr - sr * mean_r, sro - sr * mean_o) else {
            return self;
        };
        let b1 = mean_o - a1 * mean_r;
        let (a0, b0) = (f64::from(self.a), f64::from(self.b));
        let (a, b) = (clamp_gain(a0 * a1), a0 * b1 + b0);
        if !(a.is_finite() && b.is_finite()) {
            return self;
        }
        Exposure {
            a: a as f32,
            b: b as f32,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, rngs::StdRng};

    fn image(rng: &mut StdRng, n: usize) -> Vec<[f32; 3]> {
        (0..n)
            .map(|_| std::array::from_fn(|_| rng.random_range(0.0..1.0)))
            .collect()
    }

    fn apply(img: &[[f32; 3]], a: f32, b: f32) -> Vec<[f32; 3]> {
        img.iter().map(|p| p.map(|v| a * v + b)).collect()
    }

    /// Sum of squared residuals of `(a, b)` over the masked pixels, in f64.
    fn sse(r: &[[f32; 3]], t: &[[f32; 3]], mask: Option<&[bool]>, a: f64, b: f64) -> f64 {
        (0..r.len())
            .filter(|&i| mask.is_none_or(|m| m[i]))
            .flat_map(|i| (0..3).map(move |c| (r[i][c], t[i][c])))
            .map(|(r, t)| (f64::from(t) - a * f64::from(r) - b).powi(2))
            .sum()
    }

    #[test]
    fn recovers_an_exact_affine_change() {
        let mut rng = StdRng::seed_from_u64(51);
        let r = image(&mut rng, 500);
        for (a, b) in [(1.3f32, 0.05f32), (0.7, -0.1), (1.0, 0.0), (1.95, 0.2)] {
            let (fa, fb) = fit_affine(&r, &apply(&r, a, b), None).unwrap();
            assert!(
                (fa - a).abs() < 1e-5 && (fb - b).abs() < 1e-5,
                "({a}, {b}) fitted as ({fa}, {fb})"
            );
        }
    }

    /// With noise the fit is the least-squares optimum: moving `a` or `b` either way (with
    /// `b` re-fitted or not) only raises the squared error.
    #[test]
    fn noisy_fit_is_the_least_squares_optimum() {
        let mut rng = StdRng::seed_from_u64(52);
        let r = image(&mut rng, 2000);
        let t: Vec<[f32; 3]> = r
            .iter()
            .map(|p| p.map(|v| 1.2 * v - 0.03 + rng.random_range(-0.05..0.05)))
            .collect();
        let (a, b) = fit_affine(&r, &t, None).unwrap();
        assert!(
            (a - 1.2).abs() < 0.01 && (b + 0.03).abs() < 0.01,
            "({a}, {b})"
        );
        let (a, b) = (f64::from(a), f64::from(b));
        let best = sse(&r, &t, None, a, b);
        for (da, db) in [
            (1e-3, 0.0),
            (-1e-3, 0.0),
            (0.0, 1e-3),
            (0.0, -1e-3),
            (1e-3, -5e-4),
        ] {
            assert!(
                sse(&r, &t, None, a + da, b + db) > best,
                "({da}, {db}) is better"
            );
        }
    }

    /// Masked-out pixels, however wrong, do not count; nor do non-finite ones.
    #[test]
    fn mask_and_non_finite_pixels_are_ignored() {
        let mut rng = StdRng::seed_from_u64(53);
        let r = image(&mut rng, 400);
        let mut t = apply(&r, 0.8, 0.1);
        let mask: Vec<bool> = (0..r.len()).map(|i| i % 3 != 0).collect();
        for (i, p) in t.iter_mut().enumerate() {
            if i % 3 == 0 {
                *p = [5.0, -3.0, 9.0];
            }
        }
        let (a, b) = fit_affine(&r, &t, Some(&mask)).unwrap();
        assert!(
            (a - 0.8).abs() < 1e-5 && (b - 0.1).abs() < 1e-5,
            "({a}, {b})"
        );
        let unmasked = fit_affine(&r, &t, None).unwrap();
        assert!(
            (unmasked.0 - 0.8).abs() > 0.05,
            "the outliers should matter unmasked"
        );

        let mut t = apply(&r, 0.8, 0.1);
        t[7][1] = f32::NAN;
        t[8][0] = f32::INFINITY;
        let mut r2 = r.clone();
        r2[9][2] = f32::NAN;
        let (a, b) = fit_affine(&r2, &t, None).unwrap();
        assert!(
            (a - 0.8).abs() < 1e-5 && (b - 0.1).abs() < 1e-5,
            "({a}, {b})"
        );
    }

    /// Gains outside [0.5, 2] are clamped, and `b` is then the best offset for the clamped
    /// gain (no other `b` does better).
    #[test]
    fn gain_is_clamped_with_the_best_offset() {
        let mut rng = StdRng::seed_from_u64(54);
        let r = image(&mut rng, 300);
        for (gain, want) in [(3.0f32, 2.0f32), (0.2, 0.5)] {
            let t = apply(&r, gain, 0.02);
            let (a, b) = fit_affine(&r, &t, None).unwrap();
            assert_eq!(a, want);
            let best = sse(&r, &t, None, f64::from(a), f64::from(b));
            for db in [1e-3, -1e-3] {
                assert!(sse(&r, &t, None, f64::from(a), f64::from(b) + db) > best);
            }
        }
    }

    #[test]
    fn degenerate_inputs() {
        let mut rng = StdRng::seed_from_u64(55);
        let r = image(&mut rng, 10);
        let t = apply(&r, 1.5, 0.1);
        assert_eq!(fit_affine(&r, &t, Some(&[false; 10])).unwrap(), (1.0, 0.0));
        assert_eq!(fit_affine(&[], &[], None).unwrap(), (1.0, 0.0));
        assert_eq!(fit_affine(&[], &[], Some(&[])).unwrap(), (1.0, 0.0));
        let all_nan = vec![[f32::NAN; 3]; 10];
        assert_eq!(fit_affine(&all_nan, &t, None).unwrap(), (1.0, 0.0));
        // A constant render carries no gain: a = 1, b = mean difference.
        let flat = vec![[0.4f32; 3]; 10];
        let t: Vec<[f32; 3]> = (0..10).map(|i| [0.5 + 0.01 * i as f32; 3]).collect();
        let mean_t: f64 = t.iter().map(|p| f64::from(p[0])).sum::<f64>() / 10.0;
        let (a, b) = fit_affine(&flat, &t, None).unwrap();
        assert_eq!(a, 1.0);
        assert!((f64::from(b) - (mean_t - 0.4)).abs() < 1e-6, "{b}");
    }

    /// The raw sums `[Σr, Σo, Σr², Σro, n]` of `render` against `target` corrected by `e`.
    fn sums(render: &[[f32; 3]], target: &[[f32; 3]], e: Exposure) -> [f64; 5] {
        let mut s = [0.0; 5];
        for (r, t) in render.iter().zip(target) {
            let o = e.correct(*t);
            for c in 0..3 {
                let (r, o) = (f64::from(r[c]), f64::from(o[c]));
                s = [s[0] + r, s[1] + o, s[2] + r * r, s[3] + r * o, s[4] + 1.0];
            }
        }
        s
    }

    /// Refitting from the sums of a corrected frame composes with the exposure it was
    /// corrected by: the result is the direct fit of the uncorrected frame; too few pairs or
    /// a flat render keep the exposure.
    #[test]
    fn refit_from_sums_composes_with_the_previous_exposure() {
        let mut rng = StdRng::seed_from_u64(56);
        let r = image(&mut rng, 300);
        let t = apply(&r, 1.4, -0.05);
        let previous = Exposure { a: 1.1, b: 0.02 };
        let e = previous.refit_from_sums(&sums(&r, &t, previous), 10.0);
        let (a, b) = fit_affine(&r, &t, None).unwrap();
        assert!(
            (e.a - a).abs() < 1e-4 && (e.b - b).abs() < 1e-4,
            "{e:?} vs ({a}, {b})"
        );
        assert_eq!(
            previous.refit_from_sums(&sums(&r, &t, previous), 1e6),
            previous
        );
        let flat = vec![[0.3f32; 3]; 50];
        assert_eq!(
            previous.refit_from_sums(&sums(&flat, &t[..50], previous), 1.0),
            previous
        );
        // The gain composes and then clamps, as `fit_affine` clamps.
        let e = previous.refit_from_sums(&sums(&r, &apply(&r, 3.0, 0.0), previous), 1.0);
        assert_eq!(e.a, 2.0);
    }

    #[test]
    fn mismatched_lengths_are_errors() {
        let r = vec![[0.5f32; 3]; 4];
        let e = fit_affine(&r, &r[..3], None).unwrap_err();
        assert_eq!(
            e,
            SizeError {
                what: "exposure target",
                got: 3,
                want: 4
            }
        );
        let e = fit_affine(&r, &r, Some(&[true; 5])).unwrap_err();
        assert_eq!(
            e,
            SizeError {
                what: "exposure mask",
                got: 5,
                want: 4
            }
        );
    }
}
