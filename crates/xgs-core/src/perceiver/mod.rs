//! The Perceiver: online Gaussian-splatting SLAM on the GPU.
//!
//! [`Perceiver::process`] takes one frame at a time: it tracks the frame against the newest map
//! snapshot ([`tracker`]), decides whether it is a keyframe, and hands keyframes to mapping
//! ([`mapper`]), which grows, prunes and optimises the map and publishes a new snapshot. With
//! `parallel`, mapping runs on its own thread sharing the one wgpu device: keyframes go to it
//! over a channel, snapshots come back over another, and tracking picks up the newest snapshot
//! at the start of each frame — the map crosses threads as a GPU-side copy, never through the
//! host. While a keyframe is being mapped, tracking keeps using the previous snapshot and
//! takes no new keyframe. [`run`] wraps this into a whole run over a sequence with outputs,
//! checkpoints and resume.
//!
//! One loop, two halves: this module is the GPU half (everything that holds a wgpu device or
//! GPU buffers: [`tracker`], [`mapper`], the mapping thread, held-out rendering, semantic
//! distillation); [`crate::slam`] is the CPU half it calls for policy (keyframes, insertion,
//! pruning), configuration and the files a run writes. A frame's way through:
//! [`crate::io::Frame`] → [`PreparedFrame`] (linear colour, the depth this mode uses) →
//! [`Tracker::track`] → [`Mapper::add_keyframe`] when it is a keyframe.

// The loop's parts are public for xgs-cli's benchmarks and the integration tests, not as an
// API: `Perceiver` and `run` are the entry points.
#[doc(hidden)]
pub mod heldout;
#[doc(hidden)]
pub mod mapper;
#[doc(hidden)]
pub mod prepared_frame;
pub mod run;
#[doc(hidden)]
pub mod semantic;
#[doc(hidden)]
pub mod semantic_eval;
#[doc(hidden)]
pub mod semantic_run;
mod semantic_targets;
pub mod status;
#[doc(hidden)]
pub mod tracker;

#[cfg(test)]
mod prepared_frame_tests;

use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;
use std::time::Instant;

use xgs_raster::{Camera, GpuContext, GpuGaussians};

pub use crate::slam::exposure::Exposure;
pub use heldout::HeldOut;
pub use mapper::{Mapper, StoredKeyframe};
pub use prepared_frame::PreparedFrame;
pub use tracker::{Tracked, Tracker};

use crate::camera::Intrinsics;
use crate::error::Source;
use crate::io::Frame;
use crate::io::frame::SemanticInput;
use crate::io::trajectory::Trajectory;
use crate::map::MapData;
use crate::se3::{Pose, to_gpu_camera};
use crate::slam::SlamConfig;
use crate::slam::keyframes::KeyframeWindow;
use crate::slam::metrics::Metrics;
use crate::slam::outputs::KeyframeRecord;
use crate::{Error, Result};

/// Near clip plane of every render (metres).
pub const NEAR: f32 = 0.01;
/// Far clip plane of every render (metres).
pub const FAR: f32 = 100.0;

/// The GPU camera of a camera-to-world pose.
pub fn gpu_camera(pose: &Pose, intrinsics: &Intrinsics) -> Camera {
    to_gpu_camera(pose, intrinsics, NEAR, FAR)
}

/// A frozen map for tracking: a GPU copy of the Gaussians and the keyframe window as mapping
/// left it (touched counts refer to this copy's indices).
pub struct MapSnapshot {
    /// The GPU copy tracking renders.
    pub gaussians: GpuGaussians,
    /// Increases with every map edit; tracking re-sizes its buffers when it changes.
    pub version: u64,
    /// The keyframe window as mapping left it.
    pub window: KeyframeWindow,
    /// The semantic state matching `gaussians` (checkpoints), when semantics ran.
    pub semantic: Option<semantic::SemanticState>,
}

impl MapSnapshot {
    /// The newest keyframe of the window.
    pub fn newest(&self) -> &crate::slam::keyframes::Keyframe {
        self.window
            .newest()
            .expect("snapshots are made after the first keyframe")
    }
}

