//! The frame loop: [`Perceiver::process`] prepares a frame, waits for a map it may track
//! against ([`super::scheduler`]), tracks it ([`crate::perceiver::tracking::tracker`]), decides whether it is a
//! keyframe, and hands it to mapping ([`crate::perceiver::mapping::mapper`]) or keeps it for the held-out
//! evaluation. It owns the trajectory, and moves it with every snapshot's bundle-adjusted
//! keyframes.

use std::sync::Arc;
use std::time::Instant;

use xgs_raster::GpuContext;

use super::heldout::{HeldOut, HeldOutFrame};
use super::pose_book::{FrameTimes, PoseBook, TrackingClock};
use super::results::{Finished, FrameResult, Resumed};
use super::scheduler::Scheduler;
use crate::camera::Intrinsics;
use crate::error::Source;
use crate::io::Frame;
use crate::io::frame::SemanticInput;
use crate::io::trajectory::Trajectory;
use crate::map::MapData;
use crate::perceiver::config::SlamConfig;
use crate::perceiver::files::metrics::Metrics;
use crate::perceiver::files::outputs::KeyframeRecord;
use crate::perceiver::frame::exposure::Exposure;
use crate::perceiver::frame::prepared_frame::PreparedFrame;
use crate::perceiver::mapping::mapper::{Mapper, StoredKeyframe};
use crate::perceiver::mapping::snapshot::MapSnapshot;
use crate::perceiver::tracking::tracker::{Tracked, Tracker};
use crate::se3::Pose;
use crate::se3::pose_finite;
use crate::{Error, Result};

/// Frames lost in a row before tracking also tries from the window's keyframes.
const RELOCALISE_AFTER: usize = 2;
/// Keyframes a relocalisation tries, nearest the last tracked pose first.
const RELOCALISE_KEYFRAMES: usize = 4;

/// Online Gaussian-splatting SLAM, one frame at a time: [`Perceiver::new`], then
/// [`Perceiver::process`] for every frame in order, then [`Perceiver::finish`].
pub struct Perceiver {
    gpu: GpuContext,
    cfg: SlamConfig,
    intrinsics: Intrinsics,
    tracker: Tracker,
    scheduler: Scheduler,
    /// The exposure the next frame starts from: the newest tracked frame's fit.
    exposure: Exposure,
    /// The clock of the timeline (the mapper's).
    epoch: Instant,
    clock: TrackingClock,
    book: PoseBook,
    prior_poses: Vec<Option<Pose>>,
    lost: Vec<usize>,
    held_out: HeldOut,
}

impl Perceiver {
    /// A Perceiver for frames of `intrinsics`'s size (undistorted), under `cfg` (validated
    /// here). With `cfg.parallel` it starts the mapping thread. `cfg.downscale` is applied by
    /// [`super::run::run`], not here: frames given to [`Perceiver::process`] must already be at
    /// `intrinsics`'s size.
    pub fn new(gpu: &GpuContext, intrinsics: &Intrinsics, cfg: &SlamConfig) -> Result<Perceiver> {
        cfg.validate()?;
        let mapper = Mapper::new(gpu, intrinsics, cfg);
        Ok(Self::with_mapper(gpu, intrinsics, cfg, mapper, None))
    }

