//! The front door: one call renders, and the value it returns is the only way to its backward.
//!
//! [`Renderer`]'s own methods leave the call order to the caller (`backward_gpu` reads the
//! buffers of whatever render ran last). Here the forward hands back a [`Rendered`] that
//! borrows the renderer mutably until its backward has run or it is dropped, so a backward
//! without a forward, or after another render overwrote the buffers it reads, does not compile.

use crate::gpu::{GpuContext, GpuError};
use crate::kernels::gaussians::{GpuGaussians, GpuGradients};
use crate::renderer::{RenderStats, Renderer};
use crate::scene::{Camera, Gradients, OutputGrads, RenderOptions, RenderOutput};

/// Renders `gaussians` seen by `camera` on the grid of `options` and reads every output back:
/// colour, expected depth, alpha, feature channels (see [`RenderOutput`]).
///
/// The result also owns what the backward needs; call [`Rendered::backward`] with
/// dL/d(outputs) to get dL/d(every Gaussian parameter) and dL/d(camera pose). Bad input (a
/// camera of size 0, non-finite intrinsics or pose, near/far out of order, a grid offset past
/// its stride, an output larger than the device's buffers) is an `Err`; Gaussians whose arrays
/// disagree were already refused by [`GpuGaussians::upload`].
///
/// ```compile_fail
/// # fn f(r: &mut xgs_raster::Renderer, g: &xgs_raster::GpuGaussians,
/// #      c: &xgs_raster::Camera, o: &xgs_raster::RenderOptions) {
/// let first = xgs_raster::render(r, g, c, o).unwrap();
/// // A second render would overwrite the buffers `first`'s backward reads: rejected.
/// let second = xgs_raster::render(r, g, c, o).unwrap();
/// first.backward(&Default::default()).unwrap();
/// # }
/// ```
pub fn render<'a>(
    renderer: &'a mut Renderer,
    gaussians: &'a GpuGaussians,
    camera: &Camera,
    options: &RenderOptions,
) -> Result<Rendered<'a>, GpuError> {
    let output = renderer.render(gaussians, camera, options)?;
    let stats = renderer.last_stats();
    Ok(Rendered {
        renderer,
        gaussians,
        output,
        stats,
    })
}

/// A finished render and the GPU state its backward reads. Holding it keeps the renderer
/// borrowed, so nothing can render in between; dropping it frees the renderer again.
pub struct Rendered<'a> {
    renderer: &'a mut Renderer,
    gaussians: &'a GpuGaussians,
    output: RenderOutput,
    stats: RenderStats,
}

impl<'a> Rendered<'a> {
    /// The images, row-major over the output grid.
    pub fn output(&self) -> &RenderOutput {
        &self.output
    }

    /// The images, when no backward is wanted.
    pub fn into_output(self) -> RenderOutput {
        self.output
    }

    /// Sizes and intersection count of this render.
    pub fn stats(&self) -> RenderStats {
        self.stats
    }

    /// The device the render ran on (to make buffers for [`Rendered::backward_into`]).
    pub fn gpu(&self) -> &GpuContext {
        &self.renderer.gpu
    }

    /// dL/d(parameters, pose) given dL/d(outputs), read back to the host. `grads` is laid out
    /// as [`Rendered::output`]; an empty vector means a zero gradient, any other length than
    /// the output's is an `Err`.
    pub fn backward(self, grads: &OutputGrads) -> Result<Gradients, GpuError> {
        let out = GpuGradients::new(&self.renderer.gpu, self.gaussians);
        let gpu = self.renderer.gpu.clone();
        self.backward_into(grads, &out)?;
        out.download(&gpu)
    }

    /// As [`Rendered::backward`], leaving the gradients on the GPU in `out` (for an optimiser
    /// that steps there). `out` must be shaped for these Gaussians ([`GpuGradients::new`]).
    pub fn backward_into(self, grads: &OutputGrads, out: &GpuGradients) -> Result<(), GpuError> {
        let g = self.gaussians;
        if (out.len, out.sh_degree, out.channels) != (g.len, g.sh_degree, g.channels) {
            return Err(GpuError::Input(format!(
                "gradient buffers for {} Gaussians (degree {}, {} channels), rendered {} \
                 (degree {}, {} channels)",
                out.len, out.sh_degree, out.channels, g.len, g.sh_degree, g.channels
            )));
        }
        self.renderer.upload_output_grads(g, grads)?;
        self.renderer.backward_gpu(g, out, false)
    }
}
