//! `xgs._xgs.run`: a whole run over a sequence, `xgs run` from Python: the same run
//! description (`xgs_core::runs::RunRequest`), hence the same checks, `--out` policy,
//! synthetic scene and outputs. The first Ctrl-C stops after the current frame and writes a
//! checkpoint and the partial outputs (as the CLI), then raises `KeyboardInterrupt`; a second
//! raises at once. Also the output folder policy alone (`prepare_out`, for
//! `Perceiver.save`) and whether a folder holds a finished run (`run_complete`, for batches).

use std::path::PathBuf;
use std::sync::Arc;

use pyo3::exceptions::{PyFileExistsError, PyFileNotFoundError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use xgs_core::perceiver::online::run::{Progress, run as run_perceiver};
use xgs_core::perceiver::online::status::RunStatus;
use xgs_core::runs::outdir::{self, OutDirError, Spelling};
use xgs_core::runs::{ConfigOverrides, RunRequest};
use xgs_core::synth::prior_sim::SimPriorConfig;

use crate::convert;
use crate::errors::{self, value};
use crate::gpu;

/// The output folder policy's refusals as Python exceptions: `FileExistsError` for a file in
/// the way, `FileNotFoundError` for `resume` without a checkpoint, `ValueError` for a folder
/// in use, `xgs.XgsError` for the rest.
fn out_error(e: OutDirError) -> PyErr {
    let msg = e.to_string();
    match e {
        OutDirError::FileInTheWay(_) => PyFileExistsError::new_err(msg),
        OutDirError::NoCheckpoint(_) => PyFileNotFoundError::new_err(msg),
        OutDirError::InUse(_) | OutDirError::Conflict(_) => value(msg),
        OutDirError::Io(_) => errors::XgsError::new_err(msg),
        OutDirError::Scene { source, .. } => errors::core(source),
    }
}

/// Checks (and creates) the output folder `out`; with `force`, removes an earlier run's
/// outputs there (only what xgs writes).
#[pyfunction]
#[pyo3(signature = (out, force=false, resume=false))]
pub fn prepare_out(out: PathBuf, force: bool, resume: bool) -> PyResult<()> {
    outdir::prepare(&out, force, resume, Spelling::PYTHON).map_err(out_error)
}

/// Whether `out` holds a finished run (metrics not partial, trajectory and map written, no
/// checkpoint left).
#[pyfunction]
pub fn run_complete(out: PathBuf) -> bool {
    outdir::is_complete(&out)
}

/// Runs the Perceiver over `seq` (None: the built-in synthetic scene, rendered into
/// `out/synthetic-input`) into `out` under the output folder policy, and returns the metrics
/// written (metrics.json as a dict).
#[pyfunction]
#[pyo3(signature = (seq, out, config=None, mode=None, max_frames=None, stride=1, sequential=false, refine=None, downscale=None, prior_dir=None, simulate_prior=false, prior_scale=1.05, prior_noise=0.02, semantic_dir=None, no_semantics=false, compact_ply=false, force=false, resume=false, adapter=None, progress=None, command_line=None))]
#[allow(clippy::too_many_arguments)]
pub fn run<'py>(
    py: Python<'py>,
    seq: Option<PathBuf>,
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
    force: bool,
    resume: bool,
    adapter: Option<&str>,
    progress: Option<Py<PyAny>>,
    command_line: Option<String>,
) -> PyResult<Bound<'py, PyAny>> {
    let mode = mode.map(convert::mode).transpose()?;
    let command_line = command_line.unwrap_or_else(|| format!("xgs.run({seq:?})"));
    let req = RunRequest {
        force,
        resume,
        overrides: ConfigOverrides {
            mode,
            sequential,
            refine,
            downscale,
            no_semantics,
        },
        max_frames,
        stride,
        prior_dir,
        semantic_dir,
        simulate_prior: simulate_prior.then(|| SimPriorConfig {
            scale: prior_scale,
            noise: prior_noise,
            ..SimPriorConfig::default()
        }),
        compact_ply,
        command_line,
        ..RunRequest::new(seq, out)
    };
    let cfg = req
        .check(convert::config(py, config)?)
        .map_err(errors::core)?;
    let seq_path = py
        .detach(|| req.prepare(Spelling::PYTHON))
        .map_err(out_error)?;
    let sequence = py
        .detach(|| req.open(&seq_path, &cfg))
        .map_err(errors::input)?;
    let gpu = gpu::context(py, adapter)?;
    let status = Arc::new(RunStatus::default());
    let opts = req.run_options(&seq_path, &cfg, status.clone());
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
