//! TUM RGB-D sequences: `rgb.txt`, `depth.txt` (`timestamp filename` lines, `#` comments),
//! optional `groundtruth.txt` (TUM trajectory), 16-bit depth PNGs at 5000 units per metre.
//!
//! Association follows TUM's `associate.py`: every (RGB, depth) pair closer than `max_dt`
//! (default 0.02 s) is a candidate, and pairs are taken greedily by increasing time difference,
//! each image used at most once. RGB frames left without depth are DROPPED (as associate.py
//! does, so our frame set is the one TUM's tools evaluate). Ground truth is attached by nearest
//! timestamp within `max_dt`, else `gt_pose` is `None`.
//!
//! Intrinsics: `camera.toml` in the sequence root wins; otherwise the folder name picks TUM's
//! published calibration ("freiburg1"/"fr1", fr2, fr3; fr3 images are already undistorted).

use std::path::{Path, PathBuf};

use crate::camera::Intrinsics;
use crate::io::Layout;
use crate::io::camera_toml::CameraToml;
use crate::io::loader::{FrameLoader, FrameSpec, stream};
use crate::io::options::OpenOptions;
use crate::io::prefetch::Streamed;
use crate::io::prior::DEFAULT_PRIOR_DEPTH_SCALE;
use crate::io::trajectory::Trajectory;
use crate::{Error, Result};

/// TUM depth PNG units per metre.
pub const DEPTH_SCALE: f64 = 5000.0;

/// TUM's published calibration of the Freiburg 1 Kinect's RGB camera.
pub const FR1: Intrinsics = Intrinsics {
    fx: 517.306,
    fy: 516.469,
    cx: 318.643,
    cy: 255.314,
    width: 640,
    height: 480,
    distortion: Some([0.2624, -0.9531, -0.0054, 0.0026, 1.1633]),
};

/// Freiburg 2.
pub const FR2: Intrinsics = Intrinsics {
    fx: 520.908620,
    fy: 521.007327,
    cx: 325.141442,
    cy: 249.701764,
    width: 640,
    height: 480,
    distortion: Some([0.231222, -0.784899, -0.003257, -0.000105, 0.917205]),
};

/// Freiburg 3 (the published images are already undistorted).
pub const FR3: Intrinsics = Intrinsics {
    fx: 535.4,
    fy: 539.2,
    cx: 320.1,
    cy: 247.6,
    width: 640,
    height: 480,
    distortion: None,
};

/// TUM's calibration for a sequence folder name, if the name says which Kinect.
pub fn intrinsics_for_name(name: &str) -> Option<Intrinsics> {
    let n = name.to_ascii_lowercase();
    [("1", FR1), ("2", FR2), ("3", FR3)]
        .into_iter()
        .find(|(d, _)| n.contains(&format!("freiburg{d}")) || n.contains(&format!("fr{d}")))
        .map(|(_, k)| k)
}

/// Parses `rgb.txt` / `depth.txt`: `timestamp filename` per line, `#` comments and blank lines
/// skipped. Timestamps must be finite and strictly increasing; an empty list is invalid.
pub fn parse_list(text: &str, path: &Path) -> Result<Vec<(f64, String)>> {
    let mut out: Vec<(f64, String)> = Vec::new();
    for (lineno, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut fields = line.split_whitespace();
        let (Some(ts), Some(name), None) = (fields.next(), fields.next(), fields.next()) else {
            return Err(Error::corrupt(
                path,
                format!("line {}: expected 'timestamp filename'", lineno + 1),
            ));
        };
        let t: f64 = ts.parse().map_err(|e| {
            Error::corrupt(path, format!("line {}: timestamp '{ts}': {e}", lineno + 1))
        })?;
        if !t.is_finite() {
            return Err(Error::invalid(
                path,
                format!("line {}: non-finite timestamp", lineno + 1),
            ));
        }
        if let Some((last, _)) = out.last()
            && t <= *last
        {
            return Err(Error::invalid(
                path,
                format!(
                    "line {}: timestamp {t} not after {last} (unsorted)",
                    lineno + 1
                ),
            ));
        }
        out.push((t, name.to_string()));
    }
    if out.is_empty() {
        return Err(Error::invalid(path, "empty list"));
    }
    Ok(out)
}

fn read_list(path: &Path) -> Result<Vec<(f64, String)>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_list(&text, path)
}

