//! `metrics.json`'s contents: what a run measured. Both the output writer and the HTML
//! report read it, so it lives below both.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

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
    /// Milliseconds over all calls.
    pub total_ms: f64,
    /// Number of timed calls.
    pub calls: u64,
}

/// `metrics.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// ATE RMSE in metres after SE(3) alignment; `None` without ground truth.
    pub ate_rmse_m: Option<f64>,
    /// Mean PSNR (dB) over keyframes (over the finite values, see `psnr_exact`), each image
    /// scored over the pixels it observes (an undistorted image's black borders are not).
    pub psnr: Option<f64>,
    /// Mean SSIM over keyframes.
    pub ssim: Option<f64>,
    /// ATE RMSE in metres after Sim(3) alignment (`evo -as`), for RGB-only runs whose scale is
    /// unobservable; `None` in the other modes.
    #[serde(default)]
    pub ate_sim3_m: Option<f64>,
    /// Keyframes rendered exactly (PSNR +∞), left out of `psnr`'s mean and counted here.
    #[serde(default)]
    pub psnr_exact: usize,
    /// `psnr` over every pixel, unobserved borders included (comparable with runs that did
    /// not know which pixels an image observes).
    #[serde(default)]
    pub psnr_all_pixels: Option<f64>,
    /// MonoGS's protocol: after the run, every non-keyframe rendered at its estimated pose
    /// against its image, exposure-compensated; mean PSNR (finite values) / SSIM.
    #[serde(default)]
    pub nonkeyframe_psnr: Option<f64>,
    /// Mean SSIM of the non-keyframes (same protocol).
    #[serde(default)]
    pub nonkeyframe_ssim: Option<f64>,
    /// Non-keyframes those two average over, and how many of them rendered exactly.
    #[serde(default)]
    pub nonkeyframes_evaluated: usize,
    /// Non-keyframes rendered exactly (PSNR +∞), left out of the mean.
    #[serde(default)]
    pub nonkeyframe_psnr_exact: usize,
    /// `nonkeyframe_psnr` over every pixel (see `psnr_all_pixels`).
    #[serde(default)]
    pub nonkeyframe_psnr_all_pixels: Option<f64>,
    /// `nonkeyframe_psnr` with each frame rendered at its ground-truth pose (aligned to the
    /// run's frame) instead of the tracked one: above `nonkeyframe_psnr`, pose error costs
    /// fidelity; at or below it, the map does.
    #[serde(default)]
    pub nonkeyframe_psnr_at_gt_pose: Option<f64>,
    /// Frames per second over the whole run.
    pub fps: f64,
    /// Frames processed.
    pub frames: usize,
    /// Keyframes taken.
    pub keyframes: usize,
    /// Gaussians in the final map.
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
    /// Wall seconds of each phase of the run (see `perceiver::online::status::Phase`), in run order.
    #[serde(default)]
    pub phases_s: Vec<(String, f64)>,
    /// What was run, when and by which xgs (for the report).
    #[serde(default)]
    pub run: Option<RunInfo>,
    /// Mean IoU of the argmax class of decoded rendered features against ground-truth classes
    /// on frames that are not keyframes (runs with semantic inputs and known classes).
    #[serde(default)]
    pub semantic_miou: Option<f64>,
    /// Tracking per frame at full rate, milliseconds: p50 / p95 / max of the tracker's wall
    /// time (render + alignment + readback) over tracked frames.
    #[serde(default)]
    pub tracking_ms: Option<Percentiles>,
    /// Bounded lag (`schedule.max_lag`): milliseconds each tracked frame waited for mapping
    /// before it was tracked (p50 / p95 / max over tracked frames).
    #[serde(default)]
    pub wait_for_map_ms: Option<Percentiles>,
    /// Mapping iterations the map each frame was tracked against still owed.
    #[serde(default)]
    pub lag_iterations: Option<Percentiles>,
    /// What both threads did when: every tracked frame and every mapping chunk.
    #[serde(default)]
    pub timeline: Vec<TimelineEvent>,
    /// Host-side GPU work of each tracked frame after the first keyframe (the tracking
    /// thread's own submissions and creations; see [`GpuWorkTally`]); `None` when no such
    /// frame was counted.
    #[serde(default)]
    pub gpu_per_tracked_frame: Option<GpuWorkPerFrame>,
    /// The camera the run used (after `downscale`): the viewer shows keyframes through it.
    #[serde(default)]
    pub camera: Option<crate::camera::Intrinsics>,
}

/// p50 / p95 / max of a set of timings (milliseconds).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest.
    pub max: f64,
    /// How many values.
    pub count: usize,
}

impl Percentiles {
    /// Of `values` (nearest-rank); `None` when empty.
    pub fn of(values: &[f64]) -> Option<Percentiles> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let rank = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Some(Percentiles {
            p50: rank(0.5),
            p95: rank(0.95),
            max: v[v.len() - 1],
            count: v.len(),
        })
    }
}

/// One span of work on one of the Perceiver's threads (the report plots them).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimelineEvent {
    /// `tracking` or `mapping`.
    pub thread: String,
    /// What ran (e.g. `frame 12`, `keyframe 5: 10 iterations`).
    pub what: String,
    /// Start, milliseconds since the Perceiver started.
    pub start_ms: f64,
    /// End, likewise.
    pub end_ms: f64,
}

