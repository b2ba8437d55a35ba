//! [`SlamConfig`], the whole configuration, with its mode, schedule and output sections and
//! its TOML form (parse, validate, print, hash).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::checks::within;
use super::mapping::{KeyframeConfig, MappingConfig};
use super::semantic::SemanticConfig;
use super::tracking::TrackingConfig;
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

/// `[schedule]`: how far tracking may run ahead of mapping (with `parallel`), and how many
/// iterations a keyframe gets when the run must keep a frame rate.
///
/// Before a frame is tracked, the tracker waits until the mapper owes at most `max_lag`
/// iterations of the newest keyframe (`initial_lag` of the first one, which starts the map);
/// with `track_during_insertion` a keyframe being inserted does not hold tracking up (the map
/// before it serves). The defaults overlap the two threads: tracking runs against a map whose
/// newest keyframe is fitted while tracking goes on, and waits only when mapping falls more
/// than a keyframe's budget behind; `target_fps` then sizes each keyframe's budget to the
/// frames since the previous one. Measured on TUM fr1/xyz (200 frames, 640×480, H100): ATE
/// 0.95 cm at 10.1 FPS against 1.03 cm at 6.6 FPS sequential and 1.03 cm at 6.3 FPS with
/// settled maps only (`max_lag = initial_lag = 0`, `track_during_insertion = false`,
/// `target_fps = 0`, the schedule the CPU profile keeps: on a CPU adapter the threads share
/// the same cores, and overlapping them buys nothing).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScheduleConfig {
    /// Most mapping iterations the map a frame is tracked against may still owe.
    pub max_lag: u32,
    /// The same bound for the run's first keyframe, whose initial optimisation starts the map.
    pub initial_lag: u32,
    /// While a new keyframe is being inserted, track against the map before it instead of
    /// waiting for the insertion's snapshot.
    pub track_during_insertion: bool,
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
            // One keyframe's budget (mapping.iterations); the first keyframe's first 150 of
            // its 1050 before the second frame (see the type's documentation).
            max_lag: 150,
            initial_lag: 900,
            track_during_insertion: true,
            target_fps: 30.0,
            min_iterations: 20,
        }
    }
}

impl ScheduleConfig {
    /// Tracking only against settled maps, every keyframe its full budget: the schedule of
    /// `parallel = false` with mapping still off the tracking thread (the CPU profile's).
    pub fn settled() -> ScheduleConfig {
        ScheduleConfig {
            max_lag: 0,
            initial_lag: 0,
            track_during_insertion: false,
            target_fps: 0.0,
            ..ScheduleConfig::default()
        }
    }

    /// [`SlamConfig::validate`]'s checks of `[schedule]`.
    pub(super) fn validate(&self) -> Result<()> {
        let sc = self;
        within("schedule.max_lag", sc.max_lag as usize, 0, 100_000)?;
        within("schedule.initial_lag", sc.initial_lag as usize, 0, 100_000)?;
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
    pub semantic: SemanticConfig,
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