/// What happened to one frame.
#[derive(Clone, Debug)]
pub struct FrameResult {
    /// Position in the stream (0-based).
    pub index: usize,
    /// The frame's timestamp (seconds).
    pub stamp: f64,
    /// Estimated camera-to-world pose.
    pub pose: Pose,
    /// The frame became a keyframe (and went to mapping).
    pub keyframe: bool,
    /// Tracking failed; the pose is the prior's or the constant-velocity guess.
    pub lost: bool,
    /// Why tracking was lost (empty when it was not).
    pub lost_reason: String,
    /// Tracking iterations spent on this frame (0 for the first frame).
    pub iterations: u32,
    /// Tracking stopped because the pose update fell below its threshold.
    pub converged: bool,
    /// Gaussians in the map tracking used.
    pub gaussians: usize,
    /// Keyframes so far, this one included.
    pub keyframes: usize,
}

enum Msg {
    Keyframe(Box<StoredKeyframe>),
    /// A keyframe's semantic input that came after the keyframe ([`Perceiver::add_semantics`]).
    Semantics(usize, Box<SemanticInput>),
    Finish,
}

/// What a mapping-thread snapshot reflects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stage {
    /// The keyframe is pruned, inserted and in the window; its optimisation is owed.
    Inserted,
    /// Part of the optimisation is done.
    Progress,
    /// Every owed iteration is done and the mapper is idle: a consistent state to checkpoint.
    Settled,
}

/// A snapshot from the mapping thread, for the `seq`-th keyframe sent (1-based).
struct Update {
    seq: u64,
    stage: Stage,
    /// Iterations the keyframe still owed when the snapshot was taken.
    owed: u32,
    snapshot: Arc<MapSnapshot>,
}

/// Mapping iterations between intermediate snapshots (each is a GPU copy of the map).
const PUBLISH_EVERY: u32 = 20;

enum Mapping {
    Inline(Box<Mapper>),
    Thread {
        to: Sender<Msg>,
        from: Receiver<Result<Update>>,
        join: JoinHandle<Mapper>,
    },
    /// Transient, while switching states.
    Gone,
}

/// The state a checkpoint restores.
pub struct Resumed {
    /// Restored with [`Mapper::restore`].
    pub mapper: Mapper,
    /// The map tracking resumes against.
    pub snapshot: Arc<MapSnapshot>,
    /// Poses of every frame so far.
    pub trajectory: Trajectory,
    /// Keyframes so far.
    pub keyframes: Vec<KeyframeRecord>,
    /// Frames where tracking was lost.
    pub lost: Vec<usize>,
    /// The prior's pose of every frame so far (re-read from the sequence), for the next
    /// frame's initial pose.
    pub prior_poses: Vec<Option<Pose>>,
    /// [`Tracker::recent_losses`] at the checkpoint.
    pub tracking_losses: Vec<f32>,
    /// Tracking iterations so far.
    pub tracking_iterations: u64,
    /// Non-keyframes before the checkpoint (re-read), for the end-of-run evaluation.
    pub held_out: HeldOut,
}

/// Everything a finished run hands back.
pub struct Finished {
    /// Mapping's final state: the map (see [`Finished::map`]), keyframes, timers.
    pub mapper: Mapper,
    /// Estimated camera-to-world pose of every frame.
    pub trajectory: Trajectory,
    /// The keyframes, in order.
    pub keyframes: Vec<KeyframeRecord>,
    /// Frames where tracking was lost.
    pub lost: Vec<usize>,
    /// Tracking's timers (mapping's are in `mapper.timings`).
    pub timings: Metrics,
    /// Non-keyframes for the end-of-run evaluation.
    pub held_out: HeldOut,
    /// Wall milliseconds of every tracked frame.
    pub track_ms: Vec<f64>,
    /// Wall milliseconds every tracked frame waited for mapping first.
    pub wait_ms: Vec<f64>,
    /// Mapping iterations the map of every tracked frame still owed.
    pub lag: Vec<f64>,
    /// Both threads' spans of work, by start time.
    pub timeline: Vec<crate::slam::metrics::TimelineEvent>,
    /// The tracking thread's GPU work per frame (frames against an unchanged snapshot).
    pub gpu_work: crate::slam::metrics::GpuWorkTally,
}

