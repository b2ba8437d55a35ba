//! The `xgs` Python module: NumPy-facing bindings over xgs-core and xgs-raster. It converts
//! and forwards; it must not hold algorithms of its own.

use pyo3::prelude::*;

/// The xgs version string.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn xgs(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
