//! TUM trajectory files: one `timestamp tx ty tz qx qy qz qw` per line (camera-to-world),
//! `#` comments. Quaternions are converted from the file's xyzw at this boundary.

use std::path::Path;

use nalgebra::{Quaternion, Translation3, UnitQuaternion};

use crate::io::write_atomic;
use crate::se3::Pose;
use crate::{Error, Result};

/// A timestamped trajectory, sorted by time.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// Timestamps (seconds), one per pose.
    pub stamps: Vec<f64>,
    /// Camera-to-world poses.
    pub poses: Vec<Pose>,
}

impl Trajectory {
    /// Number of poses.
    pub fn len(&self) -> usize {
        self.stamps.len()
    }
    /// No pose.
    pub fn is_empty(&self) -> bool {
        self.stamps.is_empty()
    }

    /// Reads a TUM trajectory file.
    pub fn read_tum(path: &Path) -> Result<Trajectory> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse_tum(&text, path)
    }

    /// Parses TUM trajectory text; `path` only names the source in errors.
    pub fn parse_tum(text: &str, path: &Path) -> Result<Trajectory> {
        let mut traj = Trajectory::default();
        for (lineno, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let vals: Vec<f64> = line
                .split(|c: char| c.is_whitespace() || c == ',')
                .filter(|t| !t.is_empty())
                .map(|t| t.parse::<f64>())
                .collect::<std::result::Result<_, _>>()
                .map_err(|e| Error::corrupt(path, format!("line {}: {e}", lineno + 1)))?;
            if vals.len() != 8 {
                return Err(Error::corrupt(
                    path,
                    format!(
                        "line {}: expected 8 numbers (t tx ty tz qx qy qz qw), found {}",
                        lineno + 1,
                        vals.len()
                    ),
                ));
            }
            if vals.iter().any(|v| !v.is_finite()) {
                return Err(Error::invalid(
                    path,
                    format!("line {}: non-finite value", lineno + 1),
                ));
            }
            let q = Quaternion::new(vals[7], vals[4], vals[5], vals[6]);
            let norm = q.norm();
            if norm.is_nan() || norm <= 1e-6 {
                return Err(Error::invalid(
                    path,
                    format!("line {}: zero quaternion", lineno + 1),
                ));
            }
            if let Some(&last) = traj.stamps.last()
                && vals[0] <= last
            {
                return Err(Error::invalid(
                    path,
                    format!(
                        "line {}: timestamp {} not after {}",
                        lineno + 1,
                        vals[0],
                        last
                    ),
                ));
            }
            traj.stamps.push(vals[0]);
            traj.poses.push(Pose::from_parts(
                Translation3::new(vals[1], vals[2], vals[3]),
                UnitQuaternion::from_quaternion(q),
            ));
        }
        if traj.is_empty() {
            return Err(Error::invalid(path, "no poses"));
        }
        Ok(traj)
    }

    /// TUM text, with full precision.
    pub fn to_tum_string(&self) -> String {
        let mut s = String::from("# timestamp tx ty tz qx qy qz qw\n");
        for (t, p) in self.stamps.iter().zip(&self.poses) {
            let tr = p.translation.vector;
            let q = p.rotation.quaternion();
            s.push_str(&format!(
                "{t:.6} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9}\n",
                tr.x, tr.y, tr.z, q.i, q.j, q.k, q.w
            ));
        }
        s
    }

    /// Writes atomically (temporary file, then rename).
    pub fn write_tum(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_tum_string().as_bytes())
    }

    /// Index of the pose nearest in time to `t`, if within `max_dt` seconds.
    pub fn nearest(&self, t: f64, max_dt: f64) -> Option<usize> {
        let i = self.stamps.partition_point(|&s| s < t);
        let mut best: Option<(usize, f64)> = None;
        for j in [i.wrapping_sub(1), i] {
            if let Some(&s) = self.stamps.get(j) {
                let d = (s - t).abs();
                if d <= max_dt && best.is_none_or(|(_, bd)| d < bd) {
                    best = Some((j, d));
                }
            }
        }
        best.map(|(j, _)| j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_errors() {
        let p = Path::new("t.txt");
        let t = Trajectory::parse_tum(
            "# c\n1.0 1 2 3 0 0 0 1\n2.0 0 0 0 0 0.7071068 0 0.7071068\n",
            p,
        )
        .unwrap();
        assert_eq!(t.len(), 2);
        let back = Trajectory::parse_tum(&t.to_tum_string(), p).unwrap();
        assert!((back.poses[1].rotation.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!(t.nearest(1.9, 0.2), Some(1));
        assert_eq!(t.nearest(5.0, 0.2), None);
        for bad in [
            "",
            "1 2 3\n",
            "1 0 0 0 0 0 0 nan\n",
            "2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n",
            "1 0 0 0 0 0 0 0\n",
        ] {
            let e = Trajectory::parse_tum(bad, p).unwrap_err();
            assert!(e.to_string().starts_with("t.txt"), "{e}");
        }
    }
}
