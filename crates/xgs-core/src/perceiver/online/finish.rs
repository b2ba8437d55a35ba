//! The end of a run: every keyframe and held-out frame scored against its image, the
//! semantic evaluation, the map and the files of `xgs run` (see [`write_finished`]). The GPU
//! renders on the calling thread while [`pipelined`]'s workers score and encode.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use super::heldout::{HeldOutScores, Scorer, ViewScore};
use super::results::Finished;
use super::run::MAP_DIR;
use super::score_pool::pipelined;
use super::status::PhaseClock;
use crate::io::trajectory::Trajectory;
use crate::map::{MapData, PlyOptions, write_map_with};
use crate::perceiver::config::SlamConfig;
use crate::perceiver::files::metrics::{ComponentTime, Metrics};
use crate::perceiver::files::outputs::{RunOutputs, write_outputs};
use crate::perceiver::files::renders::{depth_range, surface_depth, write_keyframe_render};
use crate::perceiver::frame::prepared_frame::unit_rgb;
use crate::perceiver::mapping::mapper::Mapper;
use crate::{Error, Result};

/// Wall time of the outputs' steps, for `metrics.json`'s `timings_ms` (`outputs_<step>`;
/// the files written after the metrics are the phase's remainder).
struct Laps {
    last: Instant,
    laps: Vec<(&'static str, f64)>,
}

impl Laps {
    fn start() -> Laps {
        Laps {
            last: Instant::now(),
            laps: Vec::new(),
        }
    }

    fn lap(&mut self, step: &'static str) {
        let now = Instant::now();
        self.laps
            .push((step, (now - self.last).as_secs_f64() * 1e3));
        self.last = now;
    }

    fn into_timings(self, metrics: &mut Metrics) {
        for (step, ms) in self.laps {
            metrics.timings_ms.insert(
                format!("outputs_{step}"),
                ComponentTime {
                    total_ms: ms,
                    calls: 1,
                },
            );
        }
    }
}

/// What [`write_finished`] needs besides the finished run.
pub struct FinishedOutputs<'a> {
    /// The output folder (created by the caller).
    pub out: &'a Path,
    /// The camera of the frames the Perceiver took (after any downscaling).
    pub intrinsics: &'a crate::camera::Intrinsics,
    /// The sequence's ground truth, for ATE and the trajectory plot.
    pub ground_truth: Option<Trajectory>,
    /// Non-keyframes' semantic inputs, for mIoU.
    pub semantic_eval: &'a [(usize, crate::io::frame::SemanticInput)],
    /// `classes.json` of the semantic inputs, when it exists.
    pub semantic_classes: Option<&'a Path>,
    /// Write `map.ply` with only the map's own SH coefficients.
    pub compact_ply: bool,
}

