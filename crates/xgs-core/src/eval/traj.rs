//! Trajectory error as evo computes it: timestamp association, Umeyama alignment (SE(3),
//! Sim(3) or none), the translation part of the absolute pose error (ATE) and the relative pose
//! error (RPE) between consecutive associated poses.
//!
//! Every step follows evo 1.38 (`evo.core.sync`, `geometry.umeyama_alignment`,
//! `metrics.APE/RPE`) operation by operation, so numbers agree with `evo_ape`/`evo_rpe` to
//! rounding; the tests pin that against evo's own output on the shared TUM trajectories.

use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use crate::io::trajectory::Trajectory;
use crate::se3::Pose;
use crate::{Error, Result};

/// evo's default `max_diff` for timestamp association, in seconds.
pub const DEFAULT_MAX_DIFF: f64 = 0.01;

/// How the estimate is aligned to the reference before errors are measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Alignment {
    /// Compare raw poses.
    None,
    /// Rigid Umeyama alignment (`evo -a`): RGB-D, stereo.
    Se3,
    /// Similarity Umeyama alignment (`evo -as`): monocular, scale unknown.
    Sim3,
}

impl std::str::FromStr for Alignment {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "none" => Ok(Alignment::None),
            "se3" => Ok(Alignment::Se3),
            "sim3" => Ok(Alignment::Sim3),
            other => Err(format!(
                "unknown alignment '{other}' (expected se3, sim3 or none)"
            )),
        }
    }
}

/// Index pairs of associated poses, in order of time.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Association {
    /// Indices into the reference.
    pub reference: Vec<usize>,
    /// Indices into the estimate, pairwise with `reference`.
    pub estimate: Vec<usize>,
}

impl Association {
    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.reference.len()
    }
    /// No pair associated.
    pub fn is_empty(&self) -> bool {
        self.reference.is_empty()
    }
}

/// evo's `matching_time_indices` for sorted stamps: for each stamp of `a`, the nearest stamp of
/// `b` within `max_diff` (ties go to the earlier one).
fn matching_time_indices(a: &[f64], b: &[f64], max_diff: f64) -> (Vec<usize>, Vec<usize>) {
    let (mut ia, mut ib) = (Vec::new(), Vec::new());
    let (Some(&b_first), Some(&b_last)) = (b.first(), b.last()) else {
        return (ia, ib);
    };
    for (i, &t) in a.iter().enumerate() {
        if t < b_first - max_diff || t > b_last + max_diff {
            continue;
        }
        // numpy searchsorted(side="right"): first index with b[j] > t.
        let j = b.partition_point(|&s| s <= t).min(b.len() - 1);
        let diff_ub = b[j] - t;
        let diff_lb = if j > 0 { t - b[j - 1] } else { f64::INFINITY };
        let best = if diff_ub <= max_diff && diff_ub < diff_lb {
            j
        } else if diff_lb <= max_diff && diff_lb <= diff_ub {
            j - 1
        } else {
            continue;
        };
        ia.push(i);
        ib.push(best);
    }
    (ia, ib)
}

/// Associates two trajectories by timestamp like evo's `associate_trajectories`: every pose of
/// the shorter trajectory is matched to the nearest pose of the longer one within `max_diff`
/// seconds. Each pose of the shorter one is used at most once; as in evo, two poses of the
/// shorter one may snap to the same pose of the longer one when it is denser than `2·max_diff`.
pub fn associate(reference: &Trajectory, estimate: &Trajectory, max_diff: f64) -> Association {
    let second_longer = estimate.len() > reference.len();
    if second_longer {
        let (r, e) = matching_time_indices(&reference.stamps, &estimate.stamps, max_diff);
        Association {
            reference: r,
            estimate: e,
        }
    } else {
        let (e, r) = matching_time_indices(&estimate.stamps, &reference.stamps, max_diff);
        Association {
            reference: r,
            estimate: e,
        }
    }
}

/// A similarity transform `x ↦ s·R·x + t` (scale 1 for SE(3)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sim3 {
    /// Rotation R.
    pub rotation: Matrix3<f64>,
    /// Translation t.
    pub translation: Vector3<f64>,
    /// Scale s (1 for SE(3)).
    pub scale: f64,
}

impl Sim3 {
    /// The identity transform.
    pub fn identity() -> Self {
        Sim3 {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
            scale: 1.0,
        }
    }

    /// Applies the transform to a camera-to-world pose the way evo's `align` does: scale the
    /// translation, then left-multiply by the rigid part.
    pub fn apply(&self, pose: &Pose) -> Pose {
        let rot = nalgebra::Rotation3::from_matrix_unchecked(self.rotation);
        let r = nalgebra::UnitQuaternion::from_rotation_matrix(&rot);
        let t = self.rotation * (self.scale * pose.translation.vector) + self.translation;
        Pose::from_parts(t.into(), r * pose.rotation)
    }
}