    fn with_mapper(
        gpu: &GpuContext,
        intrinsics: &Intrinsics,
        cfg: &SlamConfig,
        mapper: Mapper,
        map: Option<Arc<MapSnapshot>>,
    ) -> Perceiver {
        let epoch = mapper.stats.epoch;
        Perceiver {
            gpu: gpu.clone(),
            cfg: cfg.clone(),
            intrinsics: *intrinsics,
            tracker: Tracker::new(gpu, intrinsics, &cfg.tracking, cfg.mode),
            scheduler: Scheduler::new(mapper, cfg.parallel, &cfg.schedule, map),
            exposure: Exposure::default(),
            epoch,
            clock: TrackingClock::default(),
            book: PoseBook::default(),
            prior_poses: Vec::new(),
            lost: Vec::new(),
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
        mapper.stats.timings = Metrics::default();
        let mut p = Self::with_mapper(gpu, intrinsics, cfg, mapper, Some(snapshot));
        prior_poses.resize(trajectory.poses.len(), None);
        p.prior_poses = prior_poses;
        p.tracker.restore_losses(&tracking_losses);
        p.held_out = held_out;
        p.clock.timings.tracking_iterations = tracking_iterations;
        // Checkpoints keep poses, not references: restored frames stay where they are.
        p.book = PoseBook {
            reference: (0..trajectory.poses.len())
                .map(|i| (i, Pose::identity()))
                .collect(),
            trajectory,
            keyframes,
        };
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
        let taken = self.scheduler.poll()?;
        self.book.follow(&taken);
        match self.scheduler.map() {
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
        if !self.book.keyframes.iter().any(|k| k.frame == frame) {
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
        self.scheduler.add_semantics(frame, input)
    }

    /// Frames processed so far.
    pub fn frames(&self) -> usize {
        self.book.trajectory.poses.len()
    }

    /// Keyframes so far.
    pub fn keyframes(&self) -> &[KeyframeRecord] {
        &self.book.keyframes
    }

    /// Estimated poses of the frames so far.
    pub fn trajectory(&self) -> &Trajectory {
        &self.book.trajectory
    }

    /// Frames where tracking was lost so far.
    pub fn lost_frames(&self) -> &[usize] {
        &self.lost
    }

    /// Tracking iterations over every frame so far.
    pub fn tracking_iterations(&self) -> u64 {
        self.clock.timings.tracking_iterations
    }

    /// The tracker's recent final losses (checkpoints keep them).
    pub fn tracking_losses(&self) -> Vec<f32> {
        self.tracker.recent_losses()
    }

    /// The newest snapshot, if mapping has caught up with every keyframe (what a consistent
    /// checkpoint needs).
    pub fn settled_map(&self) -> Option<&Arc<MapSnapshot>> {
        self.scheduler.settled_map()
    }

    /// The newest map snapshot tracking uses, if there is a map yet (it may still be
    /// optimising: see [`Perceiver::settled_map`]).
    pub fn current_map(&self) -> Option<&Arc<MapSnapshot>> {
        self.scheduler.map()
    }

    /// Tracking's wall milliseconds per tracked frame.
    pub fn tracking_times(&self) -> &[f64] {
        &self.clock.track_ms
    }

    /// Wall milliseconds each tracked frame waited for mapping before it was tracked.
    pub fn wait_times(&self) -> &[f64] {
        &self.clock.wait_ms
    }

    /// Waits until mapping has spent every iteration it owes (the mapper is idle).
    pub fn settle(&mut self) -> Result<()> {
        let taken = self.scheduler.settle()?;
        self.book.follow(&taken);
        Ok(())
    }

    /// Tracks one frame, and maps it if it becomes a keyframe. Frames must come in stream
    /// order and at the size of the intrinsics given to [`Perceiver::new`], with the
    /// inputs the mode needs (depth for RGB-D, a prior for RGB + prior); else an error naming
    /// the frame's file.
    pub fn process(&mut self, frame: Frame) -> Result<FrameResult> {
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        let f = PreparedFrame::new(frame, w, h, self.cfg.mode)?;
        let index = self.frames();
        let taken = self.scheduler.poll()?;
        self.book.follow(&taken);
        let t0 = Instant::now();
        let taken = self.scheduler.wait_until_ready()?;
        self.book.follow(&taken);
        let waited_ms = t0.elapsed().as_secs_f64() * 1e3;
        let init = self.initial_pose(f.prior_pose.as_ref(), f.gt_pose.as_ref());
        if let Some(why) = f.unusable.clone() {
            // Nothing of it is tracked, mapped or evaluated; the pose is the guess.
            let mut result = self.record(index, &f, None, &init, false);
            self.lost.push(index);
            (result.lost, result.lost_reason) = (true, why);
            return Ok(result);
        }
        let tracked = self.track(index, &f, &init, waited_ms)?;
        let keyframe = self.is_keyframe(index, tracked.as_ref());
        let result = self.record(index, &f, tracked.as_ref(), &init, keyframe);
        self.hand_over(index, f, tracked, keyframe)?;
        Ok(result)
    }

    /// The initial pose of the next frame: the prior's relative motion when this and the
    /// previous frame have prior poses, else constant velocity between the last two tracked
    /// frames (the first frame: below). After a lost frame the guess restarts from the last
    /// tracked pose: extrapolating from a lost frame's guess compounds the motion frame after
    /// frame, until the pose is not finite.
    fn initial_pose(&self, prior: Option<&Pose>, gt: Option<&Pose>) -> Pose {
        let poses = &self.book.trajectory.poses;
        let Some(last) = poses.last() else {
            // As MonoGS: the first frame anchors the map in the ground truth's frame when there
            // is one (so the trajectory plots over it unaligned), else at the origin.
            return gt.copied().unwrap_or_else(Pose::identity);
        };
        let good = self.last_tracked();
        if let (Some(p), Some(Some(prev_p))) = (prior, self.prior_poses.last()) {
            let guess = last * (prev_p.inverse() * p);
            if pose_finite(&guess) {
                return guess;
            }
        }
        let n = poses.len();
        let Some(good) = good.filter(|&g| g + 1 == n) else {
            return good.map_or(*last, |g| poses[g]);
        };
        if good == 0 || self.lost.last() == Some(&(good - 1)) {
            return *last;
        }
        let guess = last * (poses[good - 1].inverse() * last);
        if pose_finite(&guess) { guess } else { *last }
    }

    /// How many of the latest frames were lost, one after another.
    fn lost_in_a_row(&self) -> usize {
        let n = self.book.trajectory.poses.len();
        self.last_tracked().map_or(n, |i| n - 1 - i)
    }

    /// Tracking from each window keyframe's pose, nearest the last tracked pose first (at most
    /// [`RELOCALISE_KEYFRAMES`]): the first that holds replaces `lost`, the frame's lost
    /// result. After frames lost in a row the camera may be anywhere the map has seen.
    fn relocalise(
        &mut self,
        map: &Arc<MapSnapshot>,
        f: &PreparedFrame,
        last: Option<&Pose>,
        exposure: Exposure,
        lost: Tracked,
    ) -> Result<Tracked> {
        let mut starts: Vec<Pose> = map.window.poses().into_iter().map(|(_, p)| p).collect();
        if let Some(l) = last {
            let d = |p: &Pose| (p.translation.vector - l.translation.vector).norm();
            starts.sort_by(|a, b| d(a).total_cmp(&d(b)));
        }
        let mut iterations = lost.iterations;
        for start in starts.iter().take(RELOCALISE_KEYFRAMES) {
            let mut t = self.tracker.track(map, f, start, None, exposure)?;
            iterations += t.iterations;
            if !t.lost {
                t.iterations = iterations;
                return Ok(t);
            }
        }
        Ok(Tracked { iterations, ..lost })
    }

    /// The newest frame tracking held (or the first frame, which anchors the map).
    fn last_tracked(&self) -> Option<usize> {
        let n = self.book.trajectory.poses.len();
        (0..n).rev().find(|i| self.lost.binary_search(i).is_err())
    }

    /// Tracks the frame against the newest snapshot (none before the first keyframe is
    /// mapped) and clocks it.
    fn track(
        &mut self,
        index: usize,
        f: &PreparedFrame,
        init: &Pose,
        waited_ms: f64,
    ) -> Result<Option<Tracked>> {
        let t0 = Instant::now();
        let c0 = self.gpu.thread_counters();
        let Some(map) = self.scheduler.map().cloned() else {
            self.clock.timings.add_time("tracking", 0.0);
            return Ok(None);
        };
        // A lost frame's pose is only a guess: retries start from the last tracked one.
        let last = self.last_tracked().map(|i| self.book.trajectory.poses[i]);
        let mut t = self
            .tracker
            .track(&map, f, init, last.as_ref(), self.exposure)?;
        if t.lost && self.lost_in_a_row() >= RELOCALISE_AFTER {
            t = self.relocalise(&map, f, last.as_ref(), self.exposure, t)?;
        }
        let track_ms = t0.elapsed().as_secs_f64() * 1e3;
        self.clock
            .timings
            .absorb(std::mem::take(&mut self.tracker.timings));
        let work = self.gpu.thread_counters() - c0;
        self.clock.gpu_work(&map, work, t.iterations);
        self.clock.timings.add_time("tracking", track_ms);
        let times = FrameTimes {
            index,
            track_ms,
            waited_ms,
            lag: self.scheduler.current_lag(),
            end_ms: self.epoch.elapsed().as_secs_f64() * 1e3,
        };
        self.clock.tracked(&times, &t);
        Ok(Some(t))
    }

    /// The first frame is a keyframe; later ones when the window's policy says so, tracking
    /// held, and no keyframe is waiting for its insertion.
    fn is_keyframe(&self, index: usize, tracked: Option<&Tracked>) -> bool {
        match (tracked, self.scheduler.map()) {
            (None, _) => true,
            (Some(t), Some(map)) => {
                !self.scheduler.pending()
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
        }
    }

    /// Books the frame: its pose and reference keyframe, the exposure the next frame starts
    /// from, lost frames and keyframe records.
    fn record(
        &mut self,
        index: usize,
        f: &PreparedFrame,
        tracked: Option<&Tracked>,
        init: &Pose,
        keyframe: bool,
    ) -> FrameResult {
        if let Some(t) = tracked.filter(|t| !t.lost) {
            self.exposure = t.exposure;
        }
        let pose = tracked.map_or(*init, |t| t.pose);
        let lost = tracked.is_some_and(|t| t.lost);
        if lost {
            self.lost.push(index);
        }
        let map = self.scheduler.map();
        let reference = map
            .filter(|_| !keyframe)
            .and_then(|m| m.window.newest())
            .map_or((index, Pose::identity()), |k| {
                (k.frame, k.pose.inverse() * pose)
            });
        let gaussians = map.map_or(0, |m| m.gaussians.len as usize);
        let before = self.last_tracked();
        self.book.reference.push(reference);
        self.book.trajectory.stamps.push(f.stamp);
        self.book.trajectory.poses.push(pose);
        self.prior_poses.push(f.prior_pose);
        if tracked.is_some_and(|t| !t.lost)
            && let Some(j) = before.filter(|&j| j + 1 < index)
        {
            self.book.fill_gap(j, index);
        }
        if keyframe {
            self.book.keyframes.push(KeyframeRecord {
                frame: index,
                stamp: f.stamp,
                pose,
            });
        }
        FrameResult {
            index,
            stamp: f.stamp,
            pose,
            keyframe,
            lost,
            lost_reason: tracked.map(|t| t.lost_reason.clone()).unwrap_or_default(),
            iterations: tracked.map_or(0, |t| t.iterations),
            converged: tracked.is_some_and(|t| t.converged),
            gaussians,
            keyframes: self.book.keyframes.len(),
        }
    }

    /// A keyframe goes to mapping; any other frame to the held-out evaluation.
    fn hand_over(
        &mut self,
        index: usize,
        f: PreparedFrame,
        tracked: Option<Tracked>,
        keyframe: bool,
    ) -> Result<()> {
        let pose = self.book.trajectory.poses[index];
        if !keyframe {
            self.held_out.offer(HeldOutFrame {
                frame: index,
                rgb: f.rgb,
                exposure: Some(tracked.map_or(self.exposure, |t| t.exposure)),
                observed: f.observed,
                gt_pose: f.gt_pose,
            });
            return Ok(());
        }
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
        let taken = self.scheduler.send_keyframe(kf)?;
        self.book.follow(&taken);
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
        let mut mapper = self.scheduler.finish()?;
        // Every keyframe's final pose (those that left the window while a snapshot was in
        // flight included).
        let poses: Vec<(usize, Pose)> = mapper
            .keyframes()
            .values()
            .map(|k| (k.frame, k.pose))
            .collect();
        self.book.follow_keyframes(&poses);
        let iterations = self.cfg.color_refinement_iterations;
        let t0 = Instant::now();
        mapper.refine_colour(iterations)?;
        if iterations > 0 {
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            mapper.stats.timings.add_time("color_refinement", ms);
        }
        let clock = self.clock;
        let mut timeline = clock.timeline;
        timeline.append(&mut mapper.stats.timeline);
        timeline.sort_by(|a, b| a.start_ms.total_cmp(&b.start_ms));
        Ok(Finished {
            mapper,
            trajectory: self.book.trajectory,
            keyframes: self.book.keyframes,
            lost: self.lost,
            timings: clock.timings,
            held_out: self.held_out,
            track_ms: clock.track_ms,
            wait_ms: clock.wait_ms,
            lag: clock.lag,
            timeline,
            gpu_work: clock.gpu_work,
        })
    }
}
