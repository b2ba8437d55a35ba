//! `[keyframes]` and `[mapping]`: when a frame becomes a keyframe, and how the map grows and
//! is optimised over the window; their range checks.

use serde::{Deserialize, Serialize};

use super::checks::{non_negative, unit, up_to, within};
use crate::{Error, Result};

/// How insertion thins out the selected pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sampling {
    /// Every `downsample`-th pixel in rows and columns.
    Stride,
    /// A seeded random subset of `1 / downsample²` of the selected pixels.
    Random,
}

/// `[keyframes]`: when a frame becomes a keyframe, and the window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KeyframeConfig {
    /// Sliding window size N_win (paper: 8).
    pub window: usize,
    /// A new keyframe needs covisibility (IoU) with the last one below this (MonoGS `kf_overlap`).
    pub overlap: f64,
    /// A window keyframe whose overlap coefficient with the new one is ≤ this is evicted first
    /// (MonoGS `kf_cutoff`).
    pub cutoff: f64,
    /// Translation, as a fraction of the median depth, that forces a keyframe (MonoGS `kf_translation`).
    pub translation_factor: f64,
    /// Translation fraction below which low overlap alone does not make a keyframe
    /// (MonoGS `kf_min_translation`).
    pub min_translation_factor: f64,
    /// Frames since the last keyframe before a new one may be taken (MonoGS `kf_interval`).
    pub min_interval: usize,
    /// The newest keyframes never evicted (MonoGS `N_dont_touch`, counting the new one).
    pub protected: usize,
}

impl Default for KeyframeConfig {
    fn default() -> Self {
        KeyframeConfig {
            window: 8,
            // MonoGS: 0.9. On the synthetic orbit 0.95 took 5 keyframes instead of 3 in 24
            // frames and cut ATE from 0.53 to 0.39 cm.
            overlap: 0.95,
            cutoff: 0.3,
            translation_factor: 0.08,
            min_translation_factor: 0.05,
            min_interval: 5,
            protected: 2,
        }
    }
}

impl KeyframeConfig {
    /// [`SlamConfig::validate`]'s checks of `[keyframes]`.
    pub(super) fn validate(&self) -> Result<()> {
        let k = self;
        within("keyframes.window", k.window, 1, 64)?;
        unit("keyframes.overlap", k.overlap)?;
        unit("keyframes.cutoff", k.cutoff)?;
        up_to("keyframes.translation_factor", k.translation_factor, 10.0)?;
        non_negative("keyframes.min_translation_factor", k.min_translation_factor)?;
        if k.min_translation_factor > k.translation_factor {
            return Err(Error::Config(format!(
                "keyframes.min_translation_factor = {} must be ≤ keyframes.translation_factor = {}",
                k.min_translation_factor, k.translation_factor
            )));
        }
        within("keyframes.min_interval", k.min_interval, 0, 1000)?;
        if k.protected == 0 || k.protected > k.window {
            return Err(Error::Config(format!(
                "keyframes.protected = {} must be in 1..=keyframes.window = {}",
                k.protected, k.window
            )));
        }
        Ok(())
    }
}

/// `[mapping]`: per-keyframe map optimisation, insertion and pruning.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MappingConfig {
    /// Geometric/photometric iterations per keyframe (paper: 150).
    pub iterations: u32,
    /// Iterations on the first keyframe, which starts the map from nothing (MonoGS
    /// `init_itr_num`: 1050).
    pub initial_iterations: u32,
    /// Logit-only iterations of the semantic phase that follow, geometry frozen (paper: 50;
    /// the rest of its settings are in `[semantic]`).
    pub semantic_iterations: u32,
    /// Random older keyframes optimised with the window each iteration.
    pub random_older: usize,
    /// Learning-rate factor of the Gaussian positions (paper: 0.2).
    pub position_lr_scale: f64,
    /// Linear downsample factor of insertion: stride, or keep 1/d² at random.
    pub insert_downsample: u32,
    /// How insertion thins the selected pixels (with `insert_downsample`).
    pub insert_sampling: Sampling,
    /// Pixels whose rendered alpha is below this are "thin" and get new Gaussians.
    pub thin_alpha: f64,
    /// Pixels whose |rendered − observed depth| exceeds this fraction of the observed depth too.
    pub insert_depth_error: f64,
    /// Occluder pruning: remove Gaussians more than this fraction in front of the observed depth
    /// (paper: 10%).
    pub occluder_margin: f64,
    /// Prune Gaussians whose opacity falls below this.
    pub prune_opacity: f64,
    /// Prune Gaussians whose largest scale exceeds this fraction of the scene extent.
    pub prune_max_scale: f64,
    /// Weight of the isotropic regulariser.
    pub isotropic_weight: f64,
    /// Leave the pixels an image does not observe (an undistorted frame's black borders) out
    /// of the mapping loss; fitted, they pull the map's edges towards black.
    pub mask_unobserved: bool,
    /// Window bundle adjustment: the poses of the window's keyframes (the run's first fixed)
    /// take an Adam step with every mapping iteration that renders them, at the tracking
    /// rates `lr_translation` / `lr_rotation` (MonoGS's keyframe rates); frames tracked against
    /// a keyframe follow its refined pose.
    pub refine_poses: bool,
    /// Factor on the tracking rates for bundle adjustment's pose steps (Adam moves a pose by
    /// about its rate every step, so the rate is also the jitter a converged pose keeps).
    pub pose_lr_scale: f64,
    /// Re-fit each window keyframe's affine exposure (a, b) against the optimised map after
    /// its mapping iterations (the first keyframe fixes the gauge); with
    /// `tracking.exposure` off, nothing.
    pub refine_exposure: bool,
    /// Densify where the gradient says the map is under-fitted (3DGS clone / split), once per
    /// keyframe from the statistics of the iterations since the last one.
    pub densify: bool,
    /// Mean screen-space gradient norm (NDC units) at or above which a Gaussian is densified
    /// (3DGS / MonoGS `densify_grad_threshold`: 0.0002).
    pub densify_grad_threshold: f64,
    /// Gaussians whose largest scale exceeds this fraction of the scene extent are split,
    /// smaller ones cloned (3DGS `percent_dense`: 0.01).
    pub densify_scale_fraction: f64,
    /// Densification never grows the map past this many Gaussians (insertion may).
    pub max_gaussians: usize,
}

