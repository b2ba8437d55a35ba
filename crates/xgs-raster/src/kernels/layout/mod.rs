//! Structs shared by WGSL and Rust, defined once.
//!
//! Each struct is declared here, in Rust, through `gpu_struct!`; the macro also emits the WGSL
//! declaration, and every kernel's source is compiled behind [`wgsl_preamble`]. The `layouts_agree`
//! test parses that WGSL with naga and checks every member offset and struct size against
//! Rust's, so the two sides cannot drift apart.
//!
//! The files: `gpu_struct` (the macro and the WGSL spelling of field types), one file of
//! structs and constants per family of kernels (`render`, `optim`, `semantic`, `odometry`), and
//! `preamble` (the WGSL generated from them, with the test that checks it).

#[macro_use]
mod gpu_struct;
mod odometry;
mod optim;
mod preamble;
mod render;
mod semantic;

pub use gpu_struct::WgslType;
pub use odometry::{
    ODOMETRY_CANDIDATES, ODOMETRY_COST, ODOMETRY_COUNT, ODOMETRY_EXPOSURE, ODOMETRY_G,
    ODOMETRY_INLIER_SIGMAS, ODOMETRY_INLIERS, ODOMETRY_SYSTEM_LEN, ODOMETRY_SYSTEM_VEC4S,
    ODOMETRY_UNOBSERVED, ODOMETRY_WORKGROUP_SIZE, OdometryParams, OdometryState,
};
pub use optim::{AdamParams, DensifyStatsParams, IsotropicParams, LossParams, ReduceParams};
pub use preamble::wgsl_preamble;
pub use render::{
    ALPHA_MAX, ALPHA_MIN, CameraPose, RenderParams, SortParams, Splat, T_MIN, WORKGROUP_SIZE,
};
pub use semantic::{
    EntropyParams, MAX_CODEWORDS, RELEVANCE_WORKGROUP_SIZE, ROW_WORKGROUP_SIZE, RelevanceParams,
    SAMPLE_TILE, SemanticParams, VqParams,
};