/// Online Gaussian-splatting SLAM, one frame at a time: [`Perceiver::new`], then
/// [`Perceiver::process`] for every frame in order, then [`Perceiver::finish`].
pub struct Perceiver {
    gpu: GpuContext,
    cfg: SlamConfig,
    intrinsics: Intrinsics,
    tracker: Tracker,
    mapping: Mapping,
    map: Option<Arc<MapSnapshot>>,
    /// A keyframe was sent whose insertion no snapshot reflects yet.
    pending: bool,
    /// Keyframes sent to mapping, and the newest the mapping thread reported settled.
    sent: u64,
    settled: u64,
    /// Iterations the newest keyframe owed at the newest snapshot of it (`u32::MAX` while
    /// its insertion is pending): the map's lag, which `schedule.max_lag` bounds.
    owed: u32,
    /// Wall milliseconds each tracked frame waited for mapping first (bounded lag), and the
    /// iterations its map still owed.
    wait_ms: Vec<f64>,
    lag: Vec<f64>,
    /// The clock of the timeline (the mapper's).
    epoch: Instant,
    /// Wall milliseconds of every tracked frame.
    track_ms: Vec<f64>,
    timeline: Vec<crate::slam::metrics::TimelineEvent>,
    /// The tracking thread's GPU work per frame tracked against an unchanged snapshot (a new
    /// snapshot rebinds its buffers once), and the snapshot the previous frame used.
    gpu_work: crate::slam::metrics::GpuWorkTally,
    last_snapshot: Option<Arc<MapSnapshot>>,
    trajectory: Trajectory,
    /// Per frame: the keyframe it was tracked against and its pose relative to that
    /// keyframe's, so that bundle adjustment moving a keyframe moves the frames tracked
    /// against it (ORB-SLAM's trajectory convention). A keyframe references itself.
    reference: Vec<(usize, Pose)>,
    prior_poses: Vec<Option<Pose>>,
    keyframes: Vec<KeyframeRecord>,
    lost: Vec<usize>,
    exposure: Exposure,
    timings: Metrics,
    held_out: HeldOut,
}

impl Perceiver {
    /// A Perceiver for frames of `intrinsics`'s size (undistorted), under `cfg` (validated
    /// here). With `cfg.parallel` it starts the mapping thread. `cfg.downscale` is applied by
    /// [`run::run`], not here: frames given to [`Perceiver::process`] must already be at
    /// `intrinsics`'s size.
    pub fn new(gpu: &GpuContext, intrinsics: &Intrinsics, cfg: &SlamConfig) -> Result<Perceiver> {
        cfg.validate()?;
        let mapper = Mapper::new(gpu, intrinsics, cfg);
        Ok(Self::with_mapper(gpu, intrinsics, cfg, mapper))
    }

    fn with_mapper(
        gpu: &GpuContext,
        intrinsics: &Intrinsics,
        cfg: &SlamConfig,
        mapper: Mapper,
    ) -> Perceiver {
        let epoch = mapper.epoch;
        let mapping = if cfg.parallel {
            spawn_mapping(mapper, cfg.schedule.max_lag)
        } else {
            Mapping::Inline(Box::new(mapper))
        };
        Perceiver {
            gpu: gpu.clone(),
            cfg: cfg.clone(),
            intrinsics: *intrinsics,
            tracker: Tracker::new(gpu, intrinsics, &cfg.tracking, cfg.mode),
            mapping,
            map: None,
            pending: false,
            sent: 0,
            settled: 0,
            owed: 0,
            wait_ms: Vec::new(),
            lag: Vec::new(),
            epoch,
            track_ms: Vec::new(),
            timeline: Vec::new(),
            gpu_work: Default::default(),
            last_snapshot: None,
            trajectory: Trajectory {
                stamps: Vec::new(),
                poses: Vec::new(),
            },
            reference: Vec::new(),
            prior_poses: Vec::new(),
            keyframes: Vec::new(),
            lost: Vec::new(),
            exposure: Exposure::default(),
            timings: Metrics::default(),
            held_out: HeldOut::default(),
        }
    }