/// Writes what `xgs run` writes for a finished run (trajectory, keyframes, map, metrics with
/// keyframe and held-out PSNR/SSIM, renders, report) into `o.out`; `metrics` carries what the
/// loop measured (FPS, frame counts, notes, run info), the timers of `finished` are added to
/// it. Returns the metrics written. [`run`](super::run::run) ends with it; a caller driving
/// [`Perceiver::process`](super::frame_loop::Perceiver::process) itself (the Python wheel) calls it
/// after [`Perceiver::finish`](super::frame_loop::Perceiver::finish).
pub fn write_finished(
    finished: &mut Finished,
    cfg: &SlamConfig,
    mut metrics: Metrics,
    clock: &mut PhaseClock,
    o: &FinishedOutputs,
) -> Result<Metrics> {
    let out = o.out;
    let mut laps = Laps::start();
    finished.add_timings(&mut metrics);
    let stats = &finished.mapper.stats;
    metrics.notes.push(format!(
        "mode {}, {} frames at {}×{}; mapping inserted {}, densified {} and pruned {} Gaussians",
        cfg.mode.name(),
        metrics.frames,
        o.intrinsics.width,
        o.intrinsics.height,
        stats.gaussians_inserted,
        stats.gaussians_densified,
        stats.gaussians_pruned
    ));
    let (kf, mut renders, mut render_depth_m) =
        evaluate_keyframes(&mut finished.mapper, out, cfg.output.renders)?;
    metrics.psnr = kf.psnr;
    metrics.psnr_exact = kf.exact;
    metrics.ssim = kf.ssim;
    metrics.psnr_all_pixels = kf.psnr_all_pixels;
    laps.lap("keyframes");
    let heldout_render = evaluate_held_out(finished, cfg, o, &mut metrics)?;
    laps.lap("held_out");
    let panels = evaluate_semantics(finished, cfg, o, &mut metrics)?;
    laps.lap("semantics");
    // Semantic panels have no depth panel, hence no depth scale.
    render_depth_m.extend(panels.iter().map(|_| None));
    renders.extend(panels);
    let mapper = &mut finished.mapper;
    let g = mapper.gaussians()?;
    metrics.gaussians = g.len();
    metrics.camera = Some(*o.intrinsics);
    let mut map_data = mapper.map_data(g)?;
    with_semantic_meta(&mut map_data, o.semantic_classes)?;
    write_map_with(
        &out.join(MAP_DIR),
        &map_data,
        &PlyOptions {
            compact: o.compact_ply,
        },
    )?;
    laps.lap("map");
    laps.into_timings(&mut metrics);
    metrics.phases_s = clock.totals();
    write_outputs(
        out,
        &RunOutputs {
            trajectory: finished.trajectory.clone(),
            keyframes: finished.keyframes.clone(),
            ground_truth: o.ground_truth.clone(),
            metrics,
            renders,
            render_depth_m,
            heldout_render,
            sim3: cfg.mode == crate::perceiver::Mode::Rgb,
        },
    )
}

/// The non-keyframes' scores (at tracked poses, and at ground-truth poses when there are
/// some) into `metrics`; writes the median frame's panel and returns its path.
fn evaluate_held_out(
    finished: &mut Finished,
    cfg: &SlamConfig,
    o: &FinishedOutputs,
    metrics: &mut Metrics,
) -> Result<Option<PathBuf>> {
    let map_from_gt = o
        .ground_truth
        .as_ref()
        .and_then(|gt| super::heldout::map_from_ground_truth(gt, &finished.trajectory));
    let alpha = cfg.tracking.alpha_threshold as f32;
    let (mapper, trajectory) = (&mut finished.mapper, &finished.trajectory);
    let eval = finished
        .held_out
        .evaluate(mapper, trajectory, alpha, map_from_gt.as_ref())?;
    let heldout_render = match eval.median_frame() {
        Some(f) => {
            let rel = PathBuf::from("renders").join(format!("heldout_{f:05}.png"));
            let path = o.out.join(&rel);
            finished
                .held_out
                .write_panels(mapper, trajectory, f, alpha, &path)?;
            Some(rel)
        }
        None => None,
    };
    metrics.nonkeyframe_psnr_at_gt_pose = eval.at_ground_truth.and_then(|s| s.psnr);
    let held = eval.scores;
    metrics.nonkeyframe_psnr = held.psnr;
    metrics.nonkeyframe_ssim = held.ssim;
    metrics.nonkeyframes_evaluated = held.evaluated;
    metrics.nonkeyframe_psnr_exact = held.exact;
    metrics.nonkeyframe_psnr_all_pixels = held.psnr_all_pixels;
    Ok(heldout_render)
}

/// mIoU into `metrics`; writes the semantic panels and returns their paths.
fn evaluate_semantics(
    finished: &mut Finished,
    cfg: &SlamConfig,
    o: &FinishedOutputs,
    metrics: &mut Metrics,
) -> Result<Vec<PathBuf>> {
    let classes = match o.semantic_classes {
        Some(p) => Some(crate::perceiver::semantic::eval::ClassList::read(p)?),
        None => None,
    };
    let (miou, panels) = super::semantic_run::semantic_outputs(
        &mut finished.mapper,
        o.out,
        o.intrinsics,
        &finished.trajectory,
        o.semantic_eval,
        classes.as_ref(),
        &spread_records(&finished.keyframes, cfg.output.renders),
    )?;
    metrics.semantic_miou = miou;
    Ok(panels)
}

