//! Densification that follows the gradient (3DGS's `densify_and_clone` / `densify_and_split`,
//! as MonoGS runs them during mapping), on the host copy of the map a keyframe edits anyway.
//!
//! The optimiser accumulates, per Gaussian, the norm of its screen-space mean gradient in NDC
//! units over the mapping steps since the last keyframe, and how many steps saw it
//! (`kernels::densify_stats`). Where the mean is at least `densify_grad_threshold` the map is
//! under-fitted: a small Gaussian (largest scale ≤ `densify_scale_fraction` × the scene
//! extent) is cloned, a large one is split into two children drawn from its own distribution
//! with scales ÷ 1.6 (the parent is removed). The map never grows past `max_gaussians`: when
//! the candidates would take it there, the ones with the largest gradient go first.

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use xgs_raster::Gaussians;

use crate::{Error, Result};

/// 3DGS's split children shrink by this factor (0.8 × 2).
pub const SPLIT_SHRINK: f32 = 1.6;

/// What [`densify_plan`] decided.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DensifyPlan {
    /// Gaussians to copy as they are.
    pub clone: Vec<usize>,
    /// Gaussians to replace by two children.
    pub split: Vec<usize>,
}

impl DensifyPlan {
    /// Gaussians the plan adds net (a split adds two and removes its parent).
    pub fn growth(&self) -> usize {
        self.clone.len() + self.split.len()
    }
}

/// The knobs of one densification pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DensifyParams {
    /// Mean NDC gradient norm at or above which a Gaussian is densified (3DGS: 0.0002).
    pub grad_threshold: f32,
    /// Clone when the largest scale is at most this (metres), else split.
    pub split_scale: f32,
    /// The map's size limit after densification.
    pub max_gaussians: usize,
}

/// Which Gaussians to clone and which to split, from the `(Σ‖g‖, views)` statistics and the
/// log-scales; `removed[i]` excludes Gaussian `i` (pruned this keyframe), and the map is
/// `current` Gaussians once the pruned ones are gone. Errors when the lengths disagree.
pub fn densify_plan(
    stats: &[[f32; 2]],
    log_scales: &[[f32; 3]],
    removed: &[bool],
    current: usize,
    p: &DensifyParams,
) -> Result<DensifyPlan> {
    if stats.len() != log_scales.len() || removed.len() != log_scales.len() {
        return Err(Error::Invariant(format!(
            "densify: {} statistics, {} Gaussians, {} removal flags",
            stats.len(),
            log_scales.len(),
            removed.len()
        )));
    }
    let mut candidates: Vec<(f32, usize)> = stats
        .iter()
        .enumerate()
        .filter(|&(i, s)| !removed[i] && s[1] > 0.0)
        .map(|(i, s)| (s[0] / s[1], i))
        .filter(|&(g, _)| g.is_finite() && g >= p.grad_threshold)
        .collect();
    let room = p.max_gaussians.saturating_sub(current);
    if candidates.len() > room {
        // Largest gradient first; ties by index, so the plan is deterministic.
        candidates.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        candidates.truncate(room);
    }
    let split_log = p.split_scale.ln();
    let mut plan = DensifyPlan::default();
    for (_, i) in candidates {
        let s = log_scales[i];
        if s[0].max(s[1]).max(s[2]) > split_log {
            plan.split.push(i);
        } else {
            plan.clone.push(i);
        }
    }
    plan.clone.sort_unstable();
    plan.split.sort_unstable();
    Ok(plan)
}

/// The new Gaussians of `plan`, taken from `g` (before any compaction): clones as exact
/// copies, then two children per split Gaussian, each at a point drawn from the parent's
/// distribution `N(μ, R·diag(s²)·Rᵀ)` with scales `s / 1.6`, the parent's rotation, opacity,
/// colour and features. Seeded, so a run is reproducible.
pub fn densify_children(g: &Gaussians, plan: &DensifyPlan, seed: u64) -> Result<Gaussians> {
    g.validate()
        .map_err(|e| Error::Invariant(format!("densify: map arrays disagree: {e}")))?;
    let (coeffs, channels) = (g.sh_coeffs(), g.channels as usize);
    let mut out = Gaussians {
        sh_degree: g.sh_degree,
        channels: g.channels,
        ..Gaussians::default()
    };
    let push = |out: &mut Gaussians, i: usize, mean: [f32; 3], log_scale: [f32; 3]| {
        out.means.push(mean);
        out.quats.push(g.quats[i]);
        out.log_scales.push(log_scale);
        out.opacity_logits.push(g.opacity_logits[i]);
        out.sh
            .extend_from_slice(&g.sh[i * coeffs..(i + 1) * coeffs]);
        out.features
            .extend_from_slice(&g.features[i * channels..(i + 1) * channels]);
    };
    for &i in &plan.clone {
        push(&mut out, i, g.means[i], g.log_scales[i]);
    }
    let mut rng = StdRng::seed_from_u64(seed);
    let shrink = SPLIT_SHRINK.ln();
    for &i in &plan.split {
        let q = g.quats[i].map(f64::from);
        let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q[0], q[1], q[2], q[3],
        ));
        let s = g.log_scales[i].map(|v| f64::from(v).exp());
        for _ in 0..2 {
            let z: [f64; 3] = std::array::from_fn(|_| StandardNormal.sample(&mut rng));
            let local = nalgebra::Vector3::new(z[0] * s[0], z[1] * s[1], z[2] * s[2]);
            let d = r * local;
            let m = g.means[i];
            let mean = [
                (f64::from(m[0]) + d.x) as f32,
                (f64::from(m[1]) + d.y) as f32,
                (f64::from(m[2]) + d.z) as f32,
            ];
            push(&mut out, i, mean, g.log_scales[i].map(|v| v - shrink));
        }
    }
    Ok(out)
}

/// Appends every Gaussian of `extra` (same SH degree and channels) to `g`.
pub fn append(g: &mut Gaussians, extra: Gaussians) -> Result<()> {
    if extra.sh_degree != g.sh_degree || extra.channels != g.channels {
        return Err(Error::Invariant(format!(
            "append: SH degree {} / {} channels onto {} / {}",
            extra.sh_degree, extra.channels, g.sh_degree, g.channels
        )));
    }
    g.means.extend(extra.means);
    g.quats.extend(extra.quats);
    g.log_scales.extend(extra.log_scales);
    g.opacity_logits.extend(extra.opacity_logits);
    g.sh.extend(extra.sh);
    g.features.extend(extra.features);
    Ok(())
}

#[cfg(test)]
#[path = "densify_tests.rs"]
mod tests;
