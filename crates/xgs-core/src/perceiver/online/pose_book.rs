//! The frame loop's books: every frame's pose, tied to the keyframe it was tracked against so
//! that bundle adjustment moves it ([`PoseBook`]), and what tracking measures of itself
//! ([`TrackingClock`]).

use std::sync::Arc;

use super::scheduler::Taken;
use crate::io::trajectory::Trajectory;
use crate::perceiver::files::metrics::{GpuWorkTally, Metrics, TimelineEvent};
use crate::perceiver::files::outputs::KeyframeRecord;
use crate::perceiver::mapping::snapshot::MapSnapshot;
use crate::perceiver::tracking::tracker::Tracked;
use crate::se3::Pose;

/// What the tracking side measures of itself.
#[derive(Default)]
pub(super) struct TrackingClock {
    /// Tracking's timers and iteration count.
    pub(super) timings: Metrics,
    /// Wall milliseconds of every tracked frame, what it waited for mapping first (bounded
    /// lag), and the iterations its map still owed.
    pub(super) track_ms: Vec<f64>,
    pub(super) wait_ms: Vec<f64>,
    pub(super) lag: Vec<f64>,
    pub(super) timeline: Vec<TimelineEvent>,
    /// The GPU work per frame tracked against an unchanged snapshot (a new snapshot rebinds
    /// its buffers once), and the snapshot the previous frame used.
    pub(super) gpu_work: GpuWorkTally,
    pub(super) last_snapshot: Option<Arc<MapSnapshot>>,
}

/// One tracked frame's measurements.
pub(super) struct FrameTimes {
    pub(super) index: usize,
    pub(super) track_ms: f64,
    pub(super) waited_ms: f64,
    pub(super) lag: u32,
    /// Milliseconds since the timeline's epoch at the end of tracking.
    pub(super) end_ms: f64,
}

impl TrackingClock {
    pub(super) fn span(&mut self, what: String, start_ms: f64, end_ms: f64) {
        self.timeline.push(TimelineEvent {
            thread: "tracking".into(),
            what,
            start_ms,
            end_ms,
        });
    }

    pub(super) fn tracked(&mut self, t: &FrameTimes, tracked: &Tracked) {
        self.track_ms.push(t.track_ms);
        self.wait_ms.push(t.waited_ms);
        self.lag.push(f64::from(t.lag));
        let start = t.end_ms - t.track_ms;
        if t.waited_ms > 0.05 {
            self.timings.add_time("wait_for_map", t.waited_ms);
            let what = format!("frame {}: wait for map", t.index);
            self.span(what, start - t.waited_ms, start);
        }
        self.span(format!("frame {}", t.index), start, t.end_ms);
        self.timings.tracking_iterations += u64::from(tracked.iterations);
        if let Some(ms) = tracked.fwd_ms {
            self.timings.add_time("tracking_fwd", ms);
        }
        if let Some(ms) = tracked.bwd_ms {
            self.timings.add_time("tracking_bwd", ms);
        }
    }

    /// Counts the GPU work of a frame tracked against `map` when the previous frame used it too.
    pub(super) fn gpu_work(
        &mut self,
        map: &Arc<MapSnapshot>,
        work: xgs_raster::gpu::GpuCounters,
        steps: u32,
    ) {
        if self
            .last_snapshot
            .as_ref()
            .is_some_and(|m| Arc::ptr_eq(m, map))
        {
            self.gpu_work.add(work, u64::from(steps));
        }
        self.last_snapshot = Some(map.clone());
    }
}

/// Every frame's pose and every keyframe's, kept so that bundle adjustment moving a keyframe
/// moves the frames tracked against it (ORB-SLAM's trajectory convention).
#[derive(Default)]
pub(super) struct PoseBook {
    pub(super) trajectory: Trajectory,
    /// Per frame: the keyframe it was tracked against and its pose relative to that
    /// keyframe's. A keyframe references itself.
    pub(super) reference: Vec<(usize, Pose)>,
    pub(super) keyframes: Vec<KeyframeRecord>,
}

impl PoseBook {
    /// Once frame `i` is tracked after lost frames `j+1..i` (frame `j` the last tracked one
    /// before them), their poses — until now the guess they were left at — become the
    /// geodesic interpolation between frames `j` and `i`, tied to `i`'s keyframe: the camera
    /// went from one to the other, and a lost frame's guess says nothing better.
    pub(super) fn fill_gap(&mut self, j: usize, i: usize) {
        let (a, b) = (self.trajectory.poses[j], self.trajectory.poses[i]);
        let (kf, rel_i) = self.reference[i];
        let kf_pose = b * rel_i.inverse();
        for k in j + 1..i {
            let t = (k - j) as f64 / (i - j) as f64;
            let pose = crate::se3::interpolate(&a, &b, t);
            self.trajectory.poses[k] = pose;
            self.reference[k] = (kf, kf_pose.inverse() * pose);
        }
    }

    /// Moves the trajectory with each snapshot's window, in order.
    pub(super) fn follow(&mut self, taken: &Taken) {
        for snapshot in taken {
            self.follow_keyframes(&snapshot.window.poses());
        }
    }

    /// Moves every keyframe in `poses` (frame, refined camera-to-world) and the frames
    /// tracked against it to its refined pose.
    pub(super) fn follow_keyframes(&mut self, poses: &[(usize, Pose)]) {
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
}
