//! The CPU half of the Perceiver's SLAM loop: its configuration, the keyframe policy, Gaussian
//! insertion and pruning rules, run metrics, outputs and checkpoints.
//!
//! One loop, two halves: [`crate::perceiver`] is the GPU half (tracking and mapping on
//! xgs-raster, the thread that runs them) and calls into this module with what the rasterizer
//! hands back (touched counts, rendered alpha and depth); this module returns decisions, new
//! Gaussians and files, and never touches the GPU. Anything testable without a device belongs
//! here.

pub mod checkpoint;
pub mod config;
// Policy and file internals the Perceiver and xgs-cli call; not an API.
#[doc(hidden)]
pub mod config_doc;
#[doc(hidden)]
pub mod densify;
#[doc(hidden)]
pub mod exposure;
#[doc(hidden)]
pub mod insert;
#[doc(hidden)]
pub mod keyframes;
pub mod metrics;
pub mod outputs;
pub mod profile;
#[doc(hidden)]
pub mod renders;
#[doc(hidden)]
pub mod report;
pub mod run_files;
pub mod semantic_config;
pub mod view_source;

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