/// Umeyama's least-squares similarity mapping points `x` onto `y` (evo's
/// `umeyama_alignment(x, y, with_scale)`). `None` when the points are degenerate (fewer than
/// three, collinear, or non-finite).
pub fn umeyama(x: &[Vector3<f64>], y: &[Vector3<f64>], with_scale: bool) -> Option<Sim3> {
    let n = x.len();
    if n == 0 || n != y.len() {
        return None;
    }
    let nf = n as f64;
    let mean_x = x.iter().sum::<Vector3<f64>>() / nf;
    let mean_y = y.iter().sum::<Vector3<f64>>() / nf;
    let sigma_x = x.iter().map(|p| (p - mean_x).norm_squared()).sum::<f64>() / nf;
    let mut cov = Matrix3::zeros();
    for (px, py) in x.iter().zip(y) {
        cov += (py - mean_y) * (px - mean_x).transpose();
    }
    cov /= nf;
    if !cov.iter().all(|v| v.is_finite()) {
        return None;
    }
    let svd = nalgebra::linalg::SVD::new(cov, true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let d = svd.singular_values;
    if d.iter().filter(|&&s| s > f64::EPSILON).count() < 2 {
        return None;
    }
    let mut s = Matrix3::identity();
    if u.determinant() * v_t.determinant() < 0.0 {
        s[(2, 2)] = -1.0;
    }
    let rotation = u * s * v_t;
    let scale = if with_scale {
        if sigma_x.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        (d[0] * s[(0, 0)] + d[1] * s[(1, 1)] + d[2] * s[(2, 2)]) / sigma_x
    } else {
        1.0
    };
    let translation = mean_y - scale * (rotation * mean_x);
    Some(Sim3 {
        rotation,
        translation,
        scale,
    })
}

/// evo's statistics of an error vector (population `std`, numpy's `median`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Root mean square.
    pub rmse: f64,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// Population standard deviation.
    pub std: f64,
    /// Smallest error.
    pub min: f64,
    /// Largest error.
    pub max: f64,
    /// Sum of squared errors.
    pub sse: f64,
    /// Number of error samples.
    pub count: usize,
}

impl Stats {
    /// `None` for an empty vector.
    pub fn from_errors(errors: &[f64]) -> Option<Stats> {
        if errors.is_empty() {
            return None;
        }
        let n = errors.len() as f64;
        let sse: f64 = errors.iter().map(|e| e * e).sum();
        let mean = errors.iter().sum::<f64>() / n;
        let var = errors.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / n;
        let mut sorted = errors.to_vec();
        sorted.sort_by(f64::total_cmp);
        let mid = sorted.len() / 2;
        let median = if sorted.len() % 2 == 1 {
            sorted[mid]
        } else {
            0.5 * (sorted[mid - 1] + sorted[mid])
        };
        Some(Stats {
            rmse: (sse / n).sqrt(),
            mean,
            median,
            std: var.sqrt(),
            min: sorted[0],
            max: sorted[sorted.len() - 1],
            sse,
            count: errors.len(),
        })
    }
}

/// Everything one evaluation produces.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajEval {
    /// The alignment used.
    pub alignment: Alignment,
    /// The transform applied to the estimate (identity for [`Alignment::None`]).
    pub transform: Sim3,
    /// Number of associated pose pairs.
    pub matched: usize,
    /// Per associated pair: ‖t_ref − t_est,aligned‖ in metres.
    pub ate_errors: Vec<f64>,
    /// Absolute trajectory error (metres) over `ate_errors`.
    pub ate: Stats,
    /// Relative translation error between consecutive associated poses (metres); `None` with
    /// fewer than two pairs.
    pub rpe_trans: Option<Stats>,
    /// Relative rotation error between consecutive associated poses (degrees).
    pub rpe_rot_deg: Option<Stats>,
}

/// Rotation angle of a unit quaternion in radians, accurate for small angles too.
fn angle_of(q: &nalgebra::UnitQuaternion<f64>) -> f64 {
    2.0 * q.imag().norm().atan2(q.w.abs())
}

