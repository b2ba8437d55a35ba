//! `SlamConfig`: every knob of the Perceiver's SLAM loop, with the defaults of the X-GS paper
//! (§ implementation details) and, where the paper is silent, MonoGS's `base_config.yaml`.
//!
//! The TOML form is what `xgs config` prints and what `xgs run --config` reads. Unknown keys are
//! rejected (a typo must not silently fall back to a default) and every value is range-checked,
//! the error naming the key, so a bad config fails before any GPU work starts.

// The TOML reference (`xgs config --doc`) and the CPU profile are internals of xgs-cli.
#[doc(hidden)]
pub mod doc;
pub mod profile;
pub mod semantic;

#[cfg(test)]
mod range_tests;
#[cfg(test)]
mod tests;

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// What the sequence supplies for geometry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Sensor depth.
    Rgbd,
    /// RGB with a VFM prior (depth and/or poses from files).
    RgbPrior,
    /// RGB only, MonoGS-style initialisation.
    Rgb,
}

/// How insertion thins out the selected pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sampling {
    /// Every `downsample`-th pixel in rows and columns.
    Stride,
    /// A seeded random subset of `1 / downsample²` of the selected pixels.
    Random,
}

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

impl Mode {
    /// The name the config and the CLI use (`rgbd`, `rgb_prior`, `rgb`).
    pub fn name(self) -> &'static str {
        match self {
            Mode::Rgbd => "rgbd",
            Mode::RgbPrior => "rgb_prior",
            Mode::Rgb => "rgb",
        }
    }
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

/// `[schedule]`: how far tracking may run ahead of mapping (with `parallel`), and how many
/// iterations a keyframe gets when the run must keep a frame rate.
///
/// Tracking a frame against a map whose optimisation is still owed costs accuracy (new
/// Gaussians straight from depth, old ones not yet refitted), so before a frame is tracked the
/// tracker waits until the mapper owes at most `max_lag` iterations; the first keyframe's
/// whole initial optimisation always comes before the second frame. `max_lag = 0` tracks only
/// settled maps, as `parallel = false` does, with mapping still off the tracking thread.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScheduleConfig {
    /// Most mapping iterations the map a frame is tracked against may still owe.
    pub max_lag: u32,
    /// Frame rate the run must keep (0 = off, every keyframe gets `mapping.iterations`): a
    /// keyframe then gets the iterations that fit in the frames since the previous one at this
    /// rate, at the measured cost of an iteration, but never fewer than `min_iterations`.
    pub target_fps: f64,
    /// Floor of a keyframe's iterations under `target_fps`.
    pub min_iterations: u32,
}

impl Default for ScheduleConfig {
    fn default() -> Self {
        ScheduleConfig {
            // Accuracy first: only settled maps (measured on the README's scene, lavapipe:
            // ATE 0.49 cm at 0, 0.53 cm at 10; on fr1/xyz at 80×60 equal).
            max_lag: 0,
            target_fps: 0.0,
            min_iterations: 20,
        }
    }
}

/// `[output]`: renders in the report, checkpoints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Keyframes rendered into `renders/` (GT | render | depth).
    pub renders: usize,
    /// Write a checkpoint every K keyframes (0 = never).
    pub checkpoint_every: usize,
}

impl Default for OutputConfig {
    fn default() -> Self {
        OutputConfig {
            renders: 4,
            checkpoint_every: 10,
        }
    }
}

/// The Perceiver's whole configuration (`xgs run --config`, TOML; `xgs config` prints it documented).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlamConfig {
    /// Which inputs drive geometry.
    pub mode: Mode,
    /// `[tracking]`.
    pub tracking: TrackingConfig,
    /// `[keyframes]`.
    pub keyframes: KeyframeConfig,
    /// `[mapping]`.
    pub mapping: MappingConfig,
    /// `[schedule]`.
    pub schedule: ScheduleConfig,
    /// `[output]`.
    pub output: OutputConfig,
    /// End-of-run colour refinement iterations (0 = off). MonoGS runs 26000 after 2000-frame
    /// Replica sequences; runs here are often short, and 1000 (about 1 s on an H100 at 640×480)
    /// is the default.
    pub color_refinement_iterations: u32,
    /// Seed of every random choice (insertion subsets, older keyframes).
    pub seed: u64,
    /// Map on a second thread while tracking goes on (off: one thread, no interleaving between
    /// tracking and mapping; float atomics in the backward still vary the last bits run to run).
    pub parallel: bool,
    /// Shrink every frame by this integer factor before SLAM (1 = full resolution).
    pub downscale: u32,
    /// Online semantic distillation (runs only when the sequence has semantic inputs).
    pub semantic: crate::perceiver::config::semantic::SemanticConfig,
}

