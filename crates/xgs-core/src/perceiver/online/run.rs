//! A whole run over a sequence: the Perceiver frame by frame, checkpoints every K keyframes,
//! `--resume`, and the outputs (trajectory, keyframes, map, metrics, renders, report).
//!
//! Resuming re-reads the frames before the checkpoint (cheap next to tracking them) to recover
//! the keyframe images mapping keeps optimising, the prior poses and the held-out
//! non-keyframes, checking each re-read stamp against the checkpoint's, and continues from
//! `next_frame`. With checkpoints on, one more is written once every frame is tracked, so a
//! kill during refinement or output writing resumes straight into them. Everything lands in
//! the output folder atomically; the checkpoint is removed once the outputs are written.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use rand::SeedableRng;
use rand::rngs::StdRng;
use xgs_raster::GpuContext;

pub use super::finish::{FinishedOutputs, write_finished};
use super::frame_loop::Perceiver;
use super::results::{Finished, FrameResult};
use super::resume::{
    Restored, check_restamp, open_checkpoint, restored_keyframe, resume, write_run_checkpoint,
};
use super::status::{Phase, PhaseClock, RunStatus};
use crate::io::Sequence;
use crate::io::trajectory::Trajectory;
use crate::perceiver::config::SlamConfig;
use crate::perceiver::files::checkpoint::{CHECKPOINT_DIR, Checkpoint, RunSource};
use crate::perceiver::files::metrics::{Metrics, Percentiles, RunInfo, utc_string};
use crate::synth::prior_sim::{SimPriorConfig, simulate_prior};
use crate::{Error, Result};

/// The map's folder inside the output folder.
pub const MAP_DIR: &str = "map";

/// How to run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// The output folder (created if missing).
    pub out: PathBuf,
    /// Continue from `out/checkpoint/`.
    pub resume: bool,
    /// Stop after this many processed frames (tests of resume; `None` = the whole sequence).
    pub stop_after: Option<usize>,
    /// Replace every frame's prior by one simulated from its sensor depth and ground truth
    /// (benchmarks of RGB + prior mode without a VFM; labelled as simulated in the metrics).
    pub simulate_prior: Option<SimPriorConfig>,
    /// The phase the run is in, for progress output, and the stop request (Ctrl-C): the run
    /// then finishes the current frame, writes a checkpoint and partial outputs.
    pub status: Arc<RunStatus>,
    /// Write `map.ply` with only the SH coefficients the map has (no zero `f_rest_*` padding).
    pub compact_ply: bool,
    /// The sequence and command line for the report (date, version and config are filled in).
    pub info: RunInfo,
    /// What the sequence was opened from ([`RunSource::new`]): a resume must match it, and a
    /// prior folder with `SIMULATED.txt` labels the metrics. The frame count and the
    /// simulated prior are filled in here.
    pub source: RunSource,
    /// `classes.json` of the semantic inputs (ground-truth classes: mIoU, class colours).
    pub semantic_classes: Option<PathBuf>,
}

/// One progress report, after every frame.
pub struct Progress<'a> {
    /// The frame just processed.
    pub frame: &'a FrameResult,
    /// Frames in the sequence, when known up front.
    pub total: Option<usize>,
    /// Frames per second since the run (or resume) started.
    pub fps: f64,
    /// The Perceiver after this frame: a snapshot hook for observers (the live viewer reads
    /// its trajectory and current map from here; it must not block).
    pub perceiver: &'a Perceiver,
}