/// `count` of `frames` evenly spread from the first to the last.
fn spread(frames: &[usize], count: usize) -> BTreeSet<usize> {
    let k = count.min(frames.len());
    (0..k)
        .map(|i| frames[i * (frames.len() - 1) / (k - 1).max(1)])
        .collect()
}

/// [`spread`] over keyframe records (the renders' keyframes).
fn spread_records(
    records: &[crate::perceiver::files::outputs::KeyframeRecord],
    count: usize,
) -> Vec<usize> {
    let frames: Vec<usize> = records.iter().map(|k| k.frame).collect();
    spread(&frames, count).into_iter().collect()
}

/// Names the map's encoder and adds the negatives' embeddings from the semantic folder
/// (`classes` is its `classes.json`; the folder's `encoder.txt` and `negatives.npy`).
fn with_semantic_meta(map: &mut MapData, classes: Option<&Path>) -> Result<()> {
    let (Some(sem), Some(dir)) = (map.semantic.as_mut(), classes.and_then(Path::parent)) else {
        return Ok(());
    };
    let meta = crate::io::semantic::read_meta(dir)?;
    if let Some(e) = meta.encoder {
        sem.encoder = e;
    }
    if let Some((_, d, v)) = meta.negatives {
        if d != sem.dim {
            return Err(Error::mismatch(
                dir.join("negatives.npy"),
                format!(
                    "{d}-dimensional negatives, the features are {}-dimensional",
                    sem.dim
                ),
            ));
        }
        sem.negatives = Some(v);
    }
    Ok(())
}

/// Keyframe PSNR/SSIM, the render images and their depth color ranges.
type Renders = (HeldOutScores, Vec<PathBuf>, Vec<Option<(f32, f32)>>);

/// A keyframe's render, handed to a scoring worker.
struct KeyframeView {
    frame: usize,
    rendered: Vec<[f32; 3]>,
    rgb: image::RgbImage,
    observed: Option<Arc<[bool]>>,
    /// Depth and alpha of the keyframes written to `renders/`.
    panels: Option<(Vec<f32>, Vec<f32>)>,
}

/// PSNR/SSIM over every keyframe (render with the keyframe's exposure against its image) and
/// `renders/` images of `count` keyframes spread over the run.
fn evaluate_keyframes(mapper: &mut Mapper, out: &Path, count: usize) -> Result<Renders> {
    let frames: Vec<usize> = mapper.keyframes().keys().copied().collect();
    let picked = spread(&frames, count);
    let views = pipelined(
        |send| {
            for &f in &frames {
                let Some(r) = mapper.render_keyframe(f)? else {
                    continue;
                };
                let kf = &mapper.keyframes()[&f];
                let e = kf.exposure;
                send(KeyframeView {
                    frame: f,
                    rendered: r.rgb.iter().map(|&c| e.apply(c)).collect(),
                    rgb: kf.rgb.clone(),
                    observed: kf.observed.clone(),
                    panels: picked.contains(&f).then_some((r.depth, r.alpha)),
                })?;
            }
            Ok(())
        },
        |v: KeyframeView| {
            let gt = unit_rgb(&v.rgb);
            let size = (v.rgb.width(), v.rgb.height());
            let score = ViewScore::of(&v.rendered, &gt, size, v.observed.as_deref())?;
            let Some((depth, alpha)) = &v.panels else {
                return Ok((score, None));
            };
            let rel = PathBuf::from("renders").join(format!("kf_{:05}.png", v.frame));
            write_keyframe_render(&out.join(&rel), &v.rgb, &v.rendered, depth, alpha)?;
            Ok((
                score,
                Some((rel, depth_range(&surface_depth(depth, alpha)))),
            ))
        },
    )?;
    let mut scores = Scorer::default();
    let (mut renders, mut ranges) = (Vec::new(), Vec::new());
    for (score, panel) in views {
        scores.push(&score);
        if let Some((rel, range)) = panel {
            renders.push(rel);
            ranges.push(range);
        }
    }
    Ok((scores.finish()?, renders, ranges))
}
