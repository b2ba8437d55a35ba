//! Shared helpers of the GPU tests. A test that needs an adapter FAILS without one: CI must
//! never pass by skipping the GPU.

#![allow(dead_code)]

use xgs_raster::GpuContext;

pub fn gpu() -> GpuContext {
    match GpuContext::new(None) {
        Ok(g) => {
            eprintln!("adapter: {}", g.describe());
            g
        }
        Err(e) => panic!("GPU tests need an adapter (lavapipe on CI): {e}"),
    }
}
