//! The low-level pipeline API, for people who build their own GPU pipelines from xgs's kernels.
//!
//! One host struct per kernel, each owning the pipelines of its `shaders/<name>.wgsl` file and
//! knowing how to bind and dispatch it; [`layout`] holds the structs Rust and WGSL share, and
//! [`crate::GpuGaussians`] the buffers the kernels read the Gaussians from. Each kernel has a
//! CPU oracle of the same name in [`crate::reference`]. Nothing here orders the kernels or
//! checks that one ran before another: that is [`crate::Renderer`]'s job (and
//! [`crate::render`]'s, which makes the order a type). Prefer those unless you need a kernel
//! on its own.

pub mod adam;
pub(crate) mod buffers;
pub mod densify_stats;
pub mod emit_isects;
pub mod entropy;
pub(crate) mod gaussians;
pub mod isotropic;
pub mod layout;
pub mod loss_features;
pub mod loss_rgbd;
pub mod odometry_pyramid;
pub mod odometry_solve;
pub mod odometry_system;
pub(crate) mod params;
pub(crate) mod pipeline;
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
pub mod semantic_rasterize_backward;
pub mod semantic_softmax;
pub mod tile_ranges;
pub mod vq_accumulate;
pub mod vq_assign;
pub mod vq_update;

pub use layout::{RELEVANCE_WORKGROUP_SIZE, ROW_WORKGROUP_SIZE, SAMPLE_TILE, WORKGROUP_SIZE};
pub use pipeline::compose;

pub use params::{
    CPU_TILE, GPU_TILE, camera_pose, full_tile_size, pose_buffer, render_params, tile_size,
};
