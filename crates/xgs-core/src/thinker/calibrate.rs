//! A threshold per query. The relevance `r = σ(τ·m)` is a squashed margin
//! `m = minₙ (f̃·t⁺ − f̃·t⁻ₙ)`, and a fixed δ = 0.5 only asks that the prompt beat every
//! negative (m > 0). With the canonical negatives alone that also selects the prompt's
//! look-alikes ("ball" on a globe: positive margin, far below the ball's own) and, where the
//! negatives say nothing about a feature (random or unrelated embeddings), half of everything.
//! How large a margin means "this is the prompt" depends on the encoder, so no fixed δ fits.
//!
//! The map says which concepts the scene holds: its codewords are the semantic cluster
//! centres. Per prompt, the best codeword b (largest margin among the live ones: the largest
//! weight of at least one Gaussian) is what the prompt names; codewords within
//! [`SAME_CONCEPT_COS`] of b are the same concept; the best margin among the rest is the
//! rival's, the scene's nearest other concept as the prompt sees it (0, indifference, when
//! every codeword is b's concept). A feature that blends b and its rival half and half has,
//! to first order, the midpoint margin, so the calibrated threshold is
//! `δ(p) = max(δ₀, σ(τ · (m_b + m_rival) / 2))` with the floor δ₀ = 0.5. When the negatives
//! already hold the rival (the scene's other class names), m_rival < 0 and δ(p) stays near
//! the floor; with only generic negatives it rises between the prompt and its look-alike.
//! One number per prompt, read off the L codewords: every relevance (Gaussians, pixels) is
//! compared with it unchanged.

use super::prompt::Prompt;

/// Codewords at least this cosine from the best codeword are the prompt's concept, not its
/// rival (distinct classes' codewords sit below 0.7 in the measured maps, one class's near 1).
pub const SAME_CONCEPT_COS: f64 = 0.9;

/// `minₙ (f̃·t⁺ − f̃·t⁻ₙ)` of the direction `f` (normalised here; 0 for a zero vector).
pub fn margin(f: &[f32], prompt: &Prompt) -> f64 {
    unit(f).map_or(0.0, |u| unit_margin(&u, prompt))
}

/// `f / ‖f‖` in f64, or `None` for a zero vector (no direction).
fn unit(f: &[f32]) -> Option<Vec<f64>> {
    let n = f.iter().map(|&x| f64::from(x).powi(2)).sum::<f64>().sqrt();
    (n > 1e-12).then(|| f.iter().map(|&x| f64::from(x) / n).collect())
}

/// [`margin`] of a unit vector.
fn unit_margin(u: &[f64], prompt: &Prompt) -> f64 {
    let dot = |t: &[f32]| -> f64 { u.iter().zip(t).map(|(&a, &b)| a * f64::from(b)).sum() };
    let pos = dot(&prompt.positive);
    prompt
        .negatives
        .chunks_exact(prompt.dim)
        .map(|t| pos - dot(t))
        .fold(f64::INFINITY, f64::min)
}

/// Which of the `L` codewords is the largest weight (logit) of at least one Gaussian
/// (`logits` is `N × L`, row-major; ties go to the lower index).
pub fn live_codewords(logits: &[f32], l: usize) -> Vec<bool> {
    let mut live = vec![false; l];
    if l == 0 {
        return live;
    }
    for row in logits.chunks_exact(l) {
        let (mut best, mut low) = (0, row[0]);
        for (k, &z) in row.iter().enumerate() {
            if z > row[best] {
                best = k;
            }
            low = low.min(z);
        }
        // A row with no preference (an untrained Gaussian's equal logits) names no codeword.
        if row[best] > low {
            live[best] = true;
        }
    }
    live
}

/// The calibrated threshold of `prompt` (module docs) over the `L×D` `codebook`, counting only
/// the `live` codewords (all of them when none is live), at temperature `tau`, never below
/// `floor`.
pub fn calibrated_threshold(
    codebook: &[f32],
    dim: usize,
    live: &[bool],
    prompt: &Prompt,
    tau: f32,
    floor: f32,
) -> f32 {
    let any_live = live.iter().any(|&b| b);
    // (unit direction, margin) of each counted codeword; a zero codeword has no direction.
    let rows: Vec<(Vec<f64>, f64)> = codebook
        .chunks_exact(dim)
        .zip(live)
        .filter(|&(_, &l)| l || !any_live)
        .filter_map(|(c, _)| unit(c))
        .map(|u| {
            let m = unit_margin(&u, prompt);
            (u, m)
        })
        .collect();
    let Some((best, m_best)) = rows.iter().max_by(|a, b| a.1.total_cmp(&b.1)) else {
        return floor;
    };
    let cos = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let rival = rows
        .iter()
        .filter(|(u, _)| cos(u, best) < SAME_CONCEPT_COS)
        .map(|r| r.1)
        .fold(f64::NEG_INFINITY, f64::max);
    let m_rival = if rival.is_finite() { rival } else { 0.0 };
    let m = 0.5 * (m_best + m_rival);
    let t = 1.0 / (1.0 + (-f64::from(tau) * m).exp());
    (t as f32).max(floor)
}

/// How a query's relevance is thresholded into a mask.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Threshold {
    /// The calibrated δ(p) of each prompt (module docs), never below [`FLOOR`].
    #[default]
    Calibrated,
    /// One δ for every prompt.
    Fixed(f32),
}