    /// Continues a run from a checkpoint's state.
    pub fn resume(
        gpu: &GpuContext,
        intrinsics: &Intrinsics,
        cfg: &SlamConfig,
        state: Resumed,
    ) -> Result<Perceiver> {
        cfg.validate()?;
        let Resumed {
            mut mapper,
            snapshot,
            trajectory,
            keyframes,
            lost,
            mut prior_poses,
            tracking_losses,
            tracking_iterations,
            held_out,
        } = state;
        mapper.timings = Metrics::default();
        let mut p = Self::with_mapper(gpu, intrinsics, cfg, mapper);
        p.map = Some(snapshot);
        prior_poses.resize(trajectory.poses.len(), None);
        p.prior_poses = prior_poses;
        p.tracker.restore_losses(&tracking_losses);
        p.held_out = held_out;
        p.timings.tracking_iterations = tracking_iterations;
        // Checkpoints keep poses, not references: restored frames stay where they are.
        p.reference = (0..trajectory.poses.len())
            .map(|i| (i, Pose::identity()))
            .collect();
        p.trajectory = trajectory;
        p.keyframes = keyframes;
        p.lost = lost;
        Ok(p)
    }

    /// The GPU device it runs on.
    pub fn gpu(&self) -> &GpuContext {
        &self.gpu
    }

    /// The camera of the frames it takes.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// The configuration it runs under.
    pub fn config(&self) -> &SlamConfig {
        &self.cfg
    }

    /// The map tracking uses now (the newest snapshot mapping published), downloaded to the
    /// host: geometry only (the semantic logits live with mapping until
    /// [`Perceiver::finish`]); `None` before the first keyframe is mapped. It does not wait for
    /// a keyframe being mapped.
    pub fn map_snapshot(&mut self) -> Result<Option<MapData>> {
        self.poll_mapping()?;
        match &self.map {
            Some(m) => Ok(Some(MapData {
                gaussians: m.gaussians.download(&self.gpu)?,
                semantic: None,
            })),
            None => Ok(None),
        }
    }

    /// The semantic input of keyframe `frame` (a frame index of an earlier
    /// [`FrameResult`] with `keyframe`), for inputs computed after the frame was processed
    /// (an encoder that runs asynchronously, so that tracking never waits for it). Mapping
    /// updates the codebook with it and supervises the keyframe from then on while it is in
    /// the window; the error of a bad input comes back from a later call.
    pub fn add_semantics(&mut self, frame: usize, input: SemanticInput) -> Result<()> {
        if !self.keyframes.iter().any(|k| k.frame == frame) {
            return Err(Error::Config(format!(
                "semantic input for frame {frame}, which is not a keyframe"
            )));
        }
        crate::io::arrays::check_semantic(&format!("frame {frame}").into(), &input)?;
        if let SemanticInput::Regions { width, height, .. } = &input
            && (*width, *height) != (self.intrinsics.width, self.intrinsics.height)
        {
            return Err(Error::mismatch(
                Source::Frame(frame),
                format!(
                    "semantic region map is {width}×{height}, frames {}×{}",
                    self.intrinsics.width, self.intrinsics.height
                ),
            ));
        }
        match &mut self.mapping {
            Mapping::Inline(m) => m.add_semantics(frame, &input),
            Mapping::Thread { to, .. } => to
                .send(Msg::Semantics(frame, Box::new(input)))
                .map_err(|_| Error::Thread("mapping thread".into())),
            Mapping::Gone => unreachable!("mapping is only gone inside finish"),
        }
    }

    /// Frames processed so far.
    pub fn frames(&self) -> usize {
        self.trajectory.poses.len()
    }

    /// Keyframes so far.
    pub fn keyframes(&self) -> &[KeyframeRecord] {
        &self.keyframes
    }

    /// Estimated poses of the frames so far.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// Frames where tracking was lost so far.
    pub fn lost_frames(&self) -> &[usize] {
        &self.lost
    }

    /// Tracking iterations over every frame so far.
    pub fn tracking_iterations(&self) -> u64 {
        self.timings.tracking_iterations
    }

