//! The render pipeline's structs and the constants of its blending, and the workgroup size of
//! every one-thread-per-item kernel.

gpu_struct! {
    /// Per-render constants, one uniform for every kernel of the pipeline.
    pub struct RenderParams {
        /// Background colour (a unused).
        pub background: [f32; 4],
        /// Focal length x, pixels.
        pub fx: f32,
        /// Focal length y, pixels.
        pub fy: f32,
        /// Principal point x, pixels.
        pub cx: f32,
        /// Principal point y, pixels.
        pub cy: f32,
        /// Full-resolution width.
        pub width: u32,
        /// Full-resolution height (with `width` above).
        pub height: u32,
        /// Near clip plane (camera z).
        pub near: f32,
        /// Far clip plane (camera z).
        pub far: f32,
        /// Grid stride (`stride = 1`, offset 0: full render).
        pub stride: u32,
        /// Grid column offset, `< stride`.
        pub offset_x: u32,
        /// Grid row offset, `< stride`.
        pub offset_y: u32,
        /// Compact output width.
        pub out_width: u32,
        /// Compact output height.
        pub out_height: u32,
        /// Output tile columns (tiles of `tile_size` output pixels).
        pub tiles_x: u32,
        /// Output tile rows.
        pub tiles_y: u32,
        /// Gaussians in the buffers.
        pub num_gaussians: u32,
        /// SH degree, 0..=3.
        pub sh_degree: u32,
        /// Feature channels rounded up to vec4s.
        pub feature_vec4s: u32,
        /// Nonzero: count, per Gaussian, the output pixels it was blended into.
        pub count_touched: u32,
        /// Backward only: skip every gradient the camera pose does not need (tracking).
        pub pose_only: u32,
        /// Intersections the buffers hold; emit drops any beyond it (flagged by the count).
        pub isect_capacity: u32,
        /// Side of an output tile in output pixels (16 for full renders, smaller for grids so a
        /// tile keeps covering a small image region).
        pub tile_size: u32,
        /// Padding: uniforms are laid out in 16-byte rows.
        pub _pad3: u32,
        /// Padding: uniforms are laid out in 16-byte rows.
        pub _pad4: u32,
    }
}

gpu_struct! {
    /// The camera pose, in a storage buffer of its own so kernels can update it on the GPU
    /// (tracking composes pose steps without a readback).
    pub struct CameraPose {
        /// World-to-camera, column-major (WGSL's `mat4x4` convention).
        pub view: [[f32; 4]; 4],
        /// Camera centre in world coordinates (w unused), for SH view directions.
        pub center: [f32; 4],
    }
}

gpu_struct! {
    /// A Gaussian after projection: what the rasterizer reads per intersection.
    pub struct Splat {
        /// Centre in full-resolution pixels (x, y), camera depth z, opacity.
        pub xy_depth_opacity: [f32; 4],
        /// Conic (A, B, C) of the inverse 2D covariance (w unused).
        pub conic: [f32; 4],
        /// Inclusive tile rectangle (x0, y0, x1, y1) in output tiles; empty when culled.
        pub tile_rect: [u32; 4],
    }
}

gpu_struct! {
    /// Size parameters of one sort / scan dispatch.
    pub struct SortParams {
        /// Element count, or with `dynamic` the capacity bound of a count read on the GPU.
        pub count: u32,
        /// Radix pass: the key bit its digit starts at.
        pub shift: u32,
        /// Blocks of `BLOCK` elements the pass covers.
        pub num_blocks: u32,
        /// Nonzero: the element count is `min(count, dynamic_count[0])`, written by an
        /// earlier kernel of the same submission (no readback).
        pub dynamic: u32,
    }
}

/// Threads per workgroup of the one-thread-per-item kernels (and of the loss and pose
/// reductions, whose trees are this wide). The shaders read it as `WORKGROUP_SIZE`, the host
/// dispatches `count.div_ceil(WORKGROUP_SIZE)` workgroups: change it here and both follow.
/// Radix sort and prefix sum keep their own block layouts.
pub const WORKGROUP_SIZE: u32 = 256;

/// A Gaussian whose alpha at a pixel is below this is skipped there (3DGS: 1/255, invisible in
/// 8-bit colour); also the opacity below which projection culls it.
pub const ALPHA_MIN: f64 = 1.0 / 255.0;
/// Alpha is capped here so that transmittance never reaches 0 (the backward divides by it).
pub const ALPHA_MAX: f64 = 0.99;
/// Blending stops before a Gaussian that would drop a pixel's transmittance below this.
pub const T_MIN: f64 = 1e-4;
