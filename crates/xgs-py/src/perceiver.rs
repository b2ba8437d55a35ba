//! `xgs._xgs.Perceiver`: the Rust front door (`xgs_core::Perceiver`) frame by frame from NumPy
//! arrays. Frames are checked (dtype, shape, finiteness here; sizes and values again by
//! xgs-core for every frame) and processed on a worker thread while Python waits with the GIL
//! released, handling Ctrl-C: `KeyboardInterrupt` comes back within 50 ms and the frame
//! finishes in the background, so the Perceiver stays usable (the next call waits for it).
//! The Python class `xgs.Perceiver` wraps this one and runs the callbacks.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use xgs_core::io::FrameArrays;
use xgs_core::perceiver::files::metrics::{Metrics, RunInfo, utc_string};
use xgs_core::perceiver::online::results::Finished;
use xgs_core::perceiver::online::run::{FinishedOutputs, write_finished};
use xgs_core::perceiver::online::status::{PhaseClock, RunStatus};
use xgs_core::{Intrinsics, SlamConfig, Trajectory};

use crate::convert;
use crate::errors::{self, value};
use crate::gpu;
use crate::map::Map;

/// What happened to one frame.
#[pyclass(module = "xgs", frozen, get_all)]
pub struct FrameResult {
    /// Position in the stream (0-based).
    pub index: usize,
    /// The frame's timestamp (seconds).
    pub timestamp: f64,
    /// Estimated camera-to-world pose, 4×4 (OpenCV camera axes).
    pub pose: [[f64; 4]; 4],
    /// The frame became a keyframe.
    pub keyframe: bool,
    /// Tracking failed on this frame.
    pub lost: bool,
    /// Why (empty when not lost).
    pub lost_reason: String,
    /// Tracking iterations spent on it (0 for the first frame).
    pub iterations: u32,
    /// Tracking converged.
    pub converged: bool,
    /// Gaussians in the map tracking used.
    pub gaussians: usize,
    /// Keyframes so far.
    pub keyframes: usize,
}

#[pymethods]
impl FrameResult {
    fn __repr__(&self) -> String {
        format!(
            "FrameResult(index={}, keyframe={}, lost={}, iterations={}, gaussians={})",
            self.index, self.keyframe, self.lost, self.iterations, self.gaussians
        )
    }
}

struct State {
    perceiver: Option<xgs_core::Perceiver>,
    finished: Option<Finished>,
    ground_truth: Trajectory,
    /// Wall time inside `process` (for FPS).
    loop_s: f64,
    /// Timers of the Python side (callbacks), merged into the metrics.
    extra: Metrics,
    saved: bool,
}

/// Online SLAM from arrays (see `xgs.Perceiver`, the Python class around this one).
#[pyclass(module = "xgs", frozen)]
pub struct Perceiver {
    state: Arc<Mutex<State>>,
    intrinsics: Intrinsics,
    cfg: SlamConfig,
    gpu: xgs_core::GpuContext,
}

fn lock(s: &Mutex<State>) -> std::sync::MutexGuard<'_, State> {
    s.lock().unwrap_or_else(|p| p.into_inner())
}

impl Perceiver {
    fn metrics(&self, st: &State, f: &Finished) -> Metrics {
        let frames = f.trajectory.poses.len();
        let mut m = Metrics {
            fps: if st.loop_s > 0.0 {
                frames as f64 / st.loop_s
            } else {
                0.0
            },
            frames,
            keyframes: f.keyframes.len(),
            lost_frames: f.lost.clone(),
            tracking_iterations: f.timings.tracking_iterations,
            device: Some(self.gpu.describe()),
            timings_ms: st.extra.timings_ms.clone(),
            run: Some(RunInfo {
                sequence: "frames from Python (xgs.Perceiver)".into(),
                command_line: "xgs.Perceiver".into(),
                date_utc: utc_string(std::time::SystemTime::now()),
                xgs_version: format!("xgs {}", env!("CARGO_PKG_VERSION")),
                config_toml: self.cfg.to_toml_string(),
            }),
            ..Default::default()
        };
        m.notes.extend(st.extra.notes.iter().cloned());
        m
    }
}

#[pymethods]
impl Perceiver {
    /// `Perceiver(intrinsics: dict, config=None | dict | path, mode=None, adapter=None)`.
    #[new]
    #[pyo3(signature = (intrinsics, config=None, mode=None, adapter=None))]
    fn new(
        py: Python<'_>,
        intrinsics: &Bound<'_, PyDict>,
        config: Option<&Bound<'_, PyAny>>,
        mode: Option<&str>,
        adapter: Option<&str>,
    ) -> PyResult<Perceiver> {
        let k = convert::intrinsics(intrinsics)?;
        let mut cfg = convert::config(py, config)?;
        if let Some(m) = mode {
            cfg.mode = convert::mode(m)?;
        }
        if cfg.downscale != 1 {
            return Err(value(format!(
                "config: downscale = {} applies to sequences read from files (xgs.run); give the Perceiver frames at the intrinsics' size",
                cfg.downscale
            )));
        }
        let gpu = gpu::context(py, adapter)?;
        let (g, c) = (gpu.clone(), cfg.clone());
        let p = py
            .detach(move || xgs_core::Perceiver::new(&g, &k, &c))
            .map_err(errors::core)?;
        Ok(Perceiver {
            state: Arc::new(Mutex::new(State {
                perceiver: Some(p),
                finished: None,
                ground_truth: Trajectory::default(),
                loop_s: 0.0,
                extra: Metrics::default(),
                saved: false,
            })),
            intrinsics: k,
            cfg,
            gpu,
        })
    }

