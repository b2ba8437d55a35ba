//! The files a run leaves in its output folder: `trajectory.txt` (TUM, every frame),
//! `keyframes.txt`, `metrics.json` and `report.html`, a self-contained page with the
//! trajectory plot, the metrics and timing tables and the keyframe renders.
//!
//! Everything is written atomically, so a killed run leaves either the old file or the new
//! one. ATE is computed here (SE(3) Umeyama alignment, as `evo_ape -a`) when ground truth is
//! given, so every caller reports it the same way.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::write_atomic;
use crate::eval::traj::{Alignment, DEFAULT_MAX_DIFF, evaluate};
use crate::io::trajectory::Trajectory;
use crate::se3::Pose;
use crate::{Error, Result};

pub const TRAJECTORY_NAME: &str = "trajectory.txt";
pub const KEYFRAMES_NAME: &str = "keyframes.txt";
pub const METRICS_NAME: &str = "metrics.json";
pub const REPORT_NAME: &str = "report.html";

/// The per-component timers of the paper's Table 3, in the order the report lists them.
pub const COMPONENTS: [&str; 6] = [
    "tracking_fwd",
    "tracking_bwd",
    "mapping_fwd",
    "mapping_bwd",
    "insertion",
    "pruning",
];

/// Accumulated time of one component.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ComponentTime {
    pub total_ms: f64,
    pub calls: u64,
}

/// `metrics.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// ATE RMSE in metres after SE(3) alignment; `None` without ground truth.
    pub ate_rmse_m: Option<f64>,
    /// Mean PSNR (dB) / SSIM over keyframes (PSNR: over the finite values, see `psnr_exact`).
    pub psnr: Option<f64>,
    pub ssim: Option<f64>,
    /// ATE RMSE in metres after Sim(3) alignment (`evo -as`), for RGB-only runs whose scale is
    /// unobservable; `None` in the other modes.
    #[serde(default)]
    pub ate_sim3_m: Option<f64>,
    /// Keyframes rendered exactly (PSNR +∞), left out of `psnr`'s mean and counted here.
    #[serde(default)]
    pub psnr_exact: usize,
    /// MonoGS's protocol: after the run, every non-keyframe rendered at its estimated pose
    /// against its image, exposure-compensated; mean PSNR (finite values) / SSIM.
    #[serde(default)]
    pub nonkeyframe_psnr: Option<f64>,
    #[serde(default)]
    pub nonkeyframe_ssim: Option<f64>,
    /// Non-keyframes those two average over, and how many of them rendered exactly.
    #[serde(default)]
    pub nonkeyframes_evaluated: usize,
    #[serde(default)]
    pub nonkeyframe_psnr_exact: usize,
    pub fps: f64,
    pub frames: usize,
    pub keyframes: usize,
    pub gaussians: usize,
    /// Tracking iterations over every tracked frame (the first frame is not tracked).
    #[serde(default)]
    pub tracking_iterations: u64,
    /// Frames where tracking was lost and the pose fell back to the prior/velocity model.
    pub lost_frames: Vec<usize>,
    /// Per component (see [`COMPONENTS`]; others may be added).
    pub timings_ms: BTreeMap<String, ComponentTime>,
    /// GPU adapter the run used, for the report.
    #[serde(default)]
    pub device: Option<String>,
    /// What a reader of the numbers must know (e.g. "prior: SIMULATED from sensor depth").
    #[serde(default)]
    pub notes: Vec<String>,
    /// The run was stopped early (Ctrl-C): these are the frames so far, without the final
    /// colour refinement, and `checkpoint/` is kept for `--resume`.
    #[serde(default)]
    pub partial: bool,
    /// Wall seconds of each phase of the run (see `perceiver::status::Phase`), in run order.
    #[serde(default)]
    pub phases_s: Vec<(String, f64)>,
    /// What was run, when and by which xgs (for the report).
    #[serde(default)]
    pub run: Option<RunInfo>,
    /// Mean IoU of the argmax class of decoded rendered features against ground-truth classes
    /// on frames that are not keyframes (runs with semantic inputs and known classes).
    #[serde(default)]
    pub semantic_miou: Option<f64>,
}

/// What a run was: the report's header.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The sequence as given (folder or file).
    pub sequence: String,
    /// The command line that started the run.
    pub command_line: String,
    /// Start of the run, UTC, `YYYY-MM-DD HH:MM:SS`.
    pub date_utc: String,
    /// `xgs <version>`.
    pub xgs_version: String,
    /// The configuration in effect (TOML).
    pub config_toml: String,
}

