//! xgs-raster: the differentiable tile rasterizer for 3D Gaussians, in WGSL on wgpu.
//!
//! Its job is to turn Gaussians and a camera into images (RGB, depth, alpha, feature channels)
//! and images' gradients back into gradients of the Gaussians and the camera pose, on any GPU
//! wgpu reaches, with a CPU reference (f64) for every kernel. It knows nothing of SLAM, files or
//! semantics: it must not read datasets, keep maps, or decide what to optimise.
//!
//! Each kernel has the same name in three places: `shaders/<name>.wgsl`, the host struct in
//! [`kernels`]`::<name>`, and the CPU reference in [`reference`]`::<name>`.

pub(crate) mod arena;
pub mod gpu;
pub mod kernels;
pub mod layout;
pub mod optim;
pub mod random;
pub mod reference;
pub mod renderer;
pub mod scene;
pub mod semantic;
pub mod vq;

pub use wgpu;

pub use gpu::{GpuContext, GpuError};
pub use renderer::{GpuGaussians, GpuGradients, RenderStats, Renderer};
pub use scene::{
    Camera, Gaussians, Gradients, OutputGrads, RenderOptions, RenderOutput, SH_C0, sh_coeffs,
};
