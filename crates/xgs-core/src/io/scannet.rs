//! ScanNet exports (the `SensReader` output): `color/N.jpg`, `depth/N.png` (16-bit mm),
//! `intrinsic/intrinsic_color.txt` (4×4), `pose/N.txt` (4×4 camera-to-world; a matrix of `-inf`
//! marks a frame without tracking → `gt_pose` is `None`).
//!
//! ScanNet's depth (640×480) is smaller than its colour (1296×968). We RESIZE RGB TO THE DEPTH
//! SIZE (bilinear, area-aligned) and scale the colour intrinsics to match, rather than blowing
//! depth up: SLAM runs at depth resolution anyway and depth must never be interpolated.
//! `camera.toml`, when present, replaces `intrinsic_color.txt` (it describes the colour images
//! as stored). Timestamps are the frame numbers N.

use std::path::{Path, PathBuf};

use crate::camera::Intrinsics;
use crate::io::Layout;
use crate::io::camera_toml::{CameraToml, FILE_NAME as CAMERA_TOML};
use crate::io::images::dimensions;
use crate::io::loader::{FrameLoader, FrameSpec, list_files, stream};
use crate::io::matrix::{pose_from_matrix, read_matrix4};
use crate::io::options::OpenOptions;
use crate::io::prefetch::Streamed;
use crate::io::prior::DEFAULT_PRIOR_DEPTH_SCALE;
use crate::se3::Pose;
use crate::{Error, Result};

/// ScanNet depth PNG units per metre.
pub const DEPTH_SCALE: f64 = 1000.0;

/// Reads one pose file; all-non-finite (ScanNet's `-inf` rows) means "no pose".
pub fn read_pose(path: &Path) -> Result<Option<Pose>> {
    let m = read_matrix4(path)?;
    if m.iter().any(|v| v.is_infinite() || v.is_nan()) {
        return Ok(None);
    }
    pose_from_matrix(&m, path, "pose").map(Some)
}

/// Opens a ScanNet export folder.
pub fn open(root: &Path, opts: &OpenOptions) -> Result<Streamed> {
    opts.validate()?;
    let color = root.join("color");
    let mut frames: Vec<(u64, PathBuf)> = list_files(&color, &["jpg", "jpeg", "png"])?
        .into_iter()
        .filter_map(|p| {
            let n = p.file_stem()?.to_str()?.parse::<u64>().ok()?;
            Some((n, p))
        })
        .collect();
    frames.sort_by_key(|f| f.0);
    let Some((_, first)) = frames.first() else {
        return Err(Error::missing(&color, "no N.jpg colour images"));
    };

    let (color_k, cam_src, scale, prior_scale) = match CameraToml::find(root)? {
        Some(c) => {
            let p = root.join(CAMERA_TOML);
            (
                c.intrinsics(&p)?,
                p,
                c.depth_scale.unwrap_or(DEPTH_SCALE),
                c.prior_depth_scale.unwrap_or(DEFAULT_PRIOR_DEPTH_SCALE),
            )
        }
        None => {
            let p = root.join("intrinsic").join("intrinsic_color.txt");
            let m = read_matrix4(&p)?;
            let (w, h) = dimensions(first)?;
            let k = Intrinsics {
                fx: m[(0, 0)],
                fy: m[(1, 1)],
                cx: m[(0, 2)],
                cy: m[(1, 2)],
                width: w,
                height: h,
                distortion: None,
            };
            k.validate(&p)?;
            (k, p, DEPTH_SCALE, DEFAULT_PRIOR_DEPTH_SCALE)
        }
    };

    let depth_dir = root.join("depth");
    let has_depth = depth_dir.is_dir();
    let pose_dir = root.join("pose");
    let has_pose = pose_dir.is_dir();
    let camera = if has_depth {
        let n = frames.first().map(|f| f.0).unwrap_or_default();
        let (dw, dh) = dimensions(&depth_dir.join(format!("{n}.png")))?;
        color_k.scaled_to(dw, dh)
    } else {
        color_k
    };
    let mut specs = Vec::with_capacity(frames.len());
    for (n, rgb) in frames {
        let gt_pose = if has_pose {
            read_pose(&pose_dir.join(format!("{n}.txt")))?
        } else {
            None
        };
        specs.push(FrameSpec {
            timestamp: n as f64,
            rgb,
            depth: has_depth.then(|| depth_dir.join(format!("{n}.png"))),
            gt_pose,
        });
    }
    let loader = FrameLoader::new(camera, &cam_src, scale, prior_scale, root, opts)?;
    let loader = if camera != color_k {
        loader.with_rgb_resize((color_k.width, color_k.height))
    } else {
        loader
    };
    stream(specs, loader, opts, Layout::ScanNet, root)
}
