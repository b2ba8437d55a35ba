//! One GPU context and renderer per process, opened on first use (adapter from
//! `$XGS_ADAPTER`, else the most capable), shared by every map and Perceiver; and the wait
//! that keeps Ctrl-C working while Rust runs.

use std::sync::Mutex;

use pyo3::prelude::*;
use xgs_raster::{GpuContext, Renderer};

use crate::errors;

pub struct Gpu {
    pub ctx: GpuContext,
    pub renderer: Renderer,
}

static GPU: Mutex<Option<Gpu>> = Mutex::new(None);

fn open(guard: &mut Option<Gpu>, wanted: Option<&str>) -> PyResult<()> {
    if guard.is_none() {
        let ctx = GpuContext::new(wanted).map_err(errors::gpu)?;
        let renderer = Renderer::new(&ctx);
        *guard = Some(Gpu { ctx, renderer });
    }
    Ok(())
}

/// The process's GPU context (a cheap clone), opened on first use; `wanted` picks the adapter
/// when this call opens it (name substring or `#N`, as `$XGS_ADAPTER`), and must name the
/// open one otherwise.
pub fn context(py: Python<'_>, wanted: Option<&str>) -> PyResult<GpuContext> {
    py.detach(|| {
        let mut guard = GPU.lock().unwrap_or_else(|p| p.into_inner());
        open(&mut guard, wanted)?;
        let g = guard
            .as_ref()
            .ok_or_else(|| errors::value("GPU not open"))?;
        if let Some(w) = wanted
            && !w.starts_with('#')
            && !g.ctx.info.name.to_lowercase().contains(&w.to_lowercase())
        {
            return Err(errors::value(format!(
                "adapter {w:?} asked for, but this process already uses {} (one GPU per process)",
                g.ctx.info.name
            )));
        }
        Ok(g.ctx.clone())
    })
}

/// Runs `f` on the process's GPU with the GIL released.
pub fn with_gpu<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&mut Gpu) -> xgs_core::Result<T> + Send,
) -> PyResult<T> {
    py.detach(|| {
        let mut guard = GPU.lock().unwrap_or_else(|p| p.into_inner());
        open(&mut guard, None)?;
        let g = guard
            .as_mut()
            .ok_or_else(|| errors::value("GPU not open"))?;
        f(g).map_err(errors::core)
    })
}

/// Runs `f` on a worker thread while this thread waits with the GIL released, running Python's
/// signal handlers every 50 ms. A handler's exception (Ctrl-C's `KeyboardInterrupt`) is
/// returned at once; `f` then finishes in the background (callers keep their state behind a
/// lock `f` holds, so the next call waits for it).
pub fn interruptible<T: Send + 'static>(
    py: Python<'_>,
    f: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    wait(py, f, None::<fn()>)
}

/// As [`interruptible`], but the first interrupt calls `stop` (asking `f` to wrap up) and
/// keeps waiting; the exception comes back when `f` returns, or at once on a second one.
pub fn stoppable<T: Send + 'static>(
    py: Python<'_>,
    f: impl FnOnce() -> T + Send + 'static,
    stop: impl Fn() + Send,
) -> PyResult<T> {
    wait(py, f, Some(stop))
}

fn wait<T: Send + 'static>(
    py: Python<'_>,
    f: impl FnOnce() -> T + Send + 'static,
    stop: Option<impl Fn() + Send>,
) -> PyResult<T> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::Builder::new()
        .name("xgs-call".into())
        .spawn(move || {
            let _ = tx.send(f());
        })
        .map_err(|e| errors::value(format!("cannot start a thread: {e}")))?;
    py.detach(move || {
        let mut pending: Option<PyErr> = None;
        loop {
            match rx.recv_timeout(std::time::Duration::from_millis(50)) {
                Ok(v) => return pending.map_or(Ok(v), Err),
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        match (&stop, &pending) {
                            (Some(s), None) => {
                                s();
                                pending = Some(e);
                            }
                            _ => return Err(e),
                        }
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(errors::XgsError::new_err(
                        "the worker thread stopped without an answer (it panicked)",
                    ));
                }
            }
        }
    })
}
