//! What the frame loop hands back: each frame's [`FrameResult`], the state a checkpoint
//! restores ([`Resumed`]) and a finished run ([`Finished`]).

use std::sync::Arc;

use super::heldout::HeldOut;
use crate::Result;
use crate::io::trajectory::Trajectory;
use crate::map::MapData;
use crate::perceiver::files::metrics::{GpuWorkTally, Metrics, TimelineEvent};
use crate::perceiver::files::outputs::KeyframeRecord;
use crate::perceiver::mapping::mapper::Mapper;
use crate::perceiver::mapping::snapshot::MapSnapshot;
use crate::se3::Pose;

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
    /// [`Tracker::recent_losses`](crate::perceiver::Tracker::recent_losses) at the checkpoint.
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
    /// Tracking's timers (mapping's are in `mapper.stats.timings`).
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
    pub timeline: Vec<TimelineEvent>,
    /// The tracking thread's GPU work per frame (frames against an unchanged snapshot).
    pub gpu_work: GpuWorkTally,
}

impl Finished {
    /// The finished map on the host (with the semantic codebook when semantics ran), ready for
    /// [`crate::map::write_map`] or [`crate::map::write_ply`].
    pub fn map(&self) -> Result<MapData> {
        self.mapper.map_data(self.mapper.gaussians()?)
    }

    /// Adds tracking's, mapping's and the semantic phase's timers to `metrics`.
    pub fn add_timings(&self, metrics: &mut Metrics) {
        let semantic = self
            .mapper
            .semantic
            .iter()
            .flat_map(|s| &s.timings.timings_ms);
        for (k, v) in self
            .timings
            .timings_ms
            .iter()
            .chain(&self.mapper.stats.timings.timings_ms)
            .chain(semantic)
        {
            let t = metrics.timings_ms.entry(k.clone()).or_default();
            t.total_ms += v.total_ms;
            t.calls += v.calls;
        }
    }
}
