//! Evaluation: trajectory error (ATE, RPE) and image metrics (PSNR, SSIM).

pub mod image;
pub mod traj;

pub use image::{psnr, ssim, ssim_masked};
pub use traj::{Alignment, Stats, TrajEval, evaluate, evaluate_files};