impl Default for SlamConfig {
    fn default() -> Self {
        SlamConfig {
            mode: Mode::Rgbd,
            tracking: TrackingConfig::default(),
            keyframes: KeyframeConfig::default(),
            mapping: MappingConfig::default(),
            schedule: ScheduleConfig::default(),
            output: OutputConfig::default(),
            color_refinement_iterations: 1000,
            seed: 0,
            parallel: true,
            downscale: 1,
            semantic: Default::default(),
        }
    }
}

impl SlamConfig {
    /// Parses and validates TOML; `path` names the source in errors.
    pub fn from_toml_str_at(text: &str, path: &Path) -> Result<Self> {
        let cfg: SlamConfig =
            toml::from_str(text).map_err(|e| Error::corrupt(path, e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Parses and validates TOML from a string (errors name `<string>`).
    pub fn from_toml_str(text: &str) -> Result<Self> {
        Self::from_toml_str_at(text, Path::new("<string>"))
    }

    /// Reads and validates a TOML file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml_str_at(&text, path).map_err(|e| match e {
            // Range errors carry the key; say which file it came from too.
            Error::Config(m) => Error::Config(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// The TOML `xgs config` prints; parses back to the same config.
    pub fn to_toml_string(&self) -> String {
        // Every field is a plain number, bool or unit enum: serialisation cannot fail.
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// A stable 64-bit FNV-1a hash of the canonical TOML, as 16 hex digits: a checkpoint
    /// records it so a resumed run can tell it is running under a different config.
    pub fn hash_hex(&self) -> String {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in self.to_toml_string().bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        format!("{h:016x}")
    }

    /// Range checks; the error names the offending key.
    pub fn validate(&self) -> Result<()> {
        // Ranges as `xgs config` states them (config_doc.rs); the table test covers each.
        self.tracking.validate()?;
        self.keyframes.validate()?;
        self.mapping.validate()?;
        self.schedule.validate()?;
        within("output.renders", self.output.renders, 0, 1000)?;
        within("downscale", self.downscale as usize, 1, 16)?;
        self.semantic.validate()?;
        if self.semantic.enabled && self.mapping.semantic_iterations == 0 {
            // The map would get a codebook whose logits nothing trained.
            return Err(Error::Config(
                "mapping.semantic_iterations = 0 with semantic.enabled = true would write untrained semantics: set semantic.enabled = false (or --no-semantics) to turn them off".into(),
            ));
        }
        Ok(())
    }
}

impl TrackingConfig {
    /// [`SlamConfig::validate`]'s checks of `[tracking]`.
    fn validate(&self) -> Result<()> {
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

impl KeyframeConfig {
    /// [`SlamConfig::validate`]'s checks of `[keyframes]`.
    fn validate(&self) -> Result<()> {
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

impl MappingConfig {
    /// [`SlamConfig::validate`]'s checks of `[mapping]` (it checks `[semantic]` against it).
    fn validate(&self) -> Result<()> {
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

impl ScheduleConfig {
    /// [`SlamConfig::validate`]'s checks of `[schedule]`.
    fn validate(&self) -> Result<()> {
        let sc = self;
        within("schedule.max_lag", sc.max_lag as usize, 0, 100_000)?;
        if !(sc.target_fps.is_finite() && (0.0..=10_000.0).contains(&sc.target_fps)) {
            return Err(Error::Config(format!(
                "schedule.target_fps = {} must be in [0, 10000] (0 = off)",
                sc.target_fps
            )));
        }
        within(
            "schedule.min_iterations",
            sc.min_iterations as usize,
            1,
            100_000,
        )?;
        Ok(())
    }
}

// Kept for knobs without an upper bound.
#[allow(dead_code)]
fn positive(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::Config(format!(
            "{key} = {v} must be positive and finite"
        )))
    }
}

fn non_negative(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(Error::Config(format!("{key} = {v} must be finite and ≥ 0")))
    }
}

fn unit(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(Error::Config(format!("{key} = {v} must be in [0, 1]")))
    }
}

/// In (0, max].
fn up_to(key: &str, v: f64, max: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 && v <= max {
        Ok(())
    } else {
        Err(Error::Config(format!("{key} = {v} must be in (0, {max}]")))
    }
}

fn within(key: &str, v: usize, min: usize, max: usize) -> Result<()> {
    if (min..=max).contains(&v) {
        Ok(())
    } else {
        Err(Error::Config(format!(
            "{key} = {v} must be in {min}..={max}"
        )))
    }
}

// Kept for knobs without an upper bound.
#[allow(dead_code)]
fn at_least(key: &str, v: usize, min: usize) -> Result<()> {
    if v >= min {
        Ok(())
    } else {
        Err(Error::Config(format!("{key} = {v} must be ≥ {min}")))
    }
}
