//! `xgs._xgs.run`: a whole run over a sequence, `xgs run`'s core (`perceiver::run::run`) with
//! the same configuration overrides. The Python `xgs.run` applies the `--out` policy and
//! renders the synthetic scene first. The first Ctrl-C stops after the current frame and
//! writes a checkpoint and the partial outputs (as the CLI), then raises `KeyboardInterrupt`;
//! a second raises at once.

use std::path::PathBuf;
use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use xgs_core::io::OpenOptions;
use xgs_core::perceiver::run::{Progress, RunOptions, run as run_perceiver};
use xgs_core::perceiver::status::RunStatus;
use xgs_core::slam::checkpoint::RunSource;
use xgs_core::slam::metrics::RunInfo;
use xgs_core::synth::prior_sim::SimPriorConfig;

use crate::convert;
use crate::errors::{self, value};
use crate::gpu;

/// Runs the Perceiver over `seq` into `out` (which the caller prepared) and returns the
/// metrics written (metrics.json as a dict).
#[pyfunction]
#[pyo3(signature = (seq, out, config=None, mode=None, max_frames=None, stride=1, sequential=false, refine=None, downscale=None, prior_dir=None, simulate_prior=false, prior_scale=1.05, prior_noise=0.02, semantic_dir=None, no_semantics=false, compact_ply=false, resume=false, adapter=None, progress=None, command_line=None))]
#[allow(clippy::too_many_arguments)]
pub fn run<'py>(
    py: Python<'py>,
    seq: PathBuf,
    out: PathBuf,
    config: Option<&Bound<'py, PyAny>>,
    mode: Option<&str>,
    max_frames: Option<usize>,
    stride: usize,
    sequential: bool,
    refine: Option<u32>,
    downscale: Option<u32>,
    prior_dir: Option<PathBuf>,
    simulate_prior: bool,
    prior_scale: f64,
    prior_noise: f64,
    semantic_dir: Option<PathBuf>,
    no_semantics: bool,
    compact_ply: bool,
    resume: bool,
    adapter: Option<&str>,
    progress: Option<Py<PyAny>>,
    command_line: Option<String>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut cfg = convert::config(py, config)?;
    if let Some(m) = mode {
        cfg.mode = convert::mode(m)?;
    }
    if sequential {
        cfg.parallel = false;
    }
    if let Some(r) = refine {
        cfg.color_refinement_iterations = r;
    }
    if let Some(d) = downscale {
        cfg.downscale = d;
    }
    if no_semantics {
        cfg.semantic.enabled = false;
    }
    cfg.validate().map_err(errors::core)?;
    let open = OpenOptions {
        max_frames,
        stride,
        load_semantics: cfg.semantic.enabled,
        semantic_dir: semantic_dir.clone(),
        prior_dir: prior_dir.clone(),
        ..OpenOptions::default()
    };
    open.validate().map_err(errors::core)?;
    let simulate_prior = simulate_prior.then(|| SimPriorConfig {
        scale: prior_scale,
        noise: prior_noise,
        ..SimPriorConfig::default()
    });
    if let Some(s) = &simulate_prior {
        s.validate().map_err(errors::core)?;
    }
    if !seq.exists() {
        return Err(pyo3::exceptions::PyFileNotFoundError::new_err(format!(
            "sequence {} not found",
            seq.display()
        )));
    }
    let sequence = py
        .detach(|| xgs_core::open_sequence(&seq, &open))
        .map_err(errors::input)?;
    let k = *sequence.intrinsics();
    let f = cfg.downscale.max(1);
    if !k.width.is_multiple_of(f) || !k.height.is_multiple_of(f) {
        return Err(value(format!(
            "downscale {f} does not divide the {}×{} images of {}",
            k.width,
            k.height,
            seq.display()
        )));
    }
    let gpu = gpu::context(py, adapter)?;
    let status = Arc::new(RunStatus::default());
    let opts = RunOptions {
        out: out.clone(),
        resume,
        stop_after: None,
        simulate_prior,
        status: status.clone(),
        compact_ply,
        info: RunInfo {
            sequence: seq.display().to_string(),
            command_line: command_line.unwrap_or_else(|| format!("xgs.run({:?})", seq)),
            ..RunInfo::default()
        },
        source: RunSource::new(&seq, &open),
        semantic_classes: Some(
            semantic_dir
                .unwrap_or_else(|| seq.join("semantic"))
                .join("classes.json"),
        ),
    };
    let work = move || {
        let mut on_frame = |p: &Progress| {
            if let Some(cb) = &progress {
                let f = p.frame;
                Python::attach(|py| {
                    let d = PyDict::new(py);
                    let _ = d.set_item("index", f.index);
                    let _ = d.set_item("total", p.total);
                    let _ = d.set_item("keyframe", f.keyframe);
                    let _ = d.set_item("lost", f.lost);
                    let _ = d.set_item("iterations", f.iterations);
                    let _ = d.set_item("gaussians", f.gaussians);
                    let _ = d.set_item("fps", p.fps);
                    if let Err(e) = cb.call1(py, (d,)) {
                        e.print(py);
                    }
                });
            }
        };
        run_perceiver(&gpu, sequence, &cfg, &opts, &mut on_frame)
    };
    let stop = status.clone();
    let metrics = gpu::stoppable(py, work, move || stop.request_stop())?.map_err(errors::input)?;
    convert::json_to_py(py, &metrics)
}
