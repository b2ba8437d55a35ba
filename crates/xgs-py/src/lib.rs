//! The `xgs` Python module (`xgs._xgs`, re-exported by the pure-Python `xgs` package):
//! NumPy-facing bindings over xgs-core and xgs-raster: maps and the Thinker (`map`), the
//! Perceiver from arrays (`perceiver`), sequences and the synthetic scene (`sequence`), whole
//! runs (`run`). It converts, checks arguments and
//! forwards; it must not hold algorithms of its own. Every error reaches Python as an
//! exception carrying the Rust message; nothing here panics on user input.

mod arrays;
mod camera;
mod convert;
mod errors;
mod gpu;
mod map;
mod perceiver;
mod run;
mod sequence;

use pyo3::prelude::*;

/// The xgs version string.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

/// The GPU adapter xgs uses (opening it on first use): name, backend, type, driver.
#[pyfunction]
fn adapter(py: Python<'_>) -> PyResult<String> {
    gpu::with_gpu(py, |g| Ok(g.ctx.describe()))
}

/// The splat viewer of a run folder, a map folder or a PLY file as one self-contained HTML
/// page, with the folder's trajectory and keyframes; at most `max_gaussians` Gaussians.
#[pyfunction]
#[pyo3(signature = (path, max_gaussians=500_000))]
fn viewer_page(py: Python<'_>, path: std::path::PathBuf, max_gaussians: usize) -> PyResult<String> {
    use xgs_core::perceiver::files::view_source::{Cap, ViewSource, load_scene};
    py.detach(|| {
        let source = ViewSource::detect(&path)?;
        let scene = load_scene(&source, Cap::Max(max_gaussians))?;
        Ok(xgs_core::view::standalone_html(&scene))
    })
    .map_err(errors::core)
}

#[pymodule]
fn _xgs(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("XgsError", m.py().get_type::<errors::XgsError>())?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    m.add_function(wrap_pyfunction!(adapter, m)?)?;
    m.add_class::<camera::Camera>()?;
    m.add_class::<map::Map>()?;
    m.add_class::<perceiver::Perceiver>()?;
    m.add_class::<perceiver::FrameResult>()?;
    m.add_class::<sequence::Sequence>()?;
    m.add_function(wrap_pyfunction!(sequence::open, m)?)?;
    m.add_function(wrap_pyfunction!(sequence::synth, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(run::prepare_out, m)?)?;
    m.add_function(wrap_pyfunction!(run::run_complete, m)?)?;
    m.add_function(wrap_pyfunction!(viewer_page, m)?)?;
    Ok(())
}
