//! Structs shared by WGSL and Rust, defined once.
//!
//! Each struct is declared here, in Rust, through `gpu_struct!`; the macro also emits the WGSL
//! declaration, and every kernel's source is compiled behind [`wgsl_preamble`]. The `layouts_agree`
//! test parses that WGSL with naga and checks every member offset and struct size against
//! Rust's, so the two sides cannot drift apart.

/// WGSL spelling of a Rust field type.
pub trait WgslType {
    /// The type as WGSL spells it.
    const WGSL: &'static str;
}

impl WgslType for f32 {
    const WGSL: &'static str = "f32";
}
impl WgslType for u32 {
    const WGSL: &'static str = "u32";
}
impl WgslType for i32 {
    const WGSL: &'static str = "i32";
}
impl WgslType for [f32; 4] {
    const WGSL: &'static str = "vec4<f32>";
}
impl WgslType for [u32; 4] {
    const WGSL: &'static str = "vec4<u32>";
}
impl WgslType for [[f32; 4]; 4] {
    const WGSL: &'static str = "mat4x4<f32>";
}
impl WgslType for [[f32; 4]; ODOMETRY_SYSTEM_VEC4S] {
    const WGSL: &'static str = "array<vec4<f32>, 9>";
}
// The WGSL spelling above writes the length out.
const _: () = assert!(ODOMETRY_SYSTEM_VEC4S == 9);

