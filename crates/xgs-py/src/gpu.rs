//! One GPU context and renderer per process, opened on first use (adapter from
//! `$XGS_ADAPTER`, else the most capable), shared by every map.

use std::sync::Mutex;

use pyo3::prelude::*;
use xgs_raster::{GpuContext, Renderer};

use crate::errors;

pub struct Gpu {
    pub ctx: GpuContext,
    pub renderer: Renderer,
}

static GPU: Mutex<Option<Gpu>> = Mutex::new(None);

/// Runs `f` on the process's GPU with the GIL released.
pub fn with_gpu<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&mut Gpu) -> xgs_core::Result<T> + Send,
) -> PyResult<T> {
    py.detach(|| {
        let mut guard = GPU.lock().unwrap_or_else(|p| p.into_inner());
        if guard.is_none() {
            let ctx = GpuContext::new(None).map_err(errors::gpu)?;
            let renderer = Renderer::new(&ctx);
            *guard = Some(Gpu { ctx, renderer });
        }
        let g = guard
            .as_mut()
            .ok_or_else(|| errors::value("GPU not open"))?;
        f(g).map_err(errors::core)
    })
}
