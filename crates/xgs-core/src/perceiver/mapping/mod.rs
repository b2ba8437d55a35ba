//! Mapping: the [`mapper`] grows the map from each keyframe ([`insert`]), optimises the
//! Gaussians over the window of keyframes, prunes them ([`densify`]) and publishes a
//! [`snapshot`] that tracking renders against. The mapper holds the GPU buffers; insertion and
//! pruning rules are CPU functions over what the rasterizer hands back.

#[doc(hidden)]
pub mod densify;
mod edit;
#[doc(hidden)]
pub mod insert;
mod keyframe;
#[doc(hidden)]
pub mod mapper;
mod optimise;
mod semantics;
pub mod snapshot;

#[cfg(test)]
mod insert_tests;
