//! The options every reader takes. They live apart from `detect` so that the readers and the
//! layout detection that picks among them both depend on this file, not on each other.

use std::path::PathBuf;

use crate::io::mcap::McapTopics;
use crate::{Error, Result};

/// Options every reader understands.
#[derive(Clone, Debug, PartialEq)]
pub struct OpenOptions {
    /// Stop after this many frames (after `stride`).
    pub max_frames: Option<usize>,
    /// Read every k-th frame (≥ 1).
    pub stride: usize,
    /// Depth units per metre, overriding the layout's and camera.toml's.
    pub depth_scale: Option<f64>,
    /// Attach `prior/` contents when present.
    pub load_priors: bool,
    /// Where the priors are: `None` = `<root>/prior` (used when present); a folder given here
    /// must exist, so a sequence in a read-only place can take priors written elsewhere.
    pub prior_dir: Option<PathBuf>,
    /// Attach `semantic/` contents when present.
    pub load_semantics: bool,
    /// Where the semantic inputs are: `None` = `<root>/semantic` (used when present); a folder
    /// given here must exist.
    pub semantic_dir: Option<PathBuf>,
    /// Seconds within which timestamps are associated (TUM depth/ground truth, prior poses).
    pub max_dt: f64,
    /// Frames decoded ahead by the worker thread.
    pub prefetch: usize,
    /// Undistort images when the camera has distortion (else frames keep it, and the
    /// sequence's intrinsics report it).
    pub undistort: bool,
    /// Topic choices for MCAP sequences (`None` = chosen automatically).
    pub mcap_topics: McapTopics,
}

impl Default for OpenOptions {
    fn default() -> Self {
        OpenOptions {
            max_frames: None,
            stride: 1,
            depth_scale: None,
            load_priors: true,
            prior_dir: None,
            load_semantics: true,
            semantic_dir: None,
            max_dt: 0.02,
            prefetch: crate::io::prefetch::DEFAULT_DEPTH,
            undistort: true,
            mcap_topics: McapTopics::default(),
        }
    }
}

impl OpenOptions {
    /// Errors ([`Error::Config`]) on a zero stride or frame limit, a bad depth scale or association bound.
    pub fn validate(&self) -> Result<()> {
        if self.stride == 0 {
            return Err(Error::Config("stride must be at least 1".into()));
        }
        if self.max_frames == Some(0) {
            return Err(Error::Config("max_frames must be at least 1".into()));
        }
        if let Some(s) = self.depth_scale
            && !(s.is_finite() && s > 0.0)
        {
            return Err(Error::Config(format!(
                "depth_scale {s} must be positive and finite"
            )));
        }
        if !(self.max_dt.is_finite() && self.max_dt >= 0.0) {
            return Err(Error::Config(format!(
                "association bound {} s must be finite and ≥ 0",
                self.max_dt
            )));
        }
        Ok(())
    }
}
