//! CPU reference of every kernel, in f64: the ground truth the GPU kernels are tested against.
//! One module per kernel, named as the kernel's `.wgsl` file and host struct.
//!
//! [`render`] / [`render_backward`] take the f32 scene types the GPU takes; the `_f64`
//! variants take their f64 mirrors ([`types`]) so finite differences see no f32 rounding.
//! Gaussians whose arrays are too short read as NaN and are culled (nothing panics).

// Index loops mirror the formulas (and the WGSL) more plainly than zipped iterators.
#![allow(clippy::needless_range_loop)]

pub mod adam;
pub mod densify_stats;
pub mod emit_isects;
pub mod entropy;
pub mod fragile;
pub mod isotropic;
pub mod loss_features;
pub mod loss_rgbd;
pub mod losses;
pub mod odometry_pyramid;
pub mod odometry_solve;
pub mod odometry_system;
pub mod pose_update;
pub mod prefix_sum;
pub mod project;
pub mod project_backward;
pub mod radix_sort;
pub mod rasterize;
pub mod rasterize_backward;
pub mod reduce_sum;
pub mod relevance;
pub mod semantic_decode;
pub mod semantic_rasterize;
pub mod semantic_softmax;
pub mod sh;
pub mod tile_ranges;
pub mod types;
pub mod vq_accumulate;
pub mod vq_assign;
pub mod vq_update;

#[cfg(test)]
mod tests;

pub use project::{Projected, project, project_one};
pub use types::{Camera64, Gaussians64, Gradients64, OutputGrads64, Render64};

use crate::scene::{Camera, Gaussians, Gradients, OutputGrads, RenderOptions, RenderOutput};
use rasterize::Grid;

/// Renders `g` seen by `cam` on the grid of `opts` (reference of the whole forward pipeline).
pub fn render(g: &Gaussians, cam: &Camera, opts: &RenderOptions) -> RenderOutput {
    render_f64(&g.into(), &cam.into(), opts).to_f32()
}

/// dL/d(parameters, pose) of [`render`] given dL/d(outputs).
pub fn render_backward(
    g: &Gaussians,
    cam: &Camera,
    opts: &RenderOptions,
    grads: &OutputGrads,
) -> Gradients {
    render_backward_f64(&g.into(), &cam.into(), opts, &grads.into()).to_f32()
}

/// [`render`] in f64.
pub fn render_f64(g: &Gaussians64, cam: &Camera64, opts: &RenderOptions) -> Render64 {
    let proj = project(g, cam);
    rasterize::rasterize(g, &proj, &Grid::new(cam, opts), opts)
}

/// The rasterizer's backward alone (reference of the GPU rasterize-backward kernel):
/// dL/d(mean2d, conic, opacity, rgb, depth) per Gaussian and dL/d(features).
pub fn raster_grads_f64(
    g: &Gaussians64,
    cam: &Camera64,
    opts: &RenderOptions,
    grads: &OutputGrads64,
) -> rasterize_backward::RasterGrads {
    let proj = project(g, cam);
    let grid = Grid::new(cam, opts);
    let fwd = rasterize::rasterize(g, &proj, &grid, opts);
    rasterize_backward::rasterize_backward(g, &proj, &grid, opts, &fwd, grads)
}

/// [`render_backward`] in f64.
pub fn render_backward_f64(
    g: &Gaussians64,
    cam: &Camera64,
    opts: &RenderOptions,
    grads: &OutputGrads64,
) -> Gradients64 {
    project_backward::project_backward(g, cam, &raster_grads_f64(g, cam, opts, grads))
}