    /// The tracker's recent final losses (checkpoints keep them).
    pub fn tracking_losses(&self) -> Vec<f32> {
        self.tracker.recent_losses()
    }

    /// The newest snapshot, if mapping has caught up with every keyframe (what a consistent
    /// checkpoint needs).
    pub fn settled_map(&self) -> Option<&Arc<MapSnapshot>> {
        if self.settled != self.sent {
            None
        } else {
            self.map.as_ref()
        }
    }

    /// The newest map snapshot tracking uses, if there is a map yet (it may still be
    /// optimising: see [`Perceiver::settled_map`]).
    pub fn current_map(&self) -> Option<&Arc<MapSnapshot>> {
        self.map.as_ref()
    }

    /// Moves every keyframe in `poses` (frame, refined camera-to-world) and the frames
    /// tracked against it to its refined pose.
    fn follow_keyframes(&mut self, poses: &[(usize, Pose)]) {
        for &(frame, pose) in poses {
            let Some(record) = self.keyframes.iter_mut().find(|k| k.frame == frame) else {
                continue;
            };
            if record.pose == pose {
                continue;
            }
            record.pose = pose;
            // Frames tracked against `frame` come after it.
            for i in frame..self.reference.len() {
                let (r, rel) = self.reference[i];
                if r == frame {
                    self.trajectory.poses[i] = pose * rel;
                }
            }
        }
    }

    /// Takes a new snapshot, and the refined poses of its window.
    fn set_map(&mut self, snapshot: Arc<MapSnapshot>) {
        self.follow_keyframes(&snapshot.window.poses());
        self.map = Some(snapshot);
    }

    fn take_update(&mut self, u: Update) {
        self.set_map(u.snapshot);
        if u.seq == self.sent {
            self.pending = false;
            self.owed = u.owed;
            if u.stage == Stage::Settled {
                self.settled = u.seq;
            }
        }
    }

    /// Whether the newest snapshot is settled enough to track against: the first keyframe's
    /// initial optimisation is done, and the newest keyframe owes at most `schedule.max_lag`.
    fn map_ready(&self) -> bool {
        if self.sent == 0 {
            return true;
        }
        if self.map.is_none() || self.pending {
            return false;
        }
        if self.sent == 1 {
            return self.settled == 1;
        }
        self.settled == self.sent || self.owed <= self.cfg.schedule.max_lag
    }

    /// Blocks until [`Perceiver::map_ready`] (bounded lag); returns the milliseconds waited.
    fn wait_for_map(&mut self) -> Result<f64> {
        let t0 = Instant::now();
        while !self.map_ready() {
            let Mapping::Thread { from, .. } = &self.mapping else {
                break;
            };
            let u = from
                .recv()
                .map_err(|_| Error::Thread("mapping thread".into()))??;
            self.take_update(u);
        }
        Ok(t0.elapsed().as_secs_f64() * 1e3)
    }

    /// Wall milliseconds each tracked frame waited for mapping before it was tracked.
    pub fn wait_times(&self) -> &[f64] {
        &self.wait_ms
    }

    /// Iterations the map tracking uses still owes (0 when settled or inline); called after
    /// [`Perceiver::wait_for_map`], so no insertion is pending.
    fn current_lag(&self) -> u32 {
        if self.settled == self.sent {
            0
        } else {
            self.owed
        }
    }

    /// Waits until mapping has spent every iteration it owes (the mapper is idle).
    pub fn settle(&mut self) -> Result<()> {
        while self.settled != self.sent {
            let Mapping::Thread { from, .. } = &self.mapping else {
                break;
            };
            let u = from
                .recv()
                .map_err(|_| Error::Thread("mapping thread".into()))??;
            self.take_update(u);
        }
        Ok(())
    }

    fn poll_mapping(&mut self) -> Result<()> {
        loop {
            let Mapping::Thread { from, .. } = &self.mapping else {
                return Ok(());
            };
            match from.try_recv() {
                Ok(u) => self.take_update(u?),
                Err(_) => return Ok(()),
            }
        }
    }

    /// Tracking's wall milliseconds per tracked frame, and the timeline of both threads so
    /// far (the mapping thread's part arrives with [`Perceiver::finish`]).
    pub fn tracking_times(&self) -> &[f64] {
        &self.track_ms
    }