/// Runs `seq` under `cfg` and writes the outputs into `opts.out`; returns the metrics written.
pub fn run(
    gpu: &GpuContext,
    mut seq: Box<dyn Sequence>,
    cfg: &SlamConfig,
    opts: &RunOptions,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Metrics> {
    cfg.validate()?;
    let mut clock = PhaseClock::new(&opts.status);
    let run_info = RunInfo {
        date_utc: utc_string(std::time::SystemTime::now()),
        xgs_version: format!("xgs {}", env!("CARGO_PKG_VERSION")),
        config_toml: cfg.to_toml_string(),
        ..opts.info.clone()
    };
    let intrinsics = working_camera(seq.intrinsics(), cfg, opts)?;
    let source = RunSource {
        frames: seq.len_hint(),
        simulated_prior: opts.simulate_prior.as_ref().map(|s| format!("{s:?}")),
        ..opts.source.clone()
    };
    let out = &opts.out;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let ck = open_checkpoint(out, cfg, &source, opts.resume)?;
    let mut state = RunLoop::new(gpu, cfg, opts, intrinsics, source, ck);
    let mut failure = None;
    for frame in seq.by_ref() {
        match frame.and_then(|f| state.frame(f, &mut clock, progress)) {
            Ok(Next::Frame) => {}
            Ok(Next::Interrupted) => break,
            // A deliberate stop (tests of resume): a checkpoint, no outputs.
            Ok(Next::StoppedAfter) => return Ok(Metrics::default()),
            Err(e) => {
                // The frames done stay done: a checkpoint and their outputs, then the error.
                match state.salvage() {
                    Some(at) => failure = Some((at, e)),
                    None => return Err(e),
                }
                break;
            }
        }
    }
    let loop_s = state.t_start.elapsed().as_secs_f64();
    let written = finish_run(&mut state, loop_s, run_info, &mut clock);
    if let Some((frame, cause)) = failure {
        // Outputs that could not be written leave the first error the one to report.
        return Err(match written {
            Ok(_) => Error::Stopped {
                frame,
                out: out.clone(),
                cause: Box::new(cause),
            },
            Err(_) => cause,
        });
    }
    let written = written?;
    let ck_dir = out.join(CHECKPOINT_DIR);
    if !state.interrupted && ck_dir.exists() {
        std::fs::remove_dir_all(&ck_dir).map_err(|e| Error::io(&ck_dir, e))?;
    }
    Ok(written)
}

/// Finishes the Perceiver (refinement unless the run stopped early) and writes the outputs.
fn finish_run(
    state: &mut RunLoop<'_>,
    loop_s: f64,
    run_info: RunInfo,
    clock: &mut PhaseClock,
) -> Result<Metrics> {
    let p = state.last_perceiver(loop_s)?;
    let mut finished = if state.interrupted {
        p.finish_unrefined()?
    } else {
        clock.enter(Phase::Refinement);
        p.finish()?
    };
    clock.enter(Phase::WritingOutputs);
    let metrics = state.loop_metrics(&finished, loop_s, run_info);
    let opts = state.opts;
    let classes = opts.semantic_classes.as_deref().filter(|p| p.is_file());
    let written = write_finished(
        &mut finished,
        state.cfg,
        metrics,
        clock,
        &FinishedOutputs {
            out: &opts.out,
            intrinsics: &state.intrinsics,
            ground_truth: (!state.gt.poses.is_empty()).then_some(state.gt.clone()),
            semantic_eval: &state.semantic_eval,
            semantic_classes: classes,
            compact_ply: opts.compact_ply,
        },
    )?;
    clock.enter(Phase::Done);
    Ok(written)
}

/// The camera the Perceiver takes: the sequence's, undistorted, shrunk by `cfg.downscale`.
fn working_camera(
    k: &crate::camera::Intrinsics,
    cfg: &SlamConfig,
    opts: &RunOptions,
) -> Result<crate::camera::Intrinsics> {
    if k.distortion.is_some() {
        return Err(Error::Config(
            "the sequence's camera has distortion: open it with undistortion on".into(),
        ));
    }
    let at = opts
        .source
        .sequence
        .as_deref()
        .unwrap_or("the built-in scene");
    k.downscaled(cfg.downscale, Path::new(at))
}

/// What the loop does after a frame.
enum Next {
    Frame,
    /// Ctrl-C: a checkpoint is written; write the outputs so far.
    Interrupted,
    /// `stop_after` frames were processed; a checkpoint is written.
    StoppedAfter,
}

/// A run's state between frames.
struct RunLoop<'a> {
    gpu: &'a GpuContext,
    cfg: &'a SlamConfig,
    opts: &'a RunOptions,
    intrinsics: crate::camera::Intrinsics,
    source: RunSource,
    ck: Option<Checkpoint>,
    /// The checkpoint's keyframes, re-read before it.
    kf_frames: BTreeSet<usize>,
    restored: Restored,
    gt: Trajectory,
    perceiver: Option<Perceiver>,
    since_checkpoint: usize,
    /// The frame the newest checkpoint resumes at.
    checkpointed_at: usize,
    /// Frames tracked in this process, and since when.
    processed: usize,
    t_start: Instant,
    /// Frames read (the next frame's index).
    index: usize,
    /// Until a frame is tracked, the map is being started from the first keyframe.
    tracked_once: bool,
    interrupted: bool,
    /// Stopped by an error rather than by the user.
    failed: bool,
    simulated: Option<(SimPriorConfig, StdRng)>,
    semantic_eval: Vec<(usize, crate::io::frame::SemanticInput)>,
}

