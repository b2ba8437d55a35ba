//! xgs-raster: the differentiable tile rasterizer for 3D Gaussians, in WGSL on wgpu.
//!
//! Its job is to turn Gaussians and a camera into images (RGB, depth, alpha, feature channels)
//! and images' gradients back into gradients of the Gaussians and the camera pose, on any GPU
//! wgpu reaches, with a CPU reference (f64) for every kernel. It knows nothing of SLAM, files or
//! semantics: it must not read datasets, keep maps, or decide what to optimise.
//!
//! # Rendering and back-propagating
//!
//! [`render`] is the front door: Gaussians, a [`Camera`] and [`RenderOptions`] in, a
//! [`Rendered`] out, which holds the images and is the only way to their backward
//! ([`Rendered::backward`]). A [`Renderer`] keeps the pipelines and grow-only buffers between
//! calls, so make one and reuse it.
//!
//! ```
//! use xgs_raster::{Camera, Gaussians, GpuContext, GpuGaussians, OutputGrads, RenderOptions};
//!
//! # fn main() -> Result<(), xgs_raster::GpuError> {
//! let gpu = GpuContext::new(None)?; // any adapter; lavapipe works
//! let mut renderer = xgs_raster::Renderer::new(&gpu);
//!
//! // Three Gaussians in front of the camera (OpenCV frame: +z forward).
//! let mut g = Gaussians::default();
//! for (x, rgb) in [(-0.3, [1.0, 0.0, 0.0]), (0.0, [0.0, 1.0, 0.0]), (0.3, [0.0, 0.0, 1.0])] {
//!     g.push_rgb([x, 0.0, 2.0], [1.0, 0.0, 0.0, 0.0], [-2.5; 3], 2.0, rgb, &[]);
//! }
//! let gaussians = GpuGaussians::upload(&gpu, &g)?;
//! let camera = Camera::identity(32, 24, 30.0, 30.0, 16.0, 12.0);
//!
//! let rendered = xgs_raster::render(&mut renderer, &gaussians, &camera, &RenderOptions::default())?;
//! let out = rendered.output();
//! assert_eq!((out.width, out.height), (32, 24));
//! assert!(out.alpha[12 * 32 + 16] > 0.5); // the green one covers the centre
//!
//! // dL/d(image) for L = Σ red: pull every pixel's red channel.
//! let grads = OutputGrads { rgb: vec![[1.0, 0.0, 0.0]; 32 * 24], ..Default::default() };
//! let d = rendered.backward(&grads)?;
//! assert_eq!(d.means.len(), 3);
//! assert!(d.sh[0][0] > 0.0); // more red in the red Gaussian raises the loss
//! # Ok(())
//! # }
//! ```
//!
//! # The rest of the crate
//!
//! - [`Renderer`]'s own methods: GPU-resident renders and backwards for optimisation loops
//!   (`render_gpu`, `backward_gpu`), grid renders, GPU-driven mode, timings. Their call order
//!   is the caller's to keep.
//! - [`odometry`]: dense RGB-D odometry of a frame against a render (the tracker's fast path).
//! - [`optim`], [`semantic`], [`vq`]: GPU optimisation of Gaussians and poses, the semantic
//!   phase, vector quantisation of features, built on the same kernels.
//! - [`kernels`]: the kernel-by-kernel API, for building other pipelines.
//! - [`reference`](mod@reference): the CPU oracle (f64) of every kernel and of the whole render, to check a
//!   GPU against. Each kernel has the same name in three places: `shaders/<name>.wgsl`, the host
//!   struct in [`kernels`]`::<name>`, and the CPU reference in [`reference`](mod@reference)`::<name>`.

#![warn(missing_docs)]

pub(crate) mod arena;
mod front;
pub mod gpu;
pub mod kernels;
pub mod odometry;
pub mod optim;
#[doc(hidden)]
pub mod random;
pub mod reference;
mod renderer;
mod scene;
pub mod semantic;
pub mod vq;

pub use wgpu;

pub use front::{Rendered, render};
pub use gpu::{GpuContext, GpuCounters, GpuError};
pub use kernels::gaussians::{GpuGaussians, GpuGradients};
pub use renderer::{RenderStats, Renderer};
pub use scene::{
    Camera, Gaussians, Gradients, OutputGrads, RenderOptions, RenderOutput, SH_C0, sh_coeffs,
};
