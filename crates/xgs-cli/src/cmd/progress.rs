//! Numbers as progress output shows them.

/// Frames per second with enough digits to be non-zero (0.00731, 0.412, 3.57, 41.2).
pub fn fmt_fps(fps: f64) -> String {
    if !fps.is_finite() || fps <= 0.0 {
        return "0".into();
    }
    if fps >= 10.0 {
        return format!("{fps:.1}");
    }
    // Three significant digits.
    let digits = (2 - fps.log10().floor() as i32).max(0) as usize;
    format!("{fps:.digits$}")
}

/// Seconds as `4.2s`, `3m07s` or `1h02m`.
pub fn fmt_duration(s: f64) -> String {
    if !s.is_finite() || s < 0.0 {
        return "?".into();
    }
    if s < 60.0 {
        return format!("{s:.1}s");
    }
    let m = (s / 60.0).floor() as u64;
    if m < 60 {
        return format!("{m}m{:02}s", (s - 60.0 * m as f64).floor() as u64);
    }
    format!("{}h{:02}m", m / 60, m % 60)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fps_keeps_three_significant_digits() {
        assert_eq!(fmt_fps(0.0073123), "0.00731");
        assert_eq!(fmt_fps(0.41234), "0.412");
        assert_eq!(fmt_fps(3.5678), "3.57");
        assert_eq!(fmt_fps(41.23), "41.2");
        assert_eq!(fmt_fps(0.0), "0");
    }

    #[test]
    fn durations() {
        assert_eq!(fmt_duration(4.24), "4.2s");
        assert_eq!(fmt_duration(187.0), "3m07s");
        assert_eq!(fmt_duration(3720.0), "1h02m");
    }
}