/// Associates, aligns and measures `estimate` against `reference`. Errors (as
/// [`Error::Invalid`] naming `est_name`) when nothing associates or the alignment is degenerate.
pub fn evaluate(
    reference: &Trajectory,
    estimate: &Trajectory,
    alignment: Alignment,
    max_diff: f64,
    est_name: &Path,
) -> Result<TrajEval> {
    if !(max_diff >= 0.0 && max_diff.is_finite()) {
        return Err(Error::Config(format!(
            "max_diff must be a finite value ≥ 0, got {max_diff}"
        )));
    }
    // Association is a binary search; the readers guarantee order, in-memory callers may not.
    for (t, name) in [(reference, "reference"), (estimate, "estimate")] {
        if t.stamps.len() != t.poses.len()
            || t.stamps
                .windows(2)
                .any(|w| w[0].partial_cmp(&w[1]).is_none_or(|o| o.is_gt()))
        {
            return Err(Error::invalid(
                est_name,
                format!("{name} trajectory: timestamps not sorted or not one per pose"),
            ));
        }
    }
    let assoc = associate(reference, estimate, max_diff);
    if assoc.is_empty() {
        return Err(Error::invalid(
            est_name,
            format!("no timestamps match the reference within {max_diff} s"),
        ));
    }
    let gt: Vec<Pose> = assoc
        .reference
        .iter()
        .map(|&i| reference.poses[i])
        .collect();
    let est: Vec<Pose> = assoc.estimate.iter().map(|&i| estimate.poses[i]).collect();
    let transform = match alignment {
        Alignment::None => Sim3::identity(),
        Alignment::Se3 | Alignment::Sim3 => {
            let x: Vec<_> = est.iter().map(|p| p.translation.vector).collect();
            let y: Vec<_> = gt.iter().map(|p| p.translation.vector).collect();
            umeyama(&x, &y, alignment == Alignment::Sim3).ok_or_else(|| {
                Error::invalid(
                    est_name,
                    format!(
                        "cannot align: {} associated positions are degenerate (need ≥ 3 not on a line)",
                        assoc.len()
                    ),
                )
            })?
        }
    };
    let est: Vec<Pose> = est.iter().map(|p| transform.apply(p)).collect();
    let ate_errors: Vec<f64> = gt
        .iter()
        .zip(&est)
        .map(|(g, e)| (e.translation.vector - g.translation.vector).norm())
        .collect();
    let ate = Stats::from_errors(&ate_errors)
        .ok_or_else(|| Error::invalid(est_name, "no associated poses"))?;
    let (mut rpe_t, mut rpe_r) = (Vec::new(), Vec::new());
    for k in 1..gt.len() {
        let q_rel = gt[k - 1].inverse() * gt[k];
        let p_rel = est[k - 1].inverse() * est[k];
        let e = q_rel.inverse() * p_rel;
        rpe_t.push(e.translation.vector.norm());
        rpe_r.push(angle_of(&e.rotation).to_degrees());
    }
    Ok(TrajEval {
        alignment,
        transform,
        matched: assoc.len(),
        ate_errors,
        ate,
        rpe_trans: Stats::from_errors(&rpe_t),
        rpe_rot_deg: Stats::from_errors(&rpe_r),
    })
}

/// Reads a TUM trajectory for evaluation. Unlike [`Trajectory::read_tum`] it accepts repeated
/// timestamps, because evo does and the public ground truths have some (fr2/desk repeats
/// 1311868229.5760); decreasing timestamps are still an error.
pub fn read_tum_for_eval(path: &Path) -> Result<Trajectory> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut traj = Trajectory::default();
    // Each data line goes through the strict parser on its own, so syntax checks stay in one
    // place; only the ordering rule is relaxed here.
    for (lineno, line) in text.lines().enumerate() {
        let trimmed = line.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        let one = Trajectory::parse_tum(trimmed, path).map_err(|e| match e {
            Error::Corrupt { at, detail } => Error::Corrupt {
                at,
                detail: detail.replacen("line 1", &format!("line {}", lineno + 1), 1),
            },
            Error::Invalid { at, detail } => Error::Invalid {
                at,
                detail: detail.replacen("line 1", &format!("line {}", lineno + 1), 1),
            },
            other => other,
        })?;
        let (t, pose) = (one.stamps[0], one.poses[0]);
        if let Some(&last) = traj.stamps.last()
            && t < last
        {
            return Err(Error::invalid(
                path,
                format!("line {}: timestamp {t} before {last}", lineno + 1),
            ));
        }
        traj.stamps.push(t);
        traj.poses.push(pose);
    }
    if traj.is_empty() {
        return Err(Error::invalid(path, "no poses"));
    }
    Ok(traj)
}

/// Reads two TUM files and evaluates; errors name the file at fault.
pub fn evaluate_files(
    gt: &Path,
    est: &Path,
    alignment: Alignment,
    max_diff: f64,
) -> Result<TrajEval> {
    let reference = read_tum_for_eval(gt)?;
    let estimate = read_tum_for_eval(est)?;
    evaluate(&reference, &estimate, alignment, max_diff, est)
}

#[cfg(test)]
#[path = "traj_tests.rs"]
mod tests;