    /// The camera as a dict (fx, fy, cx, cy, width, height).
    #[getter]
    fn intrinsics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        convert::intrinsics_dict(py, &self.intrinsics)
    }

    /// The mode: "rgbd", "rgb_prior" or "rgb".
    #[getter]
    fn mode(&self) -> &'static str {
        self.cfg.mode.name()
    }

    /// The configuration in effect, as TOML.
    #[getter]
    fn config_toml(&self) -> String {
        self.cfg.to_toml_string()
    }

    /// Frames processed so far.
    #[getter]
    fn frames(&self) -> usize {
        let st = lock(&self.state);
        match (&st.perceiver, &st.finished) {
            (Some(p), _) => p.frames(),
            (None, Some(f)) => f.trajectory.poses.len(),
            _ => 0,
        }
    }

    /// Tracks one frame (and maps it when it becomes a keyframe); see `xgs.Perceiver.process`.
    #[pyo3(signature = (rgb, depth=None, timestamp=None, prior_depth=None, prior_pose=None, features=None, gt_pose=None))]
    #[allow(clippy::too_many_arguments)]
    fn process(
        &self,
        py: Python<'_>,
        rgb: &Bound<'_, PyAny>,
        depth: Option<&Bound<'_, PyAny>>,
        timestamp: Option<f64>,
        prior_depth: Option<&Bound<'_, PyAny>>,
        prior_pose: Option<&Bound<'_, PyAny>>,
        features: Option<&Bound<'_, PyAny>>,
        gt_pose: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<FrameResult> {
        let (w, h, rgb) = convert::rgb(rgb)?;
        let arrays = FrameArrays {
            index: 0,
            timestamp: 0.0,
            width: w,
            height: h,
            rgb: Some(rgb),
            depth: depth
                .map(|d| convert::depth("depth", d, (w, h)))
                .transpose()?,
            prior_depth: prior_depth
                .map(|d| convert::depth("prior_depth", d, (w, h)))
                .transpose()?,
            prior_pose: prior_pose
                .map(|p| convert::pose("prior_pose", p))
                .transpose()?,
            gt_pose: gt_pose.map(|p| convert::pose("gt_pose", p)).transpose()?,
            semantic: features.map(convert::semantic).transpose()?,
        };
        let state = self.state.clone();
        let work = move || -> xgs_core::Result<xgs_core::FrameResult> {
            let t0 = Instant::now();
            let mut st = lock(&state);
            let Some(p) = st.perceiver.as_mut() else {
                return Err(xgs_core::Error::Config(
                    "the Perceiver is finished: process() after finish()".into(),
                ));
            };
            let index = p.frames();
            let mut arrays = arrays;
            arrays.index = index;
            arrays.timestamp = timestamp.unwrap_or(index as f64 / 30.0);
            if let Some(last) = p.trajectory().stamps.last()
                && arrays.timestamp <= *last
            {
                return Err(xgs_core::Error::invalid(
                    arrays.source(),
                    format!(
                        "timestamp {} is not after the previous frame's {last}",
                        arrays.timestamp
                    ),
                ));
            }
            let gt = arrays.gt_pose;
            let frame = arrays.into_frame()?;
            let stamp = frame.timestamp;
            let r = p.process(frame)?;
            if let Some(g) = gt {
                st.ground_truth.stamps.push(stamp);
                st.ground_truth.poses.push(g);
            }
            st.loop_s += t0.elapsed().as_secs_f64();
            Ok(r)
        };
        let r = gpu::interruptible(py, work)?.map_err(errors::input)?;
        Ok(FrameResult {
            index: r.index,
            timestamp: r.stamp,
            pose: convert::pose_matrix(&r.pose),
            keyframe: r.keyframe,
            lost: r.lost,
            lost_reason: r.lost_reason,
            iterations: r.iterations,
            converged: r.converged,
            gaussians: r.gaussians,
            keyframes: r.keyframes,
        })
    }

    /// The semantic input of keyframe `frame`, computed after it was processed (the
    /// asynchronous encoder): features as in `process`.
    fn add_semantics(
        &self,
        py: Python<'_>,
        frame: usize,
        features: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let input = convert::semantic(features)?;
        let state = self.state.clone();
        let work = move || -> xgs_core::Result<()> {
            let mut st = lock(&state);
            match st.perceiver.as_mut() {
                Some(p) => p.add_semantics(frame, input),
                None => Err(xgs_core::Error::Config(
                    "the Perceiver is finished: add_semantics() after finish()".into(),
                )),
            }
        };
        gpu::interruptible(py, work)?.map_err(errors::input)
    }

    /// Adds `ms` to the timer `name` (`calls` calls) of the metrics (the callbacks' cost).
    fn add_timing(&self, name: &str, ms: f64, calls: u64) {
        let mut st = lock(&self.state);
        let t = st.extra.timings_ms.entry(name.to_string()).or_default();
        t.total_ms += ms;
        t.calls += calls;
    }

    /// Adds a line to the metrics' notes.
    fn add_note(&self, note: String) {
        lock(&self.state).extra.notes.push(note);
    }

    /// The current map: the newest snapshot tracking uses (geometry only: semantics come
    /// with `finish()`), or the final map once finished; `None` before the first keyframe is
    /// mapped.
    fn map(&self, py: Python<'_>) -> PyResult<Option<Map>> {
        let state = self.state.clone();
        let data = gpu::interruptible(py, move || -> xgs_core::Result<_> {
            let mut st = lock(&state);
            if let Some(f) = &st.finished {
                return f.map().map(Some);
            }
            match st.perceiver.as_mut() {
                Some(p) => p.map_snapshot(),
                None => Ok(None),
            }
        })?
        .map_err(errors::core)?;
        Ok(data.map(Map::new))
    }

    /// Waits for mapping, runs the colour refinement (`refine=False` skips it) and returns
    /// `(map, metrics)`. Idempotent: later calls return the same map and metrics.
    #[pyo3(signature = (refine=true))]
    fn finish<'py>(&self, py: Python<'py>, refine: bool) -> PyResult<(Map, Bound<'py, PyAny>)> {
        let state = self.state.clone();
        let data = gpu::interruptible(py, move || -> xgs_core::Result<_> {
            let mut st = lock(&state);
            if st.finished.is_none() {
                let p = st
                    .perceiver
                    .take()
                    .ok_or_else(|| xgs_core::Error::Invariant("no Perceiver".into()))?;
                st.finished = Some(if refine {
                    p.finish()?
                } else {
                    p.finish_unrefined()?
                });
            }
            match &st.finished {
                Some(f) => f.map(),
                None => Err(xgs_core::Error::Invariant("not finished".into())),
            }
        })?
        .map_err(errors::core)?;
        let st = lock(&self.state);
        let f = st
            .finished
            .as_ref()
            .ok_or_else(|| value("internal: not finished"))?;
        let mut m = self.metrics(&st, f);
        m.gaussians = data.gaussians.len();
        f.add_timings(&mut m);
        if !st.ground_truth.poses.is_empty() {
            m.ate_rmse_m =
                xgs_core::perceiver::files::outputs::ate_rmse(&st.ground_truth, &f.trajectory).ok();
        }
        let trajectory: Vec<[[f64; 4]; 4]> = f
            .trajectory
            .poses
            .iter()
            .map(convert::pose_matrix)
            .collect();
        let metrics = convert::json_to_py(py, &m)?;
        metrics.set_item("trajectory", trajectory)?;
        metrics.set_item("timestamps", f.trajectory.stamps.clone())?;
        Ok((Map::new(data), metrics))
    }

    /// Writes what `xgs run` writes into `out` (created; the Python wrapper applies the
    /// `--out` policy first) and returns the metrics written. Call after `finish()`; once.
    #[pyo3(signature = (out, compact_ply=false))]
    fn save<'py>(
        &self,
        py: Python<'py>,
        out: PathBuf,
        compact_ply: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let state = self.state.clone();
        let (cfg, k) = (self.cfg.clone(), self.intrinsics);
        let base = {
            let st = lock(&self.state);
            let f = st
                .finished
                .as_ref()
                .ok_or_else(|| value("save(): call finish() first"))?;
            if st.saved {
                return Err(value(
                    "save(): already saved (the outputs are written once per Perceiver)",
                ));
            }
            self.metrics(&st, f)
        };
        let written = gpu::interruptible(py, move || -> xgs_core::Result<Metrics> {
            std::fs::create_dir_all(&out).map_err(|e| xgs_core::Error::io(&out, e))?;
            let mut st = lock(&state);
            let gt = (!st.ground_truth.poses.is_empty()).then(|| st.ground_truth.clone());
            let status = RunStatus::default();
            let mut clock = PhaseClock::new(&status);
            let f = st
                .finished
                .as_mut()
                .ok_or_else(|| xgs_core::Error::Invariant("not finished".into()))?;
            let m = write_finished(
                f,
                &cfg,
                base,
                &mut clock,
                &FinishedOutputs {
                    out: &out,
                    intrinsics: &k,
                    ground_truth: gt,
                    semantic_eval: &[],
                    semantic_classes: None,
                    compact_ply,
                },
            )?;
            st.saved = true;
            Ok(m)
        })?
        .map_err(errors::core)?;
        convert::json_to_py(py, &written)
    }
}
