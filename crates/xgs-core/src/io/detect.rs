//! Opening a sequence without being told its layout: look at what the folder holds, pick the
//! reader, and pass it the shared [`OpenOptions`].

use std::path::{Path, PathBuf};

use crate::io::camera_toml::FILE_NAME as CAMERA_TOML;
use crate::io::mcap::McapTopics;
use crate::io::{Layout, Sequence, generic, replica, scannet, tum};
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

/// Which layout `path` holds, checked in this order: a `.mcap` file or a folder with exactly one;
/// TUM (`rgb.txt`); Replica (`results/` + `traj.txt`); ScanNet (`color/` + `intrinsic/`);
/// generic (`camera.toml`).
pub fn detect_layout(path: &Path) -> Result<Layout> {
    let is_mcap = |p: &Path| {
        p.extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
    };
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_file() {
        return if is_mcap(path) {
            Ok(Layout::Mcap)
        } else {
            Err(Error::invalid(
                path,
                "a file that is not .mcap; expected a sequence folder or an .mcap file",
            ))
        };
    }
    if path.join("rgb.txt").is_file() {
        return Ok(Layout::Tum);
    }
    if path.join("results").is_dir() && path.join("traj.txt").is_file() {
        return Ok(Layout::Replica);
    }
    if path.join("color").is_dir() && path.join("intrinsic").is_dir() {
        return Ok(Layout::ScanNet);
    }
    let rd = std::fs::read_dir(path).map_err(|e| Error::io(path, e))?;
    let mcaps = rd
        .filter_map(|e| e.ok())
        .filter(|e| is_mcap(&e.path()))
        .count();
    if mcaps == 1 {
        return Ok(Layout::Mcap);
    }
    if path.join(CAMERA_TOML).is_file() {
        return Ok(Layout::Generic);
    }
    Err(Error::invalid(
        path,
        format!(
            "unknown layout: looked for rgb.txt (TUM), results/ + traj.txt (Replica), color/ + intrinsic/ \
             (ScanNet), one .mcap file (found {mcaps}), camera.toml (generic image folder)"
        ),
    ))
}

/// The .mcap file itself, or the one .mcap file inside a folder.
fn mcap_file(path: &Path) -> Result<std::path::PathBuf> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    let entries = std::fs::read_dir(path).map_err(|e| Error::io(path, e))?;
    let mut found: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    match found.len() {
        1 => Ok(found.remove(0)),
        n => Err(Error::invalid(
            path,
            format!("expected one .mcap file, found {n}"),
        )),
    }
}

/// Opens the sequence at `path` with the reader its layout calls for.
pub fn open_sequence(path: &Path, opts: &OpenOptions) -> Result<Box<dyn Sequence>> {
    opts.validate()?;
    Ok(match detect_layout(path)? {
        Layout::Tum => Box::new(tum::open(path, opts)?),
        Layout::Replica => Box::new(replica::open(path, opts)?),
        Layout::ScanNet => Box::new(scannet::open(path, opts)?),
        Layout::Generic => Box::new(generic::open(path, opts)?),
        // Unnamed topics are chosen automatically (the reader says which option to set when
        // that is ambiguous).
        Layout::Mcap => {
            let file = mcap_file(path)?;
            // Side inputs live beside the recording, as they do beside a folder layout.
            let root = if path.is_dir() {
                path.to_path_buf()
            } else {
                file.parent().map(Path::to_path_buf).unwrap_or_default()
            };
            let beside = |on: bool, name: &str| {
                let d = root.join(name);
                (on && d.is_dir()).then_some(d)
            };
            let prior_dir = match &opts.prior_dir {
                Some(d) if opts.load_priors => Some(d.clone()),
                _ => beside(opts.load_priors, "prior"),
            };
            let t = opts.mcap_topics.clone();
            Box::new(super::mcap::open_mcap(
                &file,
                &super::mcap::McapOptions {
                    rgb_topic: t.rgb_topic,
                    depth_topic: t.depth_topic,
                    camera_info_topic: t.camera_info_topic,
                    pose_topic: t.pose_topic,
                    tf_child_frame: t.tf_child_frame,
                    max_dt: opts.max_dt,
                    undistort: opts.undistort,
                    stride: opts.stride,
                    max_frames: opts.max_frames,
                    prior_dir,
                    semantic_dir: match &opts.semantic_dir {
                        Some(d) if opts.load_semantics => Some(d.clone()),
                        _ => beside(opts.load_semantics, "semantic"),
                    },
                },
            )?)
        }
        Layout::Synthetic => {
            return Err(Error::invalid(
                path,
                "synthetic scenes are not opened from a folder",
            ));
        }
    })
}