impl Default for MappingConfig {
    fn default() -> Self {
        MappingConfig {
            iterations: 150,
            initial_iterations: 1050,
            semantic_iterations: 50,
            random_older: 2,
            position_lr_scale: 0.2,
            // Without densification the map is as dense as insertion makes it: one Gaussian per
            // thin pixel (ATE 0.40 vs 0.62 cm, PSNR 25.2 vs 20.5 dB against every 2nd pixel on
            // the synthetic scene, 12 frames).
            insert_downsample: 1,
            insert_sampling: Sampling::Stride,
            thin_alpha: 0.5,
            insert_depth_error: 0.1,
            occluder_margin: 0.10,
            prune_opacity: 0.005,
            prune_max_scale: 0.1,
            // fr1/xyz at 160×120 (lavapipe, CPU profile): non-keyframe PSNR 27.40 vs 26.95 dB
            // at 10, keyframe 29.28 vs 28.37, ATE 0.65 vs 0.70 cm; 0.1: 27.34 dB, 0.73 cm. On an
            // H100 at 640×480: +0.1 dB non-keyframe, +0.3–0.4 dB keyframe.
            isotropic_weight: 1.0,
            // fr1/xyz at 160×120 (lavapipe): non-keyframe PSNR 26.95 vs 25.56 dB fitted.
            mask_unobserved: true,
            refine_poses: false,
            pose_lr_scale: 1.0,
            refine_exposure: false,
            densify: false,
            densify_grad_threshold: 2e-4,
            densify_scale_fraction: 0.01,
            max_gaussians: 400_000,
        }
    }
}

impl MappingConfig {
    /// [`SlamConfig::validate`]'s checks of `[mapping]` (it checks `[semantic]` against it).
    pub(super) fn validate(&self) -> Result<()> {
        let m = self;
        within("mapping.iterations", m.iterations as usize, 1, 100_000)?;
        within(
            "mapping.initial_iterations",
            m.initial_iterations as usize,
            1,
            100_000,
        )?;
        within(
            "mapping.semantic_iterations",
            m.semantic_iterations as usize,
            0,
            100_000,
        )?;
        within("mapping.random_older", m.random_older, 0, 64)?;
        up_to("mapping.position_lr_scale", m.position_lr_scale, 10.0)?;
        within(
            "mapping.insert_downsample",
            m.insert_downsample as usize,
            1,
            16,
        )?;
        unit("mapping.thin_alpha", m.thin_alpha)?;
        up_to("mapping.insert_depth_error", m.insert_depth_error, 10.0)?;
        if !(m.occluder_margin.is_finite() && (0.0..1.0).contains(&m.occluder_margin)) {
            return Err(Error::Config(format!(
                "mapping.occluder_margin = {} must be in [0, 1)",
                m.occluder_margin
            )));
        }
        if !(m.prune_opacity.is_finite() && (0.0..1.0).contains(&m.prune_opacity)) {
            return Err(Error::Config(format!(
                "mapping.prune_opacity = {} must be in [0, 1)",
                m.prune_opacity
            )));
        }
        up_to("mapping.prune_max_scale", m.prune_max_scale, 10.0)?;
        non_negative("mapping.isotropic_weight", m.isotropic_weight)?;
        up_to("mapping.pose_lr_scale", m.pose_lr_scale, 10.0)?;
        up_to(
            "mapping.densify_grad_threshold",
            m.densify_grad_threshold,
            1.0,
        )?;
        up_to(
            "mapping.densify_scale_fraction",
            m.densify_scale_fraction,
            1.0,
        )?;
        within("mapping.max_gaussians", m.max_gaussians, 1, 100_000_000)?;
        if m.isotropic_weight > 1000.0 {
            return Err(Error::Config(format!(
                "mapping.isotropic_weight = {} must be in [0, 1000]",
                m.isotropic_weight
            )));
        }
        Ok(())
    }
}