    /// The initial pose of the next frame: the prior's relative motion when this and the
    /// previous frame have prior poses, else constant velocity (the first frame: below).
    fn initial_pose(&self, prior: Option<&Pose>, gt: Option<&Pose>) -> Pose {
        let poses = &self.trajectory.poses;
        let Some(last) = poses.last() else {
            // As MonoGS: the first frame anchors the map in the ground truth's frame when there
            // is one (so the trajectory plots over it unaligned), else at the origin.
            return gt.copied().unwrap_or_else(Pose::identity);
        };
        if let (Some(p), Some(Some(prev_p))) = (prior, self.prior_poses.last()) {
            return last * (prev_p.inverse() * p);
        }
        match poses.len() {
            1 => *last,
            n => last * (poses[n - 2].inverse() * last),
        }
    }

    /// Tracks one frame, and maps it if it becomes a keyframe. Frames must come in stream
    /// order and at the size of the intrinsics given to [`Perceiver::new`], with the
    /// inputs the mode needs (depth for RGB-D, a prior for RGB + prior); else an error naming
    /// the frame's file.
    pub fn process(&mut self, frame: Frame) -> Result<FrameResult> {
        let f = PreparedFrame::new(
            frame,
            self.intrinsics.width,
            self.intrinsics.height,
            self.cfg.mode,
        )?;
        let index = self.frames();
        self.poll_mapping()?;
        // Bounded lag: a frame is tracked only against a map that owes at most
        // `schedule.max_lag` iterations (the first keyframe: none), so tracking never drifts
        // ahead of a map still being fitted.
        let waited = self.wait_for_map()?;
        let init = self.initial_pose(f.prior_pose.as_ref(), f.gt_pose.as_ref());
        let t0 = Instant::now();
        let c0 = self.gpu.thread_counters();
        let tracked = match &self.map {
            Some(map) => Some(self.tracker.track(
                map,
                &f,
                &init,
                self.trajectory.poses.last(),
                self.exposure,
            )?),
            None => None,
        };
        let track_ms = t0.elapsed().as_secs_f64() * 1e3;
        if let (Some(t), Some(map)) = (&tracked, &self.map) {
            let same = self
                .last_snapshot
                .as_ref()
                .is_some_and(|m| Arc::ptr_eq(m, map));
            if same {
                self.gpu_work
                    .add(self.gpu.thread_counters() - c0, u64::from(t.iterations));
            }
            self.last_snapshot = Some(map.clone());
        }
        self.timings.add_time("tracking", track_ms);
        if tracked.is_some() {
            self.track_ms.push(track_ms);
            self.wait_ms.push(waited);
            self.lag.push(self.current_lag() as f64);
            let end = self.epoch.elapsed().as_secs_f64() * 1e3;
            if waited > 0.05 {
                self.timings.add_time("wait_for_map", waited);
                self.timeline.push(crate::slam::metrics::TimelineEvent {
                    thread: "tracking".into(),
                    what: format!("frame {index}: wait for map"),
                    start_ms: end - track_ms - waited,
                    end_ms: end - track_ms,
                });
            }
            self.timeline.push(crate::slam::metrics::TimelineEvent {
                thread: "tracking".into(),
                what: format!("frame {index}"),
                start_ms: end - track_ms,
                end_ms: end,
            });
        }
        if let Some(t) = &tracked {
            self.timings.tracking_iterations += t.iterations as u64;
            if let Some(ms) = t.fwd_ms {
                self.timings.add_time("tracking_fwd", ms);
            }
            if let Some(ms) = t.bwd_ms {
                self.timings.add_time("tracking_bwd", ms);
            }
        }
        let (pose, lost, lost_reason, iterations, converged) = match &tracked {
            Some(t) => (
                t.pose,
                t.lost,
                t.lost_reason.clone(),
                t.iterations,
                t.converged,
            ),
            None => (init, false, String::new(), 0, false),
        };
        let keyframe = match (&tracked, &self.map) {
            (None, _) => true,
            (Some(t), Some(map)) => {
                !self.pending
                    && !t.lost
                    && map.window.should_add(
                        index,
                        &t.pose,
                        t.median_depth,
                        &t.touched,
                        &self.cfg.keyframes,
                    )
            }
            (Some(_), None) => false,
        };
        if let Some(t) = &tracked
            && !t.lost
        {
            self.exposure = t.exposure;
        }
        let frame_exposure = tracked.as_ref().map_or(self.exposure, |t| t.exposure);
        if lost {
            self.lost.push(index);
        }
        let gaussians = self.map.as_ref().map_or(0, |m| m.gaussians.len as usize);
        self.trajectory.stamps.push(f.stamp);
        self.trajectory.poses.push(pose);
        let reference = match (&self.map, keyframe) {
            (Some(m), false) => m
                .window
                .newest()
                .map(|k| (k.frame, k.pose.inverse() * pose)),
            _ => None,
        };
        self.reference
            .push(reference.unwrap_or((index, Pose::identity())));
        self.prior_poses.push(f.prior_pose);
        if keyframe {
            self.keyframes.push(KeyframeRecord {
                frame: index,
                stamp: f.stamp,
                pose,
            });
            let kf = StoredKeyframe {
                frame: index,
                stamp: f.stamp,
                pose,
                touched: tracked.map(|t| t.touched).unwrap_or_default(),
                exposure: self.exposure,
                depth: f.depth,
                rgb: f.rgb,
                source: Source::Frame(index),
                semantic: f.semantic,
                observed: f.observed,
            };
            self.send_keyframe(kf)?;
        } else {
            self.held_out.offer(heldout::HeldOutFrame {
                frame: index,
                rgb: f.rgb,
                exposure: Some(frame_exposure),
                observed: f.observed,
                gt_pose: f.gt_pose,
            });
        }
        Ok(FrameResult {
            index,
            stamp: self.trajectory.stamps[index],
            pose,
            keyframe,
            lost,
            lost_reason,
            iterations,
            converged,
            gaussians,
            keyframes: self.keyframes.len(),
        })
    }