/// The calibrated threshold's floor: the prompt beats every negative (m > 0).
pub const FLOOR: f32 = 0.5;

impl std::str::FromStr for Threshold {
    type Err = String;

    /// `calibrated`, or a number in [0, 1).
    fn from_str(s: &str) -> Result<Threshold, String> {
        let s = s.trim();
        if s.eq_ignore_ascii_case("calibrated") {
            return Ok(Threshold::Calibrated);
        }
        let v: f32 = s
            .parse()
            .map_err(|_| format!("'{s}' is neither \"calibrated\" nor a number"))?;
        if !(v.is_finite() && (0.0..1.0).contains(&v)) {
            return Err(format!("{v} is not in [0, 1)"));
        }
        Ok(Threshold::Fixed(v))
    }
}

impl std::fmt::Display for Threshold {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Threshold::Calibrated => f.write_str("calibrated"),
            Threshold::Fixed(v) => write!(f, "{v}"),
        }
    }
}

impl serde::Serialize for Threshold {
    /// `"calibrated"` or the number.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Threshold::Calibrated => s.serialize_str("calibrated"),
            Threshold::Fixed(v) => s.serialize_f32(*v),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(d: usize, i: usize) -> Vec<f32> {
        (0..d).map(|k| f32::from(u8::from(k == i))).collect()
    }

    /// Prompt along axis 0, negatives along axes 2 and 3 (orthogonal to it).
    fn prompt() -> Prompt {
        Prompt::new(&axis(4, 0), &[axis(4, 2), axis(4, 3)].concat()).unwrap()
    }

    #[test]
    fn margin_is_the_smallest_lead_over_a_negative() {
        let p = prompt();
        // f = (3, 0, 4, 0)/5: f·t⁺ = 0.6, f·t⁻ = 0.8 and 0.
        assert!((margin(&[3.0, 0.0, 4.0, 0.0], &p) + 0.2).abs() < 1e-12);
        // Scale does not matter; a zero vector has no preference.
        assert!((margin(&[2.0, 0.0, 0.0, 0.0], &p) - 1.0).abs() < 1e-12);
        assert_eq!(margin(&[0.0; 4], &p), 0.0);
    }

    #[test]
    fn live_codewords_are_some_rows_largest_logit() {
        let logits = [
            0.0, 2.0, 1.0, /* */ 5.0, 5.0, 1.0, /* */ 0.0, 3.0, -1.0,
        ];
        assert_eq!(live_codewords(&logits, 3), vec![true, true, false]);
        // An untrained Gaussian (equal logits) names no codeword.
        assert_eq!(live_codewords(&[0.0; 6], 3), vec![false; 3]);
        assert_eq!(live_codewords(&[], 3), vec![false; 3]);
    }

    #[test]
    fn threshold_is_the_midpoint_between_the_prompt_and_its_rival() {
        let p = prompt();
        let sig = |x: f64| (1.0 / (1.0 + (-x).exp())) as f32;
        // c0 is the prompt (margin 1), c1 a look-alike (cos 0.6 with it: margin 0.6), c2 a
        // negative (margin −1), c3 a near-copy of c0 (cos 0.99: the same concept, margin 0.99),
        // c4 a zero codeword (no direction: ignored).
        let c3 = [0.99, (1.0f32 - 0.99 * 0.99).sqrt(), 0.0, 0.0];
        let codebook = [
            axis(4, 0),
            vec![0.6, 0.8, 0.0, 0.0],
            axis(4, 2),
            c3.to_vec(),
            vec![0.0; 4],
        ]
        .concat();
        let at = |live: [bool; 5]| calibrated_threshold(&codebook, 4, &live, &p, 10.0, FLOOR);
        // The rival is the look-alike, not the near-copy: (1 + 0.6) / 2.
        let t = at([true; 5]);
        assert!((t - sig(8.0)).abs() < 1e-6, "{t}");
        // Without the look-alike the rival is the negative: the midpoint is 0, the floor holds.
        assert_eq!(at([true, false, true, true, true]), FLOOR);
        // Nothing outside the prompt's concept: the rival is indifference (margin 0).
        let t = at([true, false, false, true, false]);
        assert!((t - sig(5.0)).abs() < 1e-6, "{t}");
        // Nothing beats the negatives: the floor.
        assert_eq!(at([false, false, true, false, false]), FLOOR);
        // No live codeword (an untrained map): every codeword counts.
        let t = at([false; 5]);
        assert!((t - sig(8.0)).abs() < 1e-6, "{t}");
    }

    #[test]
    fn threshold_parses_calibrated_or_a_number() {
        assert_eq!("calibrated".parse::<Threshold>(), Ok(Threshold::Calibrated));
        assert_eq!(" 0.25 ".parse::<Threshold>(), Ok(Threshold::Fixed(0.25)));
        for bad in ["1", "-0.1", "NaN", "auto", ""] {
            assert!(bad.parse::<Threshold>().is_err(), "{bad}");
        }
        assert_eq!(Threshold::Fixed(0.5).to_string(), "0.5");
        assert_eq!(
            serde_json::to_string(&Threshold::Calibrated).unwrap(),
            "\"calibrated\""
        );
    }
}
