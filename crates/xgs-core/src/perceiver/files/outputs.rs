//! The files a run leaves in its output folder: `trajectory.txt` (TUM, every frame),
//! `keyframes.txt`, `metrics.json` and `report.html`, a self-contained page with the
//! trajectory plot, the metrics and timing tables and the keyframe renders.
//!
//! Everything is written atomically, so a killed run leaves either the old file or the new
//! one. ATE is computed here (SE(3) Umeyama alignment, as `evo_ape -a`) when ground truth is
//! given, so every caller reports it the same way.

use std::path::{Path, PathBuf};

use super::metrics::Metrics;
use super::report::{MapView, report_html_with};
use super::run_files::keyframes_to_string;
use super::view_source::{Cap, ViewSource, load_scene_with};
use crate::eval::traj::{Alignment, DEFAULT_MAX_DIFF, TrajEval, evaluate};
use crate::io::trajectory::Trajectory;
use crate::io::write_atomic;
use crate::{Error, Result};

// The names and readers moved to `run_files` (the view source reads them too); the writer's
// callers keep finding them here.
pub use super::run_files::{
    KEYFRAMES_NAME, KeyframeRecord, METRICS_NAME, REPORT_NAME, TRAJECTORY_NAME, read_keyframes,
    read_metrics,
};

/// What [`write_outputs`] writes.
#[derive(Clone, Debug, Default)]
pub struct RunOutputs {
    /// Every frame, camera-to-world.
    pub trajectory: Trajectory,
    /// The keyframes, in order.
    pub keyframes: Vec<KeyframeRecord>,
    /// The sequence's ground truth, for ATE and the plot.
    pub ground_truth: Option<Trajectory>,
    /// The metrics so far (ATE is filled in here).
    pub metrics: Metrics,
    /// Render images (GT | render | depth) relative to the output folder, e.g. `renders/kf_0012.png`.
    pub renders: Vec<PathBuf>,
    /// The depth panel's colour range (metres) of each render, when it had valid depth.
    pub render_depth_m: Vec<Option<(f32, f32)>>,
    /// A held-out frame's ground truth | render | error image, relative to the folder.
    pub heldout_render: Option<PathBuf>,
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

/// Writes all outputs into `dir` (created if missing). With ground truth, `ate_rmse_m` is
/// computed here (left `None` when the timestamps do not associate); the metrics written
/// are returned.
pub fn write_outputs(dir: &Path, out: &RunOutputs) -> Result<Metrics> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut metrics = out.metrics.sanitized();
    let eval = trajectory_metrics(out, &mut metrics);
    out.trajectory.write_tum(&dir.join(TRAJECTORY_NAME))?;
    write_atomic(
        &dir.join(KEYFRAMES_NAME),
        keyframes_to_string(&out.keyframes).as_bytes(),
    )?;
    let metrics_path = dir.join(METRICS_NAME);
    let json =
        serde_json::to_string_pretty(&metrics).map_err(|e| Error::serde(&metrics_path, e))?;
    write_atomic(&metrics_path, json.as_bytes())?;
    let html = report_page(dir, out, &metrics, eval.as_ref());
    write_atomic(&dir.join(REPORT_NAME), html.as_bytes())?;
    Ok(metrics)
}

/// With ground truth: `metrics`' ATE (SE(3), and Sim(3) when `out.sim3`); the SE(3)
/// evaluation, whose alignment the report's plot uses.
fn trajectory_metrics(out: &RunOutputs, metrics: &mut Metrics) -> Option<TrajEval> {
    let gt = out.ground_truth.as_ref()?;
    let eval_with = |alignment| {
        evaluate(
            gt,
            &out.trajectory,
            alignment,
            DEFAULT_MAX_DIFF,
            Path::new(TRAJECTORY_NAME),
        )
        .ok()
    };
    let eval = eval_with(Alignment::Se3);
    metrics.ate_rmse_m = eval.as_ref().map(|e| e.ate.rmse);
    if out.sim3 {
        metrics.ate_sim3_m = eval_with(Alignment::Sim3).map(|e| e.ate.rmse);
    }
    eval
}

/// `report.html`'s text for the outputs in `dir`.
fn report_page(dir: &Path, out: &RunOutputs, metrics: &Metrics, eval: Option<&TrajEval>) -> String {
    // The plot shows the estimate in the ground truth's frame, as evo does after `-a`.
    let aligned = match eval {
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
    // The map beside the outputs (a run writes it first) goes into the report's viewer; one
    // that cannot be read costs the 3D view, not the report.
    let scene = dir
        .join("map")
        .join(crate::map::PLY_NAME)
        .is_file()
        .then(|| {
            let source = ViewSource::Run(dir.to_path_buf());
            load_scene_with(&source, Cap::Report, out.ground_truth.clone())
        });
    let view = match &scene {
        Some(Ok(s)) => Some(MapView::Scene(s)),
        Some(Err(e)) => Some(MapView::Unavailable(e.to_string())),
        None => None,
    };
    report_html_with(
        &aligned,
        out.ground_truth.as_ref(),
        metrics,
        &renders,
        view,
        out.heldout_render.as_deref(),
    )
}
