//! The names of a run folder's files and the readers of the plain-text ones: what a run writes
//! (`outputs`), resumes from (`checkpoint`) and shows (`view_source`) agree on here, so the
//! writer and the readers need not know each other.

use std::fmt::Write as _;
use std::path::Path;

use super::metrics::Metrics;
use crate::se3::Pose;
use crate::{Error, Result};

/// Every frame's pose (TUM format).
pub const TRAJECTORY_NAME: &str = "trajectory.txt";
/// The keyframes: `frame stamp tx ty tz qx qy qz qw` per line.
pub const KEYFRAMES_NAME: &str = "keyframes.txt";
/// [`Metrics`] as JSON.
pub const METRICS_NAME: &str = "metrics.json";
/// The self-contained HTML report.
pub const REPORT_NAME: &str = "report.html";

/// One line of `keyframes.txt`.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyframeRecord {
    /// Position of the frame in the stream.
    pub frame: usize,
    /// Timestamp (seconds).
    pub stamp: f64,
    /// Camera-to-world.
    pub pose: Pose,
}

/// `keyframes.txt`: `frame timestamp tx ty tz qx qy qz qw` per line.
pub fn keyframes_to_string(kfs: &[KeyframeRecord]) -> String {
    let mut s = String::from("# frame timestamp tx ty tz qx qy qz qw\n");
    for k in kfs {
        let t = k.pose.translation.vector;
        let q = k.pose.rotation.quaternion();
        let _ = writeln!(
            s,
            "{} {:.6} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9}",
            k.frame, k.stamp, t.x, t.y, t.z, q.i, q.j, q.k, q.w
        );
    }
    s
}

/// Reads `keyframes.txt` back.
pub fn read_keyframes(path: &Path) -> Result<Vec<KeyframeRecord>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let bad = |what: &str| Error::corrupt(path, format!("line {}: {what}", n + 1));
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != 9 {
            return Err(bad(&format!("{} fields, expected 9", f.len())));
        }
        let frame: usize = f[0]
            .parse()
            .map_err(|_| bad("frame index is not an integer"))?;
        let mut v = [0.0f64; 8];
        for (x, s) in v.iter_mut().zip(&f[1..]) {
            *x = s
                .parse()
                .map_err(|_| bad(&format!("'{s}' is not a number")))?;
            if !x.is_finite() {
                return Err(bad(&format!("'{s}' is not finite")));
            }
        }
        let q = nalgebra::Quaternion::new(v[7], v[4], v[5], v[6]);
        if q.norm().is_nan() || q.norm() <= 1e-6 {
            return Err(bad("zero quaternion"));
        }
        out.push(KeyframeRecord {
            frame,
            stamp: v[0],
            pose: Pose::from_parts(
                nalgebra::Translation3::new(v[1], v[2], v[3]),
                nalgebra::UnitQuaternion::from_quaternion(q),
            ),
        });
    }
    Ok(out)
}

/// Reads `metrics.json` back.
pub fn read_metrics(path: &Path) -> Result<Metrics> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| Error::corrupt(path, e.to_string()))
}