/// `now` as `YYYY-MM-DD HH:MM:SS` (UTC; civil-from-days, Howard Hinnant's algorithm).
pub fn utc_string(now: std::time::SystemTime) -> String {
    let secs = now
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

impl Metrics {
    /// Adds one timed call of `component`.
    pub fn add_time(&mut self, component: &str, ms: f64) {
        let t = self.timings_ms.entry(component.to_string()).or_default();
        t.total_ms += ms;
        t.calls += 1;
    }

    /// Non-finite numbers do not survive JSON (they become `null`); store them as absent/0.
    pub fn sanitized(&self) -> Metrics {
        let opt = |v: Option<f64>| v.filter(|x| x.is_finite());
        let mut m = self.clone();
        m.ate_rmse_m = opt(m.ate_rmse_m);
        m.psnr = opt(m.psnr);
        m.ssim = opt(m.ssim);
        m.ate_sim3_m = opt(m.ate_sim3_m);
        m.nonkeyframe_psnr = opt(m.nonkeyframe_psnr);
        m.nonkeyframe_ssim = opt(m.nonkeyframe_ssim);
        if !m.fps.is_finite() {
            m.fps = 0.0;
        }
        for t in m.timings_ms.values_mut() {
            if !t.total_ms.is_finite() {
                t.total_ms = 0.0;
            }
        }
        m
    }
}

/// One line of `keyframes.txt`.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyframeRecord {
    pub frame: usize,
    pub stamp: f64,
    /// Camera-to-world.
    pub pose: Pose,
}

/// What [`write_outputs`] writes.
#[derive(Clone, Debug, Default)]
pub struct RunOutputs {
    /// Every frame, camera-to-world.
    pub trajectory: Trajectory,
    pub keyframes: Vec<KeyframeRecord>,
    pub ground_truth: Option<Trajectory>,
    pub metrics: Metrics,
    /// Render images (GT | render | depth) relative to the output folder, e.g. `renders/kf_0012.png`.
    pub renders: Vec<PathBuf>,
    /// The depth panel's colour range (metres) of each render, when it had valid depth.
    pub render_depth_m: Vec<Option<(f32, f32)>>,
    /// Also report the Sim(3)-aligned ATE (`ate_sim3_m`): monocular runs, scale unknown.
    pub sim3: bool,
}

/// ATE RMSE (metres) of `est` against `gt`, SE(3)-aligned, evo's association tolerance.
pub fn ate_rmse(gt: &Trajectory, est: &Trajectory) -> Result<f64> {
    evaluate(
        gt,
        est,
        Alignment::Se3,
        DEFAULT_MAX_DIFF,
        Path::new(TRAJECTORY_NAME),
    )
    .map(|e| e.ate.rmse)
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

/// Writes all outputs into `dir` (created if missing). With ground truth, `ate_rmse_m` is
/// computed here (left `None` when the timestamps do not associate); the metrics written
/// are returned.
pub fn write_outputs(dir: &Path, out: &RunOutputs) -> Result<Metrics> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut metrics = out.metrics.sanitized();
    let eval = out.ground_truth.as_ref().and_then(|gt| {
        evaluate(
            gt,
            &out.trajectory,
            Alignment::Se3,
            DEFAULT_MAX_DIFF,
            Path::new(TRAJECTORY_NAME),
        )
        .ok()
    });
    if out.ground_truth.is_some() {
        metrics.ate_rmse_m = eval.as_ref().map(|e| e.ate.rmse);
    }
    if let (true, Some(gt)) = (out.sim3, &out.ground_truth) {
        metrics.ate_sim3_m = evaluate(
            gt,
            &out.trajectory,
            Alignment::Sim3,
            DEFAULT_MAX_DIFF,
            Path::new(TRAJECTORY_NAME),
        )
        .ok()
        .map(|e| e.ate.rmse);
    }
    out.trajectory.write_tum(&dir.join(TRAJECTORY_NAME))?;
    write_atomic(
        &dir.join(KEYFRAMES_NAME),
        keyframes_to_string(&out.keyframes).as_bytes(),
    )?;
    let json = serde_json::to_string_pretty(&metrics).map_err(|e| Error::Config(e.to_string()))?;
    write_atomic(&dir.join(METRICS_NAME), json.as_bytes())?;
    // The plot shows the estimate in the ground truth's frame, as evo does after `-a`.
    let aligned = match &eval {
        Some(e) => Trajectory {
            stamps: out.trajectory.stamps.clone(),
            poses: out
                .trajectory
                .poses
                .iter()
                .map(|p| e.transform.apply(p))
                .collect(),
        },
        None => out.trajectory.clone(),
    };
    let renders: Vec<(PathBuf, Option<(f32, f32)>)> = out
        .renders
        .iter()
        .enumerate()
        .map(|(i, r)| (r.clone(), out.render_depth_m.get(i).copied().flatten()))
        .collect();
    let html = super::report::report_html(&aligned, out.ground_truth.as_ref(), &metrics, &renders);
    write_atomic(&dir.join(REPORT_NAME), html.as_bytes())?;
    Ok(metrics)
}
