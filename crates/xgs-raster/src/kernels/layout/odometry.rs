//! The odometry kernels' structs and the layout of their normal-equation system.

use super::gpu_struct::WgslType;

gpu_struct! {
    /// Constants of one odometry dispatch (`odometry_pyramid`, `odometry_system`,
    /// `odometry_solve`) at one pyramid level. Intrinsics are the level's (level 0's divided by
    /// 2ˡ: pixel edges sit on integers, so the scaling is exact).
    pub struct OdometryParams {
        /// Focal length x of the level, pixels.
        pub fx: f32,
        /// Focal length y of the level, pixels.
        pub fy: f32,
        /// Principal point x of the level, pixels.
        pub cx: f32,
        /// Principal point y of the level, pixels.
        pub cy: f32,
        /// Level width.
        pub width: u32,
        /// Level height.
        pub height: u32,
        /// First pixel of the level in the pyramid buffers.
        pub offset: u32,
        /// `odometry_pyramid` downsampling: first pixel of the finer source level.
        pub src_offset: u32,
        /// Width of the finer source level.
        pub src_width: u32,
        /// Height of the finer source level.
        pub src_height: u32,
        /// Step within the level: 0 is accepted unconditionally and clears `converged`.
        pub step: u32,
        /// Workgroups of the `odometry_system` dispatch (its grid-stride loop).
        pub groups: u32,
        /// Reference pixels need rendered alpha above this to have a depth.
        pub alpha_threshold: f32,
        /// σ of the photometric residual (intensity units).
        pub photometric_sigma: f32,
        /// σ of the point-to-plane residual (metres).
        pub geometric_sigma: f32,
        /// Weight of the photometric term (0: off).
        pub photometric_weight: f32,
        /// Weight of the point-to-plane term (0: off, e.g. RGB-only).
        pub geometric_weight: f32,
        /// Huber threshold, in σ.
        pub huber_k: f32,
        /// Point pairs farther apart than this (metres) are not associated.
        pub max_point_distance: f32,
        /// Points nearer than this (camera z, metres) are ignored.
        pub min_depth: f32,
        /// A step whose ‖ρ‖ + ‖θ‖ is below this ends the level.
        pub convergence: f32,
        /// Levenberg–Marquardt damping at the first step of a level.
        pub lambda_init: f32,
        /// Downsampling averages the depths within this fraction of the nearest one.
        pub depth_merge: f32,
        /// `odometry_solve`: partials to sum (the system dispatch's workgroups).
        pub partials: u32,
    }
}

gpu_struct! {
    /// The odometry's state on the GPU, updated by `odometry_solve` between system
    /// evaluations so a whole frame's Gauss–Newton steps run without a readback.
    /// `T_cr` maps points of the reference (rendered) camera into the current one.
    pub struct OdometryState {
        /// `T_cr` the next system evaluation linearises at (column-major).
        pub pose: [[f32; 4]; 4],
        /// The best evaluated `T_cr` of the current level (column-major).
        pub accepted: [[f32; 4]; 4],
        /// The last evaluated normal-equation system (layout: `ODOMETRY_*` indices).
        pub system: [[f32; 4]; ODOMETRY_SYSTEM_VEC4S],
        /// The system at `accepted`.
        pub accepted_system: [[f32; 4]; ODOMETRY_SYSTEM_VEC4S],
        /// (λ, mean cost at `accepted`, norm of the last step, unused).
        pub lm: [f32; 4],
        /// (steps evaluated, converged flag, rejected steps, failed solves).
        pub counters: [u32; 4],
    }
}

/// Floats of one odometry normal-equation system: `JᵀWJ`'s upper triangle (21, row-major),
/// `JᵀWr` (6), the robust cost, the residual count, the exposure sums over photometric
/// pairs (Σ rendered, Σ observed, Σ rendered², Σ rendered·observed, count), then the inlier
/// and candidate counts (see [`ODOMETRY_INLIERS`]).
pub const ODOMETRY_SYSTEM_LEN: u32 = 36;
/// `ODOMETRY_SYSTEM_LEN / 4`.
pub const ODOMETRY_SYSTEM_VEC4S: usize = 9;
/// Index of `JᵀWr` in an odometry system.
pub const ODOMETRY_G: u32 = 21;
/// Index of the robust cost.
pub const ODOMETRY_COST: u32 = 27;
/// Index of the residual count.
pub const ODOMETRY_COUNT: u32 = 28;
/// Index of the first exposure sum.
pub const ODOMETRY_EXPOSURE: u32 = 29;
/// Index of the inlier count: reference pixels whose residual of the alignment's main term
/// (point-to-plane where it has depth, else photometric) is within
/// [`ODOMETRY_INLIER_SIGMAS`] σ. A frame of another scene, or one the alignment missed, keeps
/// few of its candidates as inliers, whatever its robust cost over the pairs it kept.
pub const ODOMETRY_INLIERS: u32 = 34;
/// Index of the candidate count: reference pixels with a depth that land in front of the
/// current camera.
pub const ODOMETRY_CANDIDATES: u32 = 35;
/// An inlier's residual is within this many σ of its term.
pub const ODOMETRY_INLIER_SIGMAS: f64 = 3.0;
/// The observed pyramids' intensity of a pixel without an observation (an undistorted frame's
/// border); the odometry's observed input marks one with a negative colour.
pub const ODOMETRY_UNOBSERVED: f64 = -1.0;
/// Threads per workgroup of `odometry_system` and `odometry_solve`: each keeps a whole system
/// in workgroup memory for the tree sum (64 × 36 floats = 9 KiB, inside WebGPU's 16 KiB).
pub const ODOMETRY_WORKGROUP_SIZE: u32 = 64;

impl WgslType for [[f32; 4]; ODOMETRY_SYSTEM_VEC4S] {
    const WGSL: &'static str = "array<vec4<f32>, 9>";
}
// The WGSL spelling above writes the length out.
const _: () = assert!(ODOMETRY_SYSTEM_VEC4S == 9);
