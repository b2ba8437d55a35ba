//! xgs-core: everything the Perceiver reads, computes with and writes, except the rasterizer.
//!
//! Its job is the geometry (SE(3), cameras), the dataset and prior readers, evaluation (ATE,
//! RPE, PSNR, SSIM), map files, synthetic scenes and, on top of xgs-raster, SLAM itself. Data
//! flows one way: reader → perceiver → map → thinker. It must not print, parse command lines or
//! own a terminal (that is xgs-cli), and must not panic on user data: every reader returns a
//! typed [`Error`] naming the file and the problem.

pub mod camera;
pub mod error;
pub mod eval;
pub mod io;
pub mod map;
pub mod perceiver;
pub mod se3;
pub mod slam;
pub mod synth;
pub mod thinker;

pub use error::{Error, Result};
