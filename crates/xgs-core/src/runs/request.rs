//! One description of a whole run as a user asks for it — the sequence, the output folder and
//! `xgs run`'s flags — and the one way to turn it into what the Perceiver's run takes
//! ([`crate::perceiver::online::run::RunOptions`], the [`SlamConfig`], the reader's [`OpenOptions`]).
//! The command line and Python's `xgs.run` both build a [`RunRequest`]; neither assembles the
//! run on its own. Everything that can be checked without work is checked in
//! [`RunRequest::check`], before the output folder is touched or a GPU opened.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::outdir::{self, OutDirError, SYNTHETIC_INPUT, Spelling};
use crate::io::{OpenOptions, Sequence, open_sequence};
use crate::perceiver::config::{Mode, SlamConfig};
use crate::perceiver::files::checkpoint::RunSource;
use crate::perceiver::files::metrics::RunInfo;
use crate::perceiver::online::run::RunOptions;
use crate::perceiver::online::status::RunStatus;
use crate::synth::prior_sim::SimPriorConfig;
use crate::synth::{SynthConfig, write_scene};
use crate::{Error, Result};

/// The configuration flags of `xgs run` (and the keyword arguments of `xgs.run`), applied
/// after the configuration file and any profile.
#[derive(Clone, Debug, Default)]
pub struct ConfigOverrides {
    /// `--mode`: sets `mode`.
    pub mode: Option<Mode>,
    /// `--sequential`: sets `parallel = false`.
    pub sequential: bool,
    /// `--refine N`: sets `color_refinement_iterations`.
    pub refine: Option<u32>,
    /// `--downscale K`: sets `downscale`.
    pub downscale: Option<u32>,
    /// `--no-semantics`: sets `semantic.enabled = false`.
    pub no_semantics: bool,
}

impl ConfigOverrides {
    /// `base` with the overrides applied, validated.
    pub fn apply(&self, mut cfg: SlamConfig) -> Result<SlamConfig> {
        if let Some(m) = self.mode {
            cfg.mode = m;
        }
        if self.sequential {
            cfg.parallel = false;
        }
        if let Some(r) = self.refine {
            cfg.color_refinement_iterations = r;
        }
        if let Some(d) = self.downscale {
            cfg.downscale = d;
        }
        if self.no_semantics {
            cfg.semantic.enabled = false;
        }
        cfg.validate()?;
        Ok(cfg)
    }
}

/// A whole run: what `xgs run SEQ --out OUT [flags]` asks for.
#[derive(Clone, Debug)]
pub struct RunRequest {
    /// The sequence folder or `.mcap` file; `None`: the built-in synthetic scene, rendered
    /// into `OUT/synthetic-input/`.
    pub seq: Option<PathBuf>,
    /// The output folder.
    pub out: PathBuf,
    /// Replace an earlier run's outputs in `out`.
    pub force: bool,
    /// Continue the stopped run in `out` from its checkpoint.
    pub resume: bool,
    /// The configuration flags.
    pub overrides: ConfigOverrides,
    /// Read at most this many frames.
    pub max_frames: Option<usize>,
    /// Read every k-th frame.
    pub stride: usize,
    /// Priors from this folder instead of `SEQ/prior/`.
    pub prior_dir: Option<PathBuf>,
    /// Semantic inputs from this folder instead of `SEQ/semantic/`.
    pub semantic_dir: Option<PathBuf>,
    /// Replace the prior by one simulated from sensor depth and ground truth.
    pub simulate_prior: Option<SimPriorConfig>,
    /// Write `map.ply` without the zero SH padding.
    pub compact_ply: bool,
    /// How the run was asked for, for the report (the command line, or Python's call).
    pub command_line: String,
}

impl RunRequest {
    /// A run of `seq` (or the synthetic scene) into `out`, every flag at its default.
    pub fn new(seq: Option<PathBuf>, out: impl Into<PathBuf>) -> RunRequest {
        RunRequest {
            seq,
            out: out.into(),
            force: false,
            resume: false,
            overrides: ConfigOverrides::default(),
            max_frames: None,
            stride: 1,
            prior_dir: None,
            semantic_dir: None,
            simulate_prior: None,
            compact_ply: false,
            command_line: String::new(),
        }
    }

