//! `[semantic]` of the SLAM configuration. It is plain settings, so it sits with the rest of
//! the configuration on the CPU side; `perceiver::semantic::phase` runs it on the GPU.

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// `[semantic]` of the config. The iteration count is `mapping.semantic_iterations`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SemanticConfig {
    /// Distil semantics when the sequence has semantic inputs (`--no-semantics`: false).
    pub enabled: bool,
    /// Codewords L (paper: 64).
    pub codewords: u32,
    /// EMA decay λ (paper: 0.96).
    pub decay: f64,
    /// Confidence temperature τ (paper: 0.7).
    pub temperature: f64,
    /// γ·L: features whose top confidence is below γ = `min_confidence_factor / codewords`
    /// (1.5/L: half again the uniform confidence 1/L) do not update the codebook.
    pub min_confidence_factor: f64,
    /// δ: codewords whose EMA count falls below it restart from the reservoir.
    pub dead_threshold: f64,
    /// Recent features kept for restarts (rows).
    pub reservoir: usize,
    /// At most this many features of a keyframe update the codebook (80×60 cells).
    pub vq_features: usize,
    /// Grid stride s of the supervision.
    pub stride: u32,
    /// λ_sem of the cosine term.
    pub cos_weight: f64,
    /// λ_sem of the L1 term.
    pub l1_weight: f64,
    /// Adam learning rate of the logits.
    pub lr: f64,
    /// Worker threads building grid targets ahead of the optimiser.
    pub workers: usize,
}

impl Default for SemanticConfig {
    fn default() -> Self {
        SemanticConfig {
            enabled: true,
            codewords: 64,
            decay: 0.96,
            temperature: 0.7,
            min_confidence_factor: 1.5,
            dead_threshold: 0.5,
            reservoir: 4096,
            vq_features: 4800,
            stride: 4,
            cos_weight: 1.0,
            l1_weight: 1.0,
            lr: 0.05,
            workers: 2,
        }
    }
}

impl SemanticConfig {
    /// γ of the VQ confidence mask: `min_confidence_factor / codewords` (1.5/L by default).
    pub fn min_confidence(&self) -> f64 {
        self.min_confidence_factor / f64::from(self.codewords.max(1))
    }

    /// Errors ([`Error::Config`]) on a value out of its range.
    pub fn validate(&self) -> Result<()> {
        let bad = |k: &str, v: String, want: &str| {
            Err(Error::Config(format!("semantic.{k} = {v} must be {want}")))
        };
        let max = xgs_raster::semantic::MAX_CODEWORDS;
        if !(1..=max).contains(&(self.codewords as usize)) {
            return bad(
                "codewords",
                self.codewords.to_string(),
                &format!("in 1..={max} (the semantic and Thinker kernels' bound)"),
            );
        }
        if !(self.decay.is_finite() && (0.0..1.0).contains(&self.decay)) {
            return bad("decay", self.decay.to_string(), "in [0, 1)");
        }
        if !(self.temperature.is_finite() && self.temperature > 0.0) {
            return bad("temperature", self.temperature.to_string(), "positive");
        }
        let f = self.min_confidence_factor;
        if !(f.is_finite() && (0.0..=f64::from(self.codewords)).contains(&f)) {
            return bad(
                "min_confidence_factor",
                f.to_string(),
                "in [0, semantic.codewords] (γ = factor / L must be a probability)",
            );
        }
        if !(self.dead_threshold.is_finite() && self.dead_threshold >= 0.0) {
            return bad("dead_threshold", self.dead_threshold.to_string(), "≥ 0");
        }
        if self.reservoir == 0 || self.vq_features == 0 || self.workers == 0 {
            return Err(Error::Config(
                "semantic.reservoir, semantic.vq_features and semantic.workers must be ≥ 1".into(),
            ));
        }
        if !(1..=16).contains(&self.stride) {
            return bad("stride", self.stride.to_string(), "in 1..=16");
        }
        for (k, v) in [
            ("cos_weight", self.cos_weight),
            ("l1_weight", self.l1_weight),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(k, v.to_string(), "finite and ≥ 0");
            }
        }
        if self.cos_weight + self.l1_weight <= 0.0 {
            return Err(Error::Config(
                "semantic.cos_weight + semantic.l1_weight must be > 0".into(),
            ));
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad("lr", self.lr.to_string(), "positive");
        }
        Ok(())
    }
}