/// A struct with one definition for Rust (`#[repr(C)]`, `Pod`) and WGSL.
///
/// Only scalars and 16-byte vectors are allowed, so C and WGSL rules give the same layout when
/// fields are ordered sensibly; the test proves it.
macro_rules! gpu_struct {
    ($(#[$meta:meta])* pub struct $name:ident { $($(#[$fmeta:meta])* pub $field:ident : $ty:ty),* $(,)? }) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct $name { $($(#[$fmeta])* pub $field: $ty),* }

        impl $name {
            /// The WGSL declaration of this struct.
            pub fn wgsl() -> String {
                let mut s = format!("struct {} {{\n", stringify!($name));
                $( s.push_str(&format!("    {}: {},\n", stringify!($field), <$ty as $crate::kernels::layout::WgslType>::WGSL)); )*
                s.push_str("}\n");
                s
            }

            /// `(field, byte offset)` of every member, as Rust lays it out.
            #[allow(dead_code)]
            pub fn rust_offsets() -> Vec<(&'static str, usize)> {
                vec![$((stringify!($field), core::mem::offset_of!($name, $field))),*]
            }
        }
    };
}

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
    /// Constants of one `densify_stats` dispatch.
    pub struct DensifyStatsParams {
        /// Gaussians, one thread each.
        pub count: u32,
        /// Half the render's width: x pixel gradients times this are NDC gradients.
        pub half_width: f32,
        /// Half the render's height, for y.
        pub half_height: f32,
        /// Padding: uniforms are laid out in 16-byte rows.
        pub _pad0: u32,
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

gpu_struct! {
    /// Constants of one loss dispatch (`loss_rgbd`, `loss_features`). The term scales already
    /// hold the weights and the normalisation (host-computed, see `kernels::loss_rgbd`), so the
    /// shaders only multiply.
    pub struct LossParams {
        /// Pixels of the compact render (`out_width·out_height`).
        pub pixels: u32,
        /// `loss_features`: channels used.
        pub channels: u32,
        /// `loss_features`: channels rounded up to vec4s.
        pub feature_vec4s: u32,
        /// Bit 0: read `weight_from_pixel`; bit 1: RGB uses the depth mask (`loss_rgbd`).
        pub flags: u32,
        /// `loss_rgbd`: `λ_rgb/(3P)`, `λ_depth/P`; `loss_features`: `λ_cos/P`, `λ_l1/(C·P)`.
        pub scale_a: f32,
        /// Second term's scale (see `scale_a`).
        pub scale_b: f32,
        /// Depth mask: rendered alpha must exceed this.
        pub alpha_threshold: f32,
        /// Padding: uniforms are laid out in 16-byte rows.
        pub _pad: u32,
    }
}

gpu_struct! {
    /// Constants of one fixed-order sum of loss partials into the loss history.
    pub struct ReduceParams {
        /// Partials to sum.
        pub count: u32,
        /// Slot of `loss_history` written.
        pub slot: u32,
        /// Nonzero: add to the slot (a second loss term of the same iteration) instead of
        /// overwriting it.
        pub accumulate: u32,
        /// Padding: uniforms are laid out in 16-byte rows.
        pub _pad: u32,
    }
}

gpu_struct! {
    /// Constants of one Adam step over one parameter group.
    pub struct AdamParams {
        /// Learning rate of the group.
        pub lr: f32,
        /// β1 (first-moment decay).
        pub beta1: f32,
        /// β2 (second-moment decay).
        pub beta2: f32,
        /// ε added to the root of the second moment.
        pub eps: f32,
        /// `1 − β1`, `1 − β2` rounded from f64: `1.0 − 0.999` in f32 is off by 5e-5 relative.
        pub one_minus_beta1: f32,
        /// `1 − β2` (see `one_minus_beta1`).
        pub one_minus_beta2: f32,
        /// `1 − β1ᵗ` and `1 − β2ᵗ`, computed on the host in f64 (it knows `t`).
        pub bias_correction1: f32,
        /// `1 − β2ᵗ` (see `bias_correction1`).
        pub bias_correction2: f32,
        /// Values in the group (flat f32).
        pub count: u32,
        /// Nonzero: zero the gradient after reading it (the backward accumulates).
        pub zero_grads: u32,
        /// Padding: uniforms are laid out in 16-byte rows.
        pub _pad0: u32,
        /// Padding: uniforms are laid out in 16-byte rows.
        pub _pad1: u32,
    }
}

gpu_struct! {
    /// Constants of one `relevance` dispatch (contrastive prompt relevance of weight rows).
    pub struct RelevanceParams {
        /// Rows (Gaussians or pixels), one thread each.
        pub count: u32,
        /// Codewords L per row (≤ `MAX_CODEWORDS`).
        pub codewords: u32,
        /// Negative phrases K ≥ 1.
        pub negatives: u32,
        /// Nonzero: rows are logits z and get `softmax`; zero: rows are weights w already.
        pub logits: u32,
        /// τ of `softmax(τ·[f̃·t⁺, f̃·t⁻])`.
        pub tau: f32,
        /// ε of `f̃ = f̂ / (‖f̂‖ + ε)`.
        pub eps: f32,
        /// Rows whose weights sum below this get relevance 0 (pixels nothing covers).
        pub min_mass: f32,
        /// Padding: uniforms are laid out in 16-byte rows.
        pub _pad0: u32,
    }
}

gpu_struct! {
    /// Constants of one `entropy` dispatch (Shannon entropy of softmax rows, sort keys).
    pub struct EntropyParams {
        /// Rows, one thread each.
        pub count: u32,
        /// Logits per row.
        pub codewords: u32,
        /// 1: rows whose `supervision` is below `min_supervision` rank after every other row.
        pub masked: u32,
        /// The supervision a row needs to rank by its entropy (with `masked`).
        pub min_supervision: f32,
    }
}

gpu_struct! {
    /// Constants of one `isotropic` dispatch (the scale regulariser's gradient).
    pub struct IsotropicParams {
        /// Gaussians, one thread each.
        pub count: u32,
        /// λ of `L_iso = λ/(3N) Σ_i Σ_j |s_ij − s̄_i|` (N = `count`).
        pub weight: f32,
        /// Padding: uniforms are laid out in 16-byte rows.
        pub _pad0: u32,
        /// Padding: uniforms are laid out in 16-byte rows.
        pub _pad1: u32,
    }
}

gpu_struct! {
    /// Constants of the VQ kernels (`vq_assign`, `vq_accumulate`, `vq_update`).
    pub struct VqParams {
        /// Features in the batch, N.
        pub count: u32,
        /// Feature dimension D.
        pub dim: u32,
        /// Codewords L.
        pub codewords: u32,
        /// Reservoir rows `vq_update` may draw dead-code replacements from.
        pub reservoir_rows: u32,
        /// Confidence temperature τ.
        pub temperature: f32,
        /// γ: features whose top confidence is below it are not counted.
        pub min_confidence: f32,
        /// EMA decay λ (0: replace, the warm start).
        pub decay: f32,
        /// ε added to EMA counts before dividing.
        pub eps: f32,
        /// δ: codewords whose EMA count falls below it restart from the reservoir.
        pub dead_threshold: f32,
        /// Features per chunk of `vq_accumulate` (each chunk's sums are one partial).
        pub chunk_features: u32,
        /// Chunks of `vq_accumulate`, ⌈N / chunk_features⌉: partials `vq_update` adds in order.
        pub chunks: u32,
        /// Padding: uniforms are laid out in 16-byte rows.
        pub _pad0: u32,
    }
}

gpu_struct! {
    /// Constants of the semantic kernels (`semantic_softmax`, `semantic_rasterize`,
    /// `semantic_rasterize_backward`, `semantic_decode`) over one frozen view.
    pub struct SemanticParams {
        /// Gaussians.
        pub num_gaussians: u32,
        /// Codewords L.
        pub codewords: u32,
        /// `⌈L/4⌉`.
        pub weight_vec4s: u32,
        /// Embedding dimension D.
        pub dim: u32,
        /// Full-resolution width.
        pub width: u32,
        /// Full-resolution height.
        pub height: u32,
        /// Tiles per row of the frozen view.
        pub tiles_x: u32,
        /// Tile side of the frozen view, pixels.
        pub tile_size: u32,
        /// Grid stride; compact size `out_width × out_height`.
        pub stride: u32,
        /// Grid column offset.
        pub offset_x: u32,
        /// Grid row offset.
        pub offset_y: u32,
        /// Compact output width.
        pub out_width: u32,
        /// Compact output height.
        pub out_height: u32,
        /// `λ_cos/P` (P = compact samples).
        pub scale_cos: f32,
        /// `λ_l1/(D·P)`.
        pub scale_l1: f32,
        /// Padding: uniforms are laid out in 16-byte rows.
        pub _pad0: u32,
    }
}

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

/// Threads per workgroup of the one-thread-per-item kernels (and of the loss and pose
/// reductions, whose trees are this wide). The shaders read it as `WORKGROUP_SIZE`, the host
/// dispatches `count.div_ceil(WORKGROUP_SIZE)` workgroups: change it here and both follow.
/// Radix sort and prefix sum keep their own block layouts.
pub const WORKGROUP_SIZE: u32 = 256;

/// Threads per workgroup of the kernels where each thread walks a whole D-dimensional row
/// (`semantic_decode`, `vq_assign`, `vq_accumulate`, `vq_update`'s counts): heavier threads,
/// smaller groups. Read as `ROW_WORKGROUP_SIZE` by the shaders.
pub const ROW_WORKGROUP_SIZE: u32 = 64;

/// Threads per workgroup of `relevance` (`RELEVANCE_WORKGROUP_SIZE` in WGSL).
pub const RELEVANCE_WORKGROUP_SIZE: u32 = 128;

/// Most codewords L any semantic kernel takes — distillation and the Thinker alike (the
/// relevance kernel keeps a row in 32 private vec4s); `semantic.codewords` is checked
/// against it. Defined once here (the shaders read it as `MAX_CODEWORDS`):
/// [`crate::semantic::MAX_CODEWORDS`] and [`crate::kernels::relevance::MAX_CODEWORDS`] are
/// this.
pub const MAX_CODEWORDS: usize = 128;

/// Side of the square workgroups of the semantic rasterizers, one thread per grid sample
/// (`SAMPLE_TILE` in WGSL).
pub const SAMPLE_TILE: u32 = 8;

/// A Gaussian whose alpha at a pixel is below this is skipped there (3DGS: 1/255, invisible in
/// 8-bit colour); also the opacity below which projection culls it.
pub const ALPHA_MIN: f64 = 1.0 / 255.0;
/// Alpha is capped here so that transmittance never reaches 0 (the backward divides by it).
pub const ALPHA_MAX: f64 = 0.99;
/// Blending stops before a Gaussian that would drop a pixel's transmittance below this.
pub const T_MIN: f64 = 1e-4;

/// `x` as a WGSL float literal: Rust's shortest round-trip digits, with a point so WGSL reads
/// a float, so the shader's f32 is the same f32 as `x`.
fn wgsl_f32(x: f32) -> String {
    let s = format!("{x}");
    if s.contains('.') || s.contains('e') || !x.is_finite() {
        s
    } else {
        format!("{s}.0")
    }
}

/// The WGSL preamble every kernel is compiled behind: the shared structs and constants.
pub fn wgsl_preamble() -> String {
    let mut s =
        String::from("// Generated from crates/xgs-raster/src/kernels/layout.rs; do not edit.\n");
    s.push_str(&RenderParams::wgsl());
    s.push_str(&CameraPose::wgsl());
    s.push_str(&Splat::wgsl());
    s.push_str(&SortParams::wgsl());
    s.push_str(&LossParams::wgsl());
    s.push_str(&ReduceParams::wgsl());
    s.push_str(&AdamParams::wgsl());
    s.push_str(&RelevanceParams::wgsl());
    s.push_str(&EntropyParams::wgsl());
    s.push_str(&IsotropicParams::wgsl());
    s.push_str(&DensifyStatsParams::wgsl());
    s.push_str(&VqParams::wgsl());
    s.push_str(&SemanticParams::wgsl());
    s.push_str(&OdometryParams::wgsl());
    s.push_str(&OdometryState::wgsl());
    for (name, value) in [
        ("ALPHA_MIN", ALPHA_MIN),
        ("ALPHA_MAX", ALPHA_MAX),
        ("T_MIN", T_MIN),
        ("ODOMETRY_UNOBSERVED", ODOMETRY_UNOBSERVED),
        ("ODOMETRY_INLIER_SIGMAS", ODOMETRY_INLIER_SIGMAS),
    ] {
        s.push_str(&format!(
            "const {name}: f32 = {};\n",
            wgsl_f32(value as f32)
        ));
    }
    for (name, value) in [
        ("WORKGROUP_SIZE", WORKGROUP_SIZE),
        ("ROW_WORKGROUP_SIZE", ROW_WORKGROUP_SIZE),
        ("RELEVANCE_WORKGROUP_SIZE", RELEVANCE_WORKGROUP_SIZE),
        ("SAMPLE_TILE", SAMPLE_TILE),
        ("MAX_CODEWORDS", MAX_CODEWORDS as u32),
        ("ODOMETRY_WORKGROUP_SIZE", ODOMETRY_WORKGROUP_SIZE),
        ("ODOMETRY_SYSTEM_LEN", ODOMETRY_SYSTEM_LEN),
        (
            "ODOMETRY_SCRATCH_LEN",
            ODOMETRY_WORKGROUP_SIZE * ODOMETRY_SYSTEM_LEN,
        ),
        ("ODOMETRY_G", ODOMETRY_G),
        ("ODOMETRY_COST", ODOMETRY_COST),
        ("ODOMETRY_COUNT", ODOMETRY_COUNT),
        ("ODOMETRY_EXPOSURE", ODOMETRY_EXPOSURE),
        ("ODOMETRY_INLIERS", ODOMETRY_INLIERS),
        ("ODOMETRY_CANDIDATES", ODOMETRY_CANDIDATES),
    ] {
        s.push_str(&format!("const {name}: u32 = {value}u;\n"));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constants_reach_wgsl_exactly() {
        let pre = wgsl_preamble();
        assert!(pre.contains("const ALPHA_MIN: f32 = 0.003921569;"), "{pre}");
        assert!(pre.contains("const ALPHA_MAX: f32 = 0.99;"));
        assert!(pre.contains("const T_MIN: f32 = 0.0001;"));
        assert!(pre.contains("const WORKGROUP_SIZE: u32 = 256u;"));
        assert_eq!(wgsl_f32(1.0), "1.0");
        for x in [ALPHA_MIN, ALPHA_MAX, T_MIN] {
            assert_eq!(wgsl_f32(x as f32).parse::<f32>().unwrap(), x as f32);
        }
    }

    fn check<T>(name: &str, rust: Vec<(&'static str, usize)>) {
        let module = naga::front::wgsl::parse_str(&wgsl_preamble()).expect("preamble parses");
        let (_, ty) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("{name} not in preamble"));
        let naga::TypeInner::Struct { members, span } = &ty.inner else {
            panic!("{name} is not a struct")
        };
        assert_eq!(
            *span as usize,
            core::mem::size_of::<T>(),
            "{name}: size differs"
        );
        assert_eq!(members.len(), rust.len(), "{name}: member count differs");
        for (m, (field, offset)) in members.iter().zip(rust) {
            assert_eq!(m.name.as_deref(), Some(field));
            assert_eq!(
                m.offset as usize, offset,
                "{name}.{field}: WGSL offset {} vs Rust {offset}",
                m.offset
            );
        }
    }

    #[test]
    fn layouts_agree() {
        check::<RenderParams>("RenderParams", RenderParams::rust_offsets());
        check::<CameraPose>("CameraPose", CameraPose::rust_offsets());
        check::<Splat>("Splat", Splat::rust_offsets());
        check::<SortParams>("SortParams", SortParams::rust_offsets());
        check::<LossParams>("LossParams", LossParams::rust_offsets());
        check::<ReduceParams>("ReduceParams", ReduceParams::rust_offsets());
        check::<AdamParams>("AdamParams", AdamParams::rust_offsets());
        check::<RelevanceParams>("RelevanceParams", RelevanceParams::rust_offsets());
        check::<EntropyParams>("EntropyParams", EntropyParams::rust_offsets());
        check::<IsotropicParams>("IsotropicParams", IsotropicParams::rust_offsets());
        check::<DensifyStatsParams>("DensifyStatsParams", DensifyStatsParams::rust_offsets());
        check::<VqParams>("VqParams", VqParams::rust_offsets());
        check::<SemanticParams>("SemanticParams", SemanticParams::rust_offsets());
        check::<OdometryParams>("OdometryParams", OdometryParams::rust_offsets());
        check::<OdometryState>("OdometryState", OdometryState::rust_offsets());
        assert_eq!(ODOMETRY_SYSTEM_VEC4S as u32 * 4, ODOMETRY_SYSTEM_LEN);
    }
}
