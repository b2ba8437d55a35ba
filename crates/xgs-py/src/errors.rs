//! Rust errors as Python exceptions: a missing file is `FileNotFoundError`, a bad argument
//! `ValueError`, everything else (corrupt files, the GPU) `xgs.XgsError`; each carries the
//! Rust message, which names the file and the problem.

use pyo3::PyErr;
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyFileNotFoundError, PyValueError};

create_exception!(
    xgs,
    XgsError,
    PyException,
    "An xgs operation failed (corrupt file, GPU error, …); the message says what and where."
);

/// The error that decides the exception's class: a run stopped by an error (which kept its
/// checkpoint and outputs, as the message says) is the class of its cause.
fn kind(e: &xgs_core::Error) -> &xgs_core::Error {
    match e {
        xgs_core::Error::Stopped { cause, .. } => kind(cause),
        other => other,
    }
}

pub fn core(e: xgs_core::Error) -> PyErr {
    let msg = e.to_string();
    match kind(&e) {
        xgs_core::Error::Missing { .. } => PyFileNotFoundError::new_err(msg),
        xgs_core::Error::Config(_) => PyValueError::new_err(msg),
        _ => XgsError::new_err(msg),
    }
}

pub fn gpu(e: xgs_raster::GpuError) -> PyErr {
    match e {
        xgs_raster::GpuError::Input(m) => PyValueError::new_err(m),
        other => XgsError::new_err(format!("GPU: {other}")),
    }
}

pub fn value(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// An error about the caller's input (a frame's arrays, a sequence's files read for a run):
/// `ValueError` for a bad value or size, else as [`core`].
pub fn input(e: xgs_core::Error) -> PyErr {
    match kind(&e) {
        xgs_core::Error::Mismatch { .. } | xgs_core::Error::Invalid { .. } => {
            PyValueError::new_err(e.to_string())
        }
        _ => core(e),
    }
}