    fn send_keyframe(&mut self, kf: StoredKeyframe) -> Result<()> {
        match &mut self.mapping {
            Mapping::Inline(m) => {
                let snapshot = m.add_keyframe(kf)?;
                self.set_map(snapshot);
            }
            Mapping::Thread { to, .. } => {
                to.send(Msg::Keyframe(Box::new(kf)))
                    .map_err(|_| Error::Thread("mapping thread".into()))?;
                self.pending = true;
                self.sent += 1;
            }
            Mapping::Gone => unreachable!("mapping is only gone inside finish"),
        }
        Ok(())
    }

    /// As [`Perceiver::finish`] without the colour refinement (a run stopped early).
    pub fn finish_unrefined(mut self) -> Result<Finished> {
        self.cfg.color_refinement_iterations = 0;
        self.finish()
    }

    /// Waits for mapping, runs the end-of-run colour refinement and hands everything back.
    pub fn finish(mut self) -> Result<Finished> {
        self.settle()?;
        let mut mapper = match std::mem::replace(&mut self.mapping, Mapping::Gone) {
            Mapping::Inline(m) => *m,
            Mapping::Thread { to, join, .. } => {
                let _ = to.send(Msg::Finish);
                join.join()
                    .map_err(|_| Error::Thread("mapping thread (it panicked)".into()))?
            }
            Mapping::Gone => unreachable!("finish runs once"),
        };
        // Every keyframe's final pose (those that left the window while a snapshot was in
        // flight included).
        let poses: Vec<(usize, Pose)> = mapper
            .keyframes()
            .values()
            .map(|k| (k.frame, k.pose))
            .collect();
        self.follow_keyframes(&poses);
        let t0 = Instant::now();
        mapper.refine_colour(self.cfg.color_refinement_iterations)?;
        if self.cfg.color_refinement_iterations > 0 {
            mapper
                .timings
                .add_time("color_refinement", t0.elapsed().as_secs_f64() * 1e3);
        }
        let mut timeline = self.timeline;
        timeline.append(&mut mapper.timeline);
        timeline.sort_by(|a, b| a.start_ms.total_cmp(&b.start_ms));
        Ok(Finished {
            mapper,
            trajectory: self.trajectory,
            keyframes: self.keyframes,
            lost: self.lost,
            timings: self.timings,
            held_out: self.held_out,
            track_ms: self.track_ms,
            wait_ms: self.wait_ms,
            lag: self.lag,
            timeline,
            gpu_work: self.gpu_work,
        })
    }
}