    /// The reader's options under `cfg` (semantic inputs are read when `cfg` distills them).
    pub fn open_options(&self, cfg: &SlamConfig) -> OpenOptions {
        OpenOptions {
            max_frames: self.max_frames,
            stride: self.stride,
            load_semantics: cfg.semantic.enabled,
            semantic_dir: self.semantic_dir.clone(),
            prior_dir: self.prior_dir.clone(),
            ..OpenOptions::default()
        }
    }

    /// Everything that can be checked without work: the configuration (`base`, then the
    /// overrides), the reader's options, the simulated prior, that the sequence exists.
    /// Returns the configuration the run uses (before any profile).
    pub fn check(&self, base: SlamConfig) -> Result<SlamConfig> {
        let cfg = self.overrides.apply(base)?;
        self.open_options(&cfg).validate()?;
        if let Some(s) = &self.simulate_prior {
            s.validate()?;
        }
        if let Some(p) = &self.seq
            && !p.exists()
        {
            return Err(Error::missing(p, "the sequence to run"));
        }
        Ok(cfg)
    }

    /// Applies the output folder policy ([`outdir::prepare`]) and returns the sequence to
    /// read: `seq`, or the synthetic scene, rendered into `OUT/synthetic-input/` unless an
    /// earlier run (being resumed or replaced) left it there.
    pub fn prepare(&self, say: Spelling) -> std::result::Result<PathBuf, OutDirError> {
        outdir::prepare(&self.out, self.force, self.resume, say)?;
        match &self.seq {
            Some(p) => Ok(p.clone()),
            None => {
                let dir = self.out.join(SYNTHETIC_INPUT);
                if !dir.join("rgb.txt").exists() {
                    write_scene(&dir, &SynthConfig::default(), None).map_err(|source| {
                        OutDirError::Scene {
                            dir: dir.clone(),
                            source,
                        }
                    })?;
                }
                Ok(dir)
            }
        }
    }

    /// Opens the sequence at `seq_path` (what [`RunRequest::prepare`] returned) and checks
    /// that `cfg.downscale` divides its images, so a bad factor fails before a GPU is opened.
    pub fn open(&self, seq_path: &Path, cfg: &SlamConfig) -> Result<Box<dyn Sequence>> {
        let seq = open_sequence(seq_path, &self.open_options(cfg))?;
        seq.intrinsics().downscaled(cfg.downscale, seq_path)?;
        Ok(seq)
    }

    /// The options of [`crate::perceiver::online::run::run`] for the sequence at `seq_path`, with
    /// `status` carrying its phase and the stop request.
    pub fn run_options(
        &self,
        seq_path: &Path,
        cfg: &SlamConfig,
        status: Arc<RunStatus>,
    ) -> RunOptions {
        RunOptions {
            out: self.out.clone(),
            resume: self.resume,
            stop_after: None,
            simulate_prior: self.simulate_prior.clone(),
            status,
            compact_ply: self.compact_ply,
            info: RunInfo {
                sequence: seq_path.display().to_string(),
                command_line: self.command_line.clone(),
                ..RunInfo::default()
            },
            source: RunSource::new(seq_path, &self.open_options(cfg)),
            semantic_classes: Some(
                self.semantic_dir
                    .clone()
                    .unwrap_or_else(|| seq_path.join("semantic"))
                    .join("classes.json"),
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_apply_after_the_base_and_are_validated() {
        let o = ConfigOverrides {
            mode: Some(Mode::Rgb),
            sequential: true,
            refine: Some(7),
            downscale: Some(2),
            no_semantics: true,
        };
        let cfg = o.apply(SlamConfig::default()).unwrap();
        assert_eq!(cfg.mode, Mode::Rgb);
        assert!(!cfg.parallel && !cfg.semantic.enabled);
        assert_eq!((cfg.color_refinement_iterations, cfg.downscale), (7, 2));
        let bad = ConfigOverrides {
            downscale: Some(0),
            ..ConfigOverrides::default()
        };
        assert!(bad.apply(SlamConfig::default()).is_err());
    }

    #[test]
    fn check_refuses_bad_reader_options_and_missing_sequences_before_work() {
        let dir = tempfile::tempdir().unwrap();
        let mut r = RunRequest::new(Some(dir.path().join("absent")), dir.path().join("out"));
        assert!(matches!(
            r.check(SlamConfig::default()),
            Err(Error::Missing { .. })
        ));
        r.seq = None;
        r.stride = 0;
        assert!(r.check(SlamConfig::default()).is_err());
        assert!(
            !dir.path().join("out").exists(),
            "no folder made by a check"
        );
    }
}