/// TUM `associate.py` matching of two sorted stamp lists: pairs `(i, j)` with
/// `|a[i] − b[j]| < max_dt`, chosen greedily by increasing difference, each index used once,
/// returned sorted by `i`.
pub fn associate(a: &[f64], b: &[f64], max_dt: f64) -> Vec<(usize, usize)> {
    let mut cands: Vec<(f64, usize, usize)> = Vec::new();
    for (i, &ta) in a.iter().enumerate() {
        let lo = b.partition_point(|&tb| tb < ta - max_dt);
        for (j, &tb) in b.iter().enumerate().skip(lo) {
            if tb > ta + max_dt {
                break;
            }
            let d = (tb - ta).abs();
            if d < max_dt {
                cands.push((d, i, j));
            }
        }
    }
    cands.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let (mut used_a, mut used_b) = (vec![false; a.len()], vec![false; b.len()]);
    let mut out = Vec::new();
    for (_, i, j) in cands {
        if let (Some(ua), Some(ub)) = (used_a.get(i).copied(), used_b.get(j).copied())
            && !ua
            && !ub
        {
            used_a[i] = true;
            used_b[j] = true;
            out.push((i, j));
        }
    }
    out.sort_unstable();
    out
}

/// The camera of a TUM folder, where it came from, and its depth / prior depth scales.
fn camera_for(root: &Path) -> Result<(Intrinsics, PathBuf, f64, f64)> {
    if let Some(c) = CameraToml::find(root)? {
        let path = root.join(crate::io::camera_toml::FILE_NAME);
        let k = c.intrinsics(&path)?;
        return Ok((
            k,
            path,
            c.depth_scale.unwrap_or(DEPTH_SCALE),
            c.prior_depth_scale.unwrap_or(DEFAULT_PRIOR_DEPTH_SCALE),
        ));
    }
    let canonical = std::fs::canonicalize(root).unwrap_or_else(|_| root.to_path_buf());
    let name = canonical
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    match intrinsics_for_name(&name) {
        Some(k) => Ok((
            k,
            root.to_path_buf(),
            DEPTH_SCALE,
            DEFAULT_PRIOR_DEPTH_SCALE,
        )),
        None => Err(Error::invalid(
            root,
            format!(
                "cannot tell the TUM camera: folder name '{name}' has no freiburg1/2/3 (or fr1/2/3) and there is no camera.toml"
            ),
        )),
    }
}

/// Opens a TUM RGB-D sequence folder.
pub fn open(root: &Path, opts: &OpenOptions) -> Result<Streamed> {
    opts.validate()?;
    let rgb = read_list(&root.join("rgb.txt"))?;
    let depth_list = root.join("depth.txt");
    let depth = read_list(&depth_list)?;
    let gt_path = root.join("groundtruth.txt");
    let gt = if gt_path.is_file() {
        Some(Trajectory::read_tum(&gt_path)?)
    } else {
        None
    };
    let (camera, cam_src, depth_scale, prior_scale) = camera_for(root)?;

    let rgb_t: Vec<f64> = rgb.iter().map(|(t, _)| *t).collect();
    let depth_t: Vec<f64> = depth.iter().map(|(t, _)| *t).collect();
    let pairs = associate(&rgb_t, &depth_t, opts.max_dt);
    if pairs.is_empty() {
        return Err(Error::invalid(
            &depth_list,
            format!(
                "no depth image within {} s of any of the {} RGB images",
                opts.max_dt,
                rgb.len()
            ),
        ));
    }
    let specs = pairs
        .into_iter()
        .filter_map(|(i, j)| {
            let (t, rgb_name) = rgb.get(i)?;
            let (_, depth_name) = depth.get(j)?;
            let gt_pose = gt.as_ref().and_then(|g| {
                g.nearest(*t, opts.max_dt)
                    .and_then(|k| g.poses.get(k).copied())
            });
            Some(FrameSpec {
                timestamp: *t,
                rgb: root.join(rgb_name),
                depth: Some(root.join(depth_name)),
                gt_pose,
            })
        })
        .collect();
    let loader = FrameLoader::new(camera, &cam_src, depth_scale, prior_scale, root, opts)?;
    stream(specs, loader, opts, Layout::Tum, root)
}

#[cfg(test)]
#[path = "tum_tests.rs"]
mod tests;
