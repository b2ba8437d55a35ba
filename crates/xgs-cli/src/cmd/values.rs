//! Flag-value parsers: a value out of its range is a usage error (clap's style, exit 2),
//! reported before any work, like a flag that does not exist.

use std::fmt::Display;
use std::str::FromStr;

/// An integer of at least 1 (`--stride`, `--max-frames`, `--reps`, …).
pub fn at_least_1<T>(s: &str) -> Result<T, String>
where
    T: FromStr + PartialOrd + From<u8>,
    T::Err: Display,
{
    let v: T = s.trim().parse().map_err(|e| format!("{e}"))?;
    if v < T::from(1u8) {
        return Err("must be at least 1".into());
    }
    Ok(v)
}

/// A positive finite number (`--prior-scale`, `--scale`).
pub fn positive(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|e| format!("{e}"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err("must be positive and finite".into());
    }
    Ok(v)
}

/// A finite number ≥ 0 (`--prior-noise`, `--max-diff`, noise levels).
pub fn non_negative(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|e| format!("{e}"))?;
    if !(v.is_finite() && v >= 0.0) {
        return Err("must be finite and ≥ 0".into());
    }
    Ok(v)
}

/// `--downscale`: an integer factor in the config's `downscale` range (checked by the
/// config itself, so the two cannot drift).
pub fn downscale(s: &str) -> Result<u32, String> {
    let v: u32 = at_least_1(s)?;
    let cfg = xgs_core::perceiver::config::SlamConfig {
        downscale: v,
        ..xgs_core::SlamConfig::default()
    };
    cfg.validate().map_err(|e| e.to_string())?;
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges() {
        assert_eq!(at_least_1::<usize>("3"), Ok(3));
        assert!(at_least_1::<usize>("0").is_err());
        assert!(at_least_1::<u32>("-1").is_err());
        assert!(positive("0").is_err() && positive("inf").is_err() && positive("NaN").is_err());
        assert_eq!(non_negative("0"), Ok(0.0));
        assert!(non_negative("-0.1").is_err());
        assert!(downscale("17").is_err() && downscale("16").is_ok());
    }
}