impl<'a> RunLoop<'a> {
    fn new(
        gpu: &'a GpuContext,
        cfg: &'a SlamConfig,
        opts: &'a RunOptions,
        intrinsics: crate::camera::Intrinsics,
        source: RunSource,
        ck: Option<Checkpoint>,
    ) -> RunLoop<'a> {
        let next_frame = ck.as_ref().map_or(0, |c| c.next_frame);
        RunLoop {
            gpu,
            cfg,
            opts,
            intrinsics,
            source,
            kf_frames: ck
                .as_ref()
                .map(|c| c.keyframes.iter().map(|k| k.frame).collect())
                .unwrap_or_default(),
            restored: Restored::default(),
            gt: Trajectory::default(),
            perceiver: None,
            since_checkpoint: 0,
            checkpointed_at: next_frame,
            processed: 0,
            t_start: Instant::now(),
            index: 0,
            tracked_once: ck.is_some(),
            interrupted: false,
            failed: false,
            simulated: opts
                .simulate_prior
                .as_ref()
                .map(|c| (c.clone(), StdRng::seed_from_u64(c.seed))),
            semantic_eval: Vec::new(),
            ck,
        }
    }

    fn next_frame(&self) -> usize {
        self.ck.as_ref().map_or(0, |c| c.next_frame)
    }

    /// One frame of the sequence: re-read before the checkpoint, else tracked.
    fn frame(
        &mut self,
        frame: crate::io::Frame,
        clock: &mut PhaseClock,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<Next> {
        let mut frame =
            crate::perceiver::frame::prepared_frame::downscale(frame, self.cfg.downscale);
        if let Some((sim, rng)) = &mut self.simulated {
            frame.prior = simulate_prior(&frame, sim, rng);
        }
        if let Some(p) = frame.gt_pose {
            self.gt.stamps.push(frame.timestamp);
            self.gt.poses.push(p);
        }
        if self.index < self.next_frame() {
            self.re_read(frame)?;
            self.index += 1;
            return Ok(Next::Frame);
        }
        if self.perceiver.is_none() {
            self.perceiver = Some(self.start_perceiver()?);
            self.t_start = Instant::now();
        }
        self.track(frame, clock, progress)
    }

    /// A frame before the checkpoint: its stamp checked, its prior pose, keyframe image,
    /// held-out image and semantic evaluation input kept as an unstopped run keeps them.
    fn re_read(&mut self, frame: crate::io::Frame) -> Result<()> {
        let (index, c) = (
            self.index,
            self.ck.as_ref().expect("frames before a checkpoint"),
        );
        check_restamp(&self.opts.out, c, &frame, index)?;
        let r = &mut self.restored;
        r.prior_poses
            .push(frame.prior.as_ref().and_then(|p| p.pose));
        let keyframe = self.kf_frames.contains(&index);
        if !keyframe
            && super::semantic_run::wanted(index, self.semantic_eval.len())
            && let Some(input) = &frame.semantic
        {
            self.semantic_eval.push((index, input.clone()));
        }
        if keyframe {
            let kf = restored_keyframe(c, frame, index, self.cfg, &self.intrinsics)?;
            r.keyframes.push(kf);
        } else {
            r.held_out.offer(super::heldout::HeldOutFrame {
                frame: index,
                rgb: frame.rgb,
                exposure: None,
                observed: frame.observed,
                gt_pose: frame.gt_pose,
            });
        }
        Ok(())
    }

    /// A new Perceiver, or one resumed from the checkpoint with what was re-read.
    fn start_perceiver(&mut self) -> Result<Perceiver> {
        let restored = std::mem::take(&mut self.restored);
        match &self.ck {
            Some(c) => resume(self.gpu, c, self.cfg, &self.intrinsics, restored),
            None => Perceiver::new(self.gpu, &self.intrinsics, self.cfg),
        }
    }

    /// Tracks a frame, reports progress, and checkpoints or stops when it is time.
    fn track(
        &mut self,
        frame: crate::io::Frame,
        clock: &mut PhaseClock,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<Next> {
        let index = self.index;
        let p = self.perceiver.as_mut().expect("started by the caller");
        clock.enter(if self.tracked_once {
            Phase::Tracking
        } else {
            Phase::FirstKeyframe
        });
        let eval_input = super::semantic_run::wanted(index, self.semantic_eval.len())
            .then(|| frame.semantic.clone())
            .flatten();
        let res = p.process(frame)?;
        self.tracked_once |= res.iterations > 0;
        if let Some(input) = eval_input.filter(|_| !res.keyframe) {
            self.semantic_eval.push((res.index, input));
        }
        self.processed += 1;
        let fps = self.processed as f64 / self.t_start.elapsed().as_secs_f64().max(1e-9);
        let total = self.source.frames;
        progress(&Progress {
            frame: &res,
            total,
            fps,
            perceiver: p,
        });
        self.since_checkpoint += usize::from(res.keyframe);
        let every = self.cfg.output.checkpoint_every;
        if every > 0 && self.since_checkpoint >= every {
            self.checkpoint(index + 1, fps)?;
            self.since_checkpoint = 0;
            self.checkpointed_at = index + 1;
        }
        self.index += 1;
        if self.opts.stop_after.is_some_and(|n| self.processed >= n) {
            self.checkpoint(self.index, fps)?;
            return Ok(Next::StoppedAfter);
        }
        if self.opts.status.stop_requested() {
            // Ctrl-C: keep what is done resumable, then write the outputs so far.
            self.checkpoint(self.index, fps)?;
            self.interrupted = true;
            return Ok(Next::Interrupted);
        }
        Ok(Next::Frame)
    }

    /// After an error: a checkpoint that resumes at the first frame the Perceiver has not
    /// booked, and the run marked interrupted so the outputs of the frames before it are
    /// written; that frame. None when nothing was tracked or the checkpoint itself fails
    /// (the GPU is gone): the caller reports the error alone.
    fn salvage(&mut self) -> Option<usize> {
        let next = self.perceiver.as_ref()?.frames();
        if self.processed == 0 {
            return None;
        }
        let fps = self.processed as f64 / self.t_start.elapsed().as_secs_f64().max(1e-9);
        self.checkpoint(next, fps).ok()?;
        (self.index, self.checkpointed_at) = (next, next);
        self.interrupted = true;
        self.failed = true;
        Some(next)
    }

    /// Settles mapping and writes a checkpoint that resumes at `next_frame`.
    fn checkpoint(&mut self, next_frame: usize, fps: f64) -> Result<()> {
        let p = self
            .perceiver
            .as_mut()
            .expect("checkpoints follow a tracked frame");
        p.settle()?;
        write_run_checkpoint(&self.opts.out, p, self.cfg, &self.source, next_frame, fps)
    }

    /// The Perceiver to finish once every frame is read: with checkpoints on, one more is
    /// written first, so a kill during refinement or output writing resumes without
    /// tracking anything again.
    fn last_perceiver(&mut self, loop_s: f64) -> Result<Perceiver> {
        let (index, next_frame) = (self.index, self.next_frame());
        if index == 0 {
            return Err(Error::Config("the sequence has no frames".into()));
        }
        if index < next_frame {
            return Err(Error::mismatch(
                self.opts.out.join(CHECKPOINT_DIR),
                format!("the checkpoint resumes at frame {next_frame}, the sequence has {index}"),
            ));
        }
        if self.perceiver.is_none() {
            // Killed after the last checkpoint, which had tracked every frame: finish from it.
            return self.start_perceiver();
        }
        if self.cfg.output.checkpoint_every > 0 && self.checkpointed_at != index {
            self.checkpoint(index, self.processed as f64 / loop_s.max(1e-9))?;
        }
        Ok(self.perceiver.take().expect("checked above"))
    }

    /// What the loop measured, with its notes, for [`write_finished`].
    fn loop_metrics(&self, finished: &Finished, loop_s: f64, run_info: RunInfo) -> Metrics {
        let prior = self
            .ck
            .as_ref()
            .map(|c| c.metrics.clone())
            .unwrap_or_default();
        let mut metrics = Metrics {
            fps: if self.processed > 0 {
                self.processed as f64 / loop_s.max(1e-9)
            } else {
                prior.fps
            },
            frames: finished.trajectory.poses.len(),
            keyframes: finished.keyframes.len(),
            lost_frames: finished.lost.clone(),
            tracking_iterations: finished.timings.tracking_iterations,
            tracking_ms: Percentiles::of(&finished.track_ms),
            wait_for_map_ms: Percentiles::of(&finished.wait_ms),
            lag_iterations: Percentiles::of(&finished.lag),
            timeline: finished.timeline.clone(),
            gpu_per_tracked_frame: finished.gpu_work.summary(),
            device: Some(xgs_raster::gpu::describe(&self.gpu.info)),
            timings_ms: prior.timings_ms,
            partial: self.interrupted,
            run: Some(run_info),
            ..Default::default()
        };
        if self.interrupted {
            metrics.notes.push(format!(
                "PARTIAL: stopped {} after frame {}{}; no color refinement; checkpoint/ kept for --resume",
                if self.failed { "by an error" } else { "by the user" },
                self.index,
                self.source.frames.map_or(String::new(), |n| format!(" of {n}"))
            ));
        }
        if let Some(s) = &self.opts.simulate_prior {
            metrics.notes.push(format!(
                "prior: SIMULATED from sensor depth and ground truth (depth scale {}, noise {}, pose noise {} m / {} rad), not a VFM",
                s.scale, s.noise, s.pose_noise_m, s.pose_noise_rad
            ));
        }
        if let Some(note) = simulated_prior_folder_note(&self.source) {
            metrics.notes.push(note);
        }
        metrics
    }
}

/// The metrics note of a prior folder marked `SIMULATED.txt` (`xgs synth prior`): its numbers
/// come from a simulated VFM, as with `--simulate-prior`.
fn simulated_prior_folder_note(source: &RunSource) -> Option<String> {
    let dir = PathBuf::from(source.prior_dir.as_ref()?);
    let marker = dir.join(crate::synth::prior_sim::MARKER);
    let text = std::fs::read_to_string(&marker).ok()?;
    let settings: Vec<&str> = text
        .lines()
        .filter(|l| {
            ["scale =", "noise =", "pose_noise_m =", "pose_noise_rad ="]
                .iter()
                .any(|k| l.starts_with(k))
        })
        .collect();
    Some(format!(
        "prior: SIMULATED ({} says so: {}), not a VFM",
        marker.display(),
        settings.join(", ")
    ))
}
