//! xgs-raster: the differentiable tile rasterizer for 3D Gaussians, in WGSL on wgpu.
//!
//! Its job is to turn Gaussians and a camera into images (RGB, depth, alpha, feature channels)
//! and images' gradients back into gradients of the Gaussians and the camera pose, on any GPU
//! wgpu reaches, with a CPU reference (f64) for every kernel. It knows nothing of SLAM, files or
//! semantics: it must not read datasets, keep maps, or decide what to optimise.

pub mod reference;
pub mod scene;

pub use scene::{
    Camera, Gaussians, Gradients, OutputGrads, RenderOptions, RenderOutput, SH_C0, sh_coeffs,
};