impl Finished {
    /// The finished map on the host (with the semantic codebook when semantics ran), ready for
    /// [`crate::map::write_map`] or [`crate::map::write_ply`].
    pub fn map(&self) -> Result<MapData> {
        self.mapper.map_data(self.mapper.gaussians()?)
    }
}

/// The mapping thread: inserts each keyframe as it arrives and publishes a snapshot at once,
/// then spends the owed iterations one submission at a time, checking for the next keyframe
/// between them, publishing a snapshot every [`PUBLISH_EVERY`] iterations and a settled one
/// when the work is done. A new keyframe takes over the rest of the old one's work
/// ([`Mapper::begin_keyframe`]): the budget is the time until the next keyframe, not a count.
fn spawn_mapping(mut mapper: Mapper, max_lag: u32) -> Mapping {
    use std::sync::mpsc::TryRecvError;
    let (to, rx) = channel::<Msg>();
    let (tx, from) = channel();
    let join = std::thread::Builder::new()
        .name("xgs-mapping".into())
        .spawn(move || {
            let mut seq = 0u64;
            let mut working = false;
            let mut since_publish = 0u32;
            loop {
                let msg = if working {
                    match rx.try_recv() {
                        Ok(m) => Some(m),
                        Err(TryRecvError::Empty) => None,
                        Err(TryRecvError::Disconnected) => break,
                    }
                } else {
                    match rx.recv() {
                        Ok(m) => Some(m),
                        Err(_) => break,
                    }
                };
                let update = match msg {
                    Some(Msg::Finish) => break,
                    // Only a failure answers (the tracking side polls it like a snapshot).
                    Some(Msg::Semantics(frame, input)) => {
                        match mapper.add_semantics(frame, &input) {
                            Ok(()) => continue,
                            Err(e) => Err(e),
                        }
                    }
                    Some(Msg::Keyframe(kf)) => {
                        seq += 1;
                        since_publish = 0;
                        let r = mapper.begin_keyframe(*kf);
                        working = r.is_ok();
                        let owed = mapper.owed_iterations();
                        r.map(|snapshot| Update {
                            seq,
                            stage: Stage::Inserted,
                            owed,
                            snapshot,
                        })
                    }
                    None => match mapper.optimise_chunk(1) {
                        Ok(0) => {
                            working = false;
                            // The geometry is settled: with a semantic phase still to run,
                            // tracking need not wait for it (it never reads the logits).
                            let semantic = mapper.semantic.as_ref().is_some_and(|s| s.active());
                            if max_lag == 0 && semantic {
                                let early = mapper.snapshot().map(|snapshot| Update {
                                    seq,
                                    stage: Stage::Progress,
                                    owed: 0,
                                    snapshot,
                                });
                                if tx.send(early).is_err() {
                                    break;
                                }
                            }
                            mapper.end_keyframe().map(|snapshot| Update {
                                seq,
                                stage: Stage::Settled,
                                owed: 0,
                                snapshot,
                            })
                        }
                        Ok(owed) => {
                            since_publish += 1;
                            // Tracking may be waiting for the lag bound: publish as the
                            // mapper reaches it, and every PUBLISH_EVERY iterations besides.
                            if since_publish < PUBLISH_EVERY && owed != max_lag {
                                continue;
                            }
                            since_publish = 0;
                            mapper.snapshot().map(|snapshot| Update {
                                seq,
                                stage: Stage::Progress,
                                owed,
                                snapshot,
                            })
                        }
                        Err(e) => {
                            working = false;
                            Err(e)
                        }
                    },
                };
                if tx.send(update).is_err() {
                    break;
                }
            }
            mapper
        })
        .expect("spawning a thread only fails when the OS is out of resources");
    Mapping::Thread { to, from, join }
}
