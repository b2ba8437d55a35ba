//! The range checks every section's `validate` uses: each error names the key and the range.

use crate::{Error, Result};

pub(super) fn non_negative(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(Error::Config(format!("{key} = {v} must be finite and ≥ 0")))
    }
}

pub(super) fn unit(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(Error::Config(format!("{key} = {v} must be in [0, 1]")))
    }
}

/// In (0, max].
pub(super) fn up_to(key: &str, v: f64, max: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 && v <= max {
        Ok(())
    } else {
        Err(Error::Config(format!("{key} = {v} must be in (0, {max}]")))
    }
}

pub(super) fn within(key: &str, v: usize, min: usize, max: usize) -> Result<()> {
    if (min..=max).contains(&v) {
        Ok(())
    } else {
        Err(Error::Config(format!(
            "{key} = {v} must be in {min}..={max}"
        )))
    }
}
