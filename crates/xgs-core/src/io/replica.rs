//! Replica in the NICE-SLAM layout: `results/frame%06d.jpg`, `results/depth%06d.png` (16-bit,
//! 6553.5 units per metre), `traj.txt` (one row-major 4×4 camera-to-world matrix per line,
//! OpenCV camera axes, one line per frame) and `cam_params.json`
//! (`{"camera": {"w", "h", "fx", "fy", "cx", "cy", "scale"}}`), looked for in the sequence folder
//! and then its parent (NICE-SLAM ships one for all scenes). `camera.toml` wins over both; with
//! neither, NICE-SLAM's Replica camera (1200×680, f = 600, c = (599.5, 339.5)) is used.
//!
//! Replica has no timestamps: a frame's timestamp is its frame number.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::camera::Intrinsics;
use crate::io::Layout;
use crate::io::camera_toml::{CameraToml, FILE_NAME as CAMERA_TOML};
use crate::io::loader::{FrameLoader, FrameSpec, list_files, stream};
use crate::io::matrix::{parse_matrix4, pose_from_matrix};
use crate::io::options::OpenOptions;
use crate::io::prefetch::Streamed;
use crate::io::prior::DEFAULT_PRIOR_DEPTH_SCALE;
use crate::se3::Pose;
use crate::{Error, Result};

/// NICE-SLAM's Replica depth units per metre.
pub const DEPTH_SCALE: f64 = 6553.5;

/// NICE-SLAM's Replica camera, used when the sequence carries no camera description.
pub const DEFAULT_CAMERA: Intrinsics = Intrinsics {
    fx: 600.0,
    fy: 600.0,
    cx: 599.5,
    cy: 339.5,
    width: 1200,
    height: 680,
    distortion: None,
};

#[derive(Deserialize)]
struct CamParamsFile {
    camera: CamParams,
}

#[derive(Deserialize)]
struct CamParams {
    w: u32,
    h: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    #[serde(default)]
    scale: Option<f64>,
}

/// Reads a NICE-SLAM `cam_params.json`: the camera and its depth scale.
pub fn read_cam_params(path: &Path) -> Result<(Intrinsics, Option<f64>)> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let f: CamParamsFile =
        serde_json::from_str(&text).map_err(|e| Error::corrupt(path, e.to_string()))?;
    let c = f.camera;
    let k = Intrinsics {
        fx: c.fx,
        fy: c.fy,
        cx: c.cx,
        cy: c.cy,
        width: c.w,
        height: c.h,
        distortion: None,
    };
    k.validate(path)?;
    if let Some(s) = c.scale
        && !(s.is_finite() && s > 0.0)
    {
        return Err(Error::invalid(
            path,
            format!("scale {s} (must be positive)"),
        ));
    }
    Ok((k, c.scale))
}

/// Parses `traj.txt`: one 4×4 matrix per non-empty line.
pub fn parse_traj(text: &str, path: &Path) -> Result<Vec<Pose>> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            let what = format!("line {}", i + 1);
            pose_from_matrix(&parse_matrix4(l, path, &what)?, path, &what)
        })
        .collect()
}

/// Opens a NICE-SLAM Replica sequence folder.
pub fn open(root: &Path, opts: &OpenOptions) -> Result<Streamed> {
    opts.validate()?;
    let results = root.join("results");
    let mut frames: Vec<(u64, String, PathBuf)> = Vec::new();
    for p in list_files(&results, &["jpg", "jpeg", "png"])? {
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let Some(digits) = name.strip_prefix("frame").and_then(|r| r.split('.').next()) else {
            continue;
        };
        if let Ok(n) = digits.parse::<u64>() {
            frames.push((n, digits.to_string(), p));
        }
    }
    frames.sort_by_key(|f| f.0);
    if frames.is_empty() {
        return Err(Error::missing(&results, "no frame%06d.jpg images"));
    }
    let traj_path = root.join("traj.txt");
    let text = std::fs::read_to_string(&traj_path).map_err(|e| Error::io(&traj_path, e))?;
    let poses = parse_traj(&text, &traj_path)?;
    if poses.len() != frames.len() {
        return Err(Error::mismatch(
            &traj_path,
            format!(
                "{} poses for {} frames in {}",
                poses.len(),
                frames.len(),
                results.display()
            ),
        ));
    }

    let toml = CameraToml::find(root)?;
    let (camera, cam_src, scale, prior_scale) = if let Some(c) = toml {
        let p = root.join(CAMERA_TOML);
        (
            c.intrinsics(&p)?,
            p,
            c.depth_scale.unwrap_or(DEPTH_SCALE),
            c.prior_depth_scale.unwrap_or(DEFAULT_PRIOR_DEPTH_SCALE),
        )
    } else {
        let here = root.join("cam_params.json");
        let parent = root.parent().map(|p| p.join("cam_params.json"));
        match [Some(here), parent]
            .into_iter()
            .flatten()
            .find(|p| p.is_file())
        {
            Some(p) => {
                let (k, s) = read_cam_params(&p)?;
                (k, p, s.unwrap_or(DEPTH_SCALE), DEFAULT_PRIOR_DEPTH_SCALE)
            }
            None => (
                DEFAULT_CAMERA,
                root.to_path_buf(),
                DEPTH_SCALE,
                DEFAULT_PRIOR_DEPTH_SCALE,
            ),
        }
    };
    let specs = frames
        .into_iter()
        .zip(poses)
        .map(|((n, digits, rgb), pose)| FrameSpec {
            timestamp: n as f64,
            rgb,
            depth: Some(results.join(format!("depth{digits}.png"))),
            gt_pose: Some(pose),
        })
        .collect();
    let loader = FrameLoader::new(camera, &cam_src, scale, prior_scale, root, opts)?;
    stream(specs, loader, opts, Layout::Replica, root)
}
