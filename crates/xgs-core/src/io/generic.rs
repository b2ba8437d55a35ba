//! A plain folder of images: `rgb/` (or the folder itself) sorted by file name, optional
//! `depth/<stem>.png` (16-bit at camera.toml's `depth_scale`, default 1000 = millimetres), an
//! optional `groundtruth.txt` (TUM format) and a required `camera.toml`.
//!
//! Timestamps: when every stem parses as a number and they increase in name order (e.g. TUM-style
//! `1305031102.175304.png`), those; otherwise the frame's position (0, 1, 2, …). If `depth/`
//! exists every frame must have its depth file.

use std::path::Path;

use crate::io::Layout;
use crate::io::camera_toml::{CameraToml, FILE_NAME as CAMERA_TOML};
use crate::io::loader::{FrameLoader, FrameSpec, list_files, stream};
use crate::io::options::OpenOptions;
use crate::io::prefetch::Streamed;
use crate::io::prior::DEFAULT_PRIOR_DEPTH_SCALE;
use crate::io::trajectory::Trajectory;
use crate::{Error, Result};

/// Depth units per metre when camera.toml gives none.
pub const DEFAULT_DEPTH_SCALE: f64 = 1000.0;

/// Opens a generic image folder.
pub fn open(root: &Path, opts: &OpenOptions) -> Result<Streamed> {
    opts.validate()?;
    let cam_path = root.join(CAMERA_TOML);
    let cam = CameraToml::read(&cam_path)?;
    let camera = cam.intrinsics(&cam_path)?;
    let rgb_dir = if root.join("rgb").is_dir() {
        root.join("rgb")
    } else {
        root.to_path_buf()
    };
    let images = list_files(&rgb_dir, &["png", "jpg", "jpeg"])?;
    if images.is_empty() {
        return Err(Error::missing(&rgb_dir, "no .png/.jpg images"));
    }
    let stems: Vec<String> = images
        .iter()
        .map(|p| {
            p.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        })
        .collect();
    let parsed: Option<Vec<f64>> = stems
        .iter()
        .map(|s| s.parse::<f64>().ok().filter(|t| t.is_finite()))
        .collect();
    let stamps: Vec<f64> = match parsed {
        Some(t) if t.windows(2).all(|w| w[0] < w[1]) => t,
        _ => (0..images.len()).map(|i| i as f64).collect(),
    };
    let gt_path = root.join("groundtruth.txt");
    let gt = if gt_path.is_file() {
        Some(Trajectory::read_tum(&gt_path)?)
    } else {
        None
    };
    let depth_dir = root.join("depth");
    let has_depth = depth_dir.is_dir();
    let specs = images
        .into_iter()
        .zip(stems.iter().zip(&stamps))
        .map(|(rgb, (stem, &t))| FrameSpec {
            timestamp: t,
            rgb,
            depth: has_depth.then(|| depth_dir.join(format!("{stem}.png"))),
            gt_pose: gt.as_ref().and_then(|g| {
                g.nearest(t, opts.max_dt)
                    .and_then(|k| g.poses.get(k).copied())
            }),
        })
        .collect();
    let loader = FrameLoader::new(
        camera,
        &cam_path,
        cam.depth_scale.unwrap_or(DEFAULT_DEPTH_SCALE),
        cam.prior_depth_scale.unwrap_or(DEFAULT_PRIOR_DEPTH_SCALE),
        root,
        opts,
    )?;
    stream(specs, loader, opts, Layout::Generic, root)
}
