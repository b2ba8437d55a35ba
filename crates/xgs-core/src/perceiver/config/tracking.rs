//! `[tracking]`: how each frame's pose is optimised, and its range checks.

use serde::{Deserialize, Serialize};

use super::checks::{unit, up_to, within};
use crate::{Error, Result};

/// How tracking refines a frame's pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackingMethod {
    /// Dense RGB-D odometry against one render of the map at the predicted pose:
    /// Gauss–Newton / Levenberg–Marquardt over an image pyramid (`xgs_raster::odometry`).
    GaussNewton,
    /// Analysis-by-synthesis: Adam on the pose through the rasterizer's backward, one render
    /// per iteration (MonoGS's tracker).
    Adam,
}

/// `[tracking]`: per-frame pose optimisation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingConfig {
    /// Gauss–Newton odometry (default) or the Adam tracker (always in RGB-only mode).
    pub method: TrackingMethod,
    /// Gauss–Newton: image pyramid levels (fewer when the image is small).
    pub gn_levels: u32,
    /// Gauss–Newton: most steps per level (a level that converges stops early).
    pub gn_iterations: u32,
    /// Gauss–Newton: render-and-align passes per frame; each pass after the first renders at
    /// the pose the last one found and aligns on the two finest levels.
    pub gn_passes: u32,
    /// Gauss–Newton: a step with ‖ρ‖ + ‖θ‖ below this ends its level (metres + radians).
    pub gn_convergence: f64,
    /// Gauss–Newton: σ of the photometric residual (intensity in [0, 1]).
    pub photometric_sigma: f64,
    /// Gauss–Newton: σ of the point-to-plane residual (metres).
    pub geometric_sigma: f64,
    /// Gauss–Newton: point pairs farther apart than this are not associated (metres).
    pub max_point_distance: f64,
    /// Adam iterations after Gauss–Newton (0 = none); with `method = "adam"` ignored.
    /// Gauss–Newton aligns against one render linearised at the predicted pose, and its
    /// minimum sits up to a centimetre off the render-and-compare one; alone it drifts on
    /// long sequences (35 cm ATE on 200 frames of fr1/xyz), with 15 Adam steps it holds
    /// (1.0 cm; measurements in docs/benchmarks.md, "Whole sequences").
    pub refine_iterations: u32,
    /// The refinement's pixels: every k-th pixel of every k-th row (1 = every pixel).
    pub refine_stride: u32,
    /// Adam iterations per frame (issue: up to 100).
    pub iterations: u32,
    /// Adam learning rate of the rotation part θ of τ (MonoGS `cam_rot_delta`).
    pub lr_rotation: f64,
    /// Adam learning rate of the translation part ρ of τ (MonoGS `cam_trans_delta`).
    pub lr_translation: f64,
    /// Stop when ‖τ update‖ falls below this.
    pub convergence: f64,
    /// Weight of L1(RGB) in the RGB-D loss.
    pub rgb_weight: f64,
    /// Weight of L1(depth) in the RGB-D loss.
    pub depth_weight: f64,
    /// Only pixels whose rendered alpha exceeds this enter the tracking loss.
    pub alpha_threshold: f64,
    /// Weight of L1(prior depth) in RGB + prior mode (paper: 0.05).
    pub prior_depth_weight: f64,
    /// Optimise a per-frame affine exposure (a, b).
    pub exposure: bool,
    /// Track on every `stride`-th pixel of every `stride`-th row (the rasterizer's grid mode;
    /// 1 = every pixel, the paper's setting).
    pub stride: u32,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        TrackingConfig {
            method: TrackingMethod::GaussNewton,
            gn_levels: 4,
            gn_iterations: 8,
            gn_passes: 1,
            gn_convergence: 5e-5,
            photometric_sigma: 0.03,
            geometric_sigma: 0.01,
            max_point_distance: 0.1,
            refine_iterations: 15,
            refine_stride: 1,
            iterations: 100,
            lr_rotation: 0.003,
            lr_translation: 0.001,
            convergence: 1e-4,
            rgb_weight: 0.9,
            depth_weight: 0.1,
            alpha_threshold: 0.95,
            prior_depth_weight: 0.05,
            exposure: true,
            stride: 1,
        }
    }
}

impl TrackingConfig {
    /// [`SlamConfig::validate`]'s checks of `[tracking]`.
    pub(super) fn validate(&self) -> Result<()> {
        let t = self;
        up_to("tracking.lr_rotation", t.lr_rotation, 1.0)?;
        up_to("tracking.lr_translation", t.lr_translation, 1.0)?;
        up_to("tracking.convergence", t.convergence, 1.0)?;
        unit("tracking.rgb_weight", t.rgb_weight)?;
        unit("tracking.depth_weight", t.depth_weight)?;
        if t.rgb_weight + t.depth_weight <= 0.0 {
            return Err(Error::Config(
                "tracking.rgb_weight + tracking.depth_weight must be > 0".into(),
            ));
        }
        unit("tracking.alpha_threshold", t.alpha_threshold)?;
        unit("tracking.prior_depth_weight", t.prior_depth_weight)?;
        within("tracking.iterations", t.iterations as usize, 1, 10_000)?;
        within("tracking.gn_levels", t.gn_levels as usize, 1, 6)?;
        within("tracking.gn_iterations", t.gn_iterations as usize, 1, 100)?;
        within("tracking.gn_passes", t.gn_passes as usize, 1, 8)?;
        up_to("tracking.gn_convergence", t.gn_convergence, 1.0)?;
        up_to("tracking.photometric_sigma", t.photometric_sigma, 1.0)?;
        up_to("tracking.geometric_sigma", t.geometric_sigma, 1.0)?;
        up_to("tracking.max_point_distance", t.max_point_distance, 10.0)?;
        within(
            "tracking.refine_iterations",
            t.refine_iterations as usize,
            0,
            10_000,
        )?;
        if !(1..=8).contains(&t.refine_stride) {
            return Err(Error::Config(format!(
                "tracking.refine_stride = {} must be in 1..=8",
                t.refine_stride
            )));
        }
        if !(1..=8).contains(&t.stride) {
            return Err(Error::Config(format!(
                "tracking.stride = {} must be in 1..=8",
                t.stride
            )));
        }
        Ok(())
    }
}
