//! The CPU side of the Perceiver's SLAM loop: its configuration, the keyframe policy, Gaussian
//! insertion and pruning rules, the run outputs and checkpoints.
//!
//! Nothing here touches the GPU: the tracking/mapping loop on xgs-raster calls these with the
//! data the rasterizer hands back (touched counts, rendered alpha and depth) and gets back
//! decisions, new Gaussians and files.

pub mod checkpoint;
pub mod config;
pub mod config_doc;
pub mod exposure;
pub mod insert;
pub mod keyframes;
pub mod outputs;
pub mod renders;
pub mod report;

pub use config::{Mode, Sampling, SlamConfig};

#[cfg(test)]
mod checkpoint_tests;
#[cfg(test)]
mod config_range_tests;
#[cfg(test)]
mod config_tests;
#[cfg(test)]
mod insert_tests;
#[cfg(test)]
mod keyframes_tests;
#[cfg(test)]
mod outputs_tests;
#[cfg(test)]
mod report_browser_tests;