/// Mean and maximum of one count over frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CountStat {
    /// Mean per frame.
    pub mean: f64,
    /// Largest frame.
    pub max: u64,
}

/// `metrics.json`'s `gpu_per_tracked_frame`: what the hot path must keep at ≤ 1 submission
/// per tracking step and no creations once warm.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GpuWorkPerFrame {
    /// Frames counted.
    pub frames: u64,
    /// Queue submissions per frame (readbacks included: each is one).
    pub submissions: CountStat,
    /// Submissions per tracking step over all counted frames (total / total steps).
    pub submissions_per_step: f64,
    /// The largest per-frame `submissions / steps`.
    pub submissions_per_step_max: f64,
    /// Buffers created per frame.
    pub buffers_created: CountStat,
    /// Bind groups created per frame.
    pub bind_groups_created: CountStat,
}

/// Accumulates per-frame [`xgs_raster::GpuCounters`] differences into a
/// [`GpuWorkPerFrame`]. Use: `let c0 = gpu.thread_counters();` before a frame's tracking,
/// `tally.add(gpu.thread_counters() - c0, steps)` after it, for frames after the first
/// keyframe; `metrics.gpu_per_tracked_frame = tally.summary()` at the end.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GpuWorkTally {
    frames: u64,
    steps: u64,
    sums: xgs_raster::GpuCounters,
    max: xgs_raster::GpuCounters,
    per_step_max: f64,
}

impl GpuWorkTally {
    /// Adds one frame's counter difference and its tracking steps.
    pub fn add(&mut self, frame: xgs_raster::GpuCounters, steps: u64) {
        self.frames += 1;
        self.steps += steps;
        self.sums.submissions += frame.submissions;
        self.sums.buffers_created += frame.buffers_created;
        self.sums.bind_groups_created += frame.bind_groups_created;
        self.max.submissions = self.max.submissions.max(frame.submissions);
        self.max.buffers_created = self.max.buffers_created.max(frame.buffers_created);
        self.max.bind_groups_created = self.max.bind_groups_created.max(frame.bind_groups_created);
        if steps > 0 {
            self.per_step_max = self
                .per_step_max
                .max(frame.submissions as f64 / steps as f64);
        }
    }

    /// The summary; `None` before any frame.
    pub fn summary(&self) -> Option<GpuWorkPerFrame> {
        if self.frames == 0 {
            return None;
        }
        let n = self.frames as f64;
        let stat = |sum: u64, max: u64| CountStat {
            mean: sum as f64 / n,
            max,
        };
        Some(GpuWorkPerFrame {
            frames: self.frames,
            submissions: stat(self.sums.submissions, self.max.submissions),
            submissions_per_step: if self.steps > 0 {
                self.sums.submissions as f64 / self.steps as f64
            } else {
                0.0
            },
            submissions_per_step_max: self.per_step_max,
            buffers_created: stat(self.sums.buffers_created, self.max.buffers_created),
            bind_groups_created: stat(self.sums.bind_groups_created, self.max.bind_groups_created),
        })
    }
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

    /// Adds `other`'s component times to these.
    pub fn absorb(&mut self, other: Metrics) {
        for (k, v) in other.timings_ms {
            let t = self.timings_ms.entry(k).or_default();
            t.total_ms += v.total_ms;
            t.calls += v.calls;
        }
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
        m.psnr_all_pixels = opt(m.psnr_all_pixels);
        m.nonkeyframe_psnr_all_pixels = opt(m.nonkeyframe_psnr_all_pixels);
        m.nonkeyframe_psnr_at_gt_pose = opt(m.nonkeyframe_psnr_at_gt_pose);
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

#[cfg(test)]
mod tests {
    use super::*;
    use xgs_raster::GpuCounters;

    #[test]
    fn tally_reports_mean_max_and_per_step_ratio() {
        let mut t = GpuWorkTally::default();
        assert_eq!(t.summary(), None);
        let c = |s, b, g| GpuCounters {
            submissions: s,
            buffers_created: b,
            bind_groups_created: g,
        };
        t.add(c(12, 0, 0), 10);
        t.add(c(30, 2, 5), 20);
        let s = t.summary().expect("two frames");
        assert_eq!(s.frames, 2);
        assert_eq!(
            s.submissions,
            CountStat {
                mean: 21.0,
                max: 30
            }
        );
        assert_eq!(s.buffers_created, CountStat { mean: 1.0, max: 2 });
        assert_eq!(s.bind_groups_created, CountStat { mean: 2.5, max: 5 });
        assert_eq!(s.submissions_per_step, 42.0 / 30.0);
        assert_eq!(s.submissions_per_step_max, 1.5);
        let json = serde_json::to_string(&Metrics {
            gpu_per_tracked_frame: Some(s),
            ..Default::default()
        })
        .expect("serialises");
        let back: Metrics = serde_json::from_str(&json).expect("reads back");
        assert_eq!(back.gpu_per_tracked_frame, Some(s));
    }
}
