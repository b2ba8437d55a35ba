//! Structs shared by WGSL and Rust, defined once.
//!
//! Each struct is declared here, in Rust, through [`gpu_struct!`]; the macro also emits the WGSL
//! declaration, and every kernel's source is compiled behind [`wgsl_preamble`]. The `layouts_agree`
//! test parses that WGSL with naga and checks every member offset and struct size against
//! Rust's, so the two sides cannot drift apart.

/// WGSL spelling of a Rust field type.
pub trait WgslType {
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
                $( s.push_str(&format!("    {}: {},\n", stringify!($field), <$ty as $crate::layout::WgslType>::WGSL)); )*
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
        pub fx: f32,
        pub fy: f32,
        pub cx: f32,
        pub cy: f32,
        /// Full-resolution image size.
        pub width: u32,
        pub height: u32,
        pub near: f32,
        pub far: f32,
        /// Grid stride and offset (`stride = 1`, offset 0: full render).
        pub stride: u32,
        pub offset_x: u32,
        pub offset_y: u32,
        /// Compact output size.
        pub out_width: u32,
        pub out_height: u32,
        /// Output tiles (16×16 output pixels each).
        pub tiles_x: u32,
        pub tiles_y: u32,
        pub num_gaussians: u32,
        pub sh_degree: u32,
        /// Feature channels rounded up to vec4s.
        pub feature_vec4s: u32,
        pub count_touched: u32,
        /// Backward only: skip every gradient the camera pose does not need (tracking).
        pub pose_only: u32,
        /// Intersections the buffers hold; emit drops any beyond it (flagged by the count).
        pub isect_capacity: u32,
        /// Side of an output tile in output pixels (16 for full renders, smaller for grids so a
        /// tile keeps covering a small image region).
        pub tile_size: u32,
        pub _pad3: u32,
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
        pub shift: u32,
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
        /// `loss_features`: channels used, and channels rounded up to vec4s.
        pub channels: u32,
        pub feature_vec4s: u32,
        /// Bit 0: read `weight_from_pixel`; bit 1: RGB uses the depth mask (`loss_rgbd`).
        pub flags: u32,
        /// `loss_rgbd`: `λ_rgb/(3P)`, `λ_depth/P`; `loss_features`: `λ_cos/P`, `λ_l1/(C·P)`.
        pub scale_a: f32,
        pub scale_b: f32,
        /// Depth mask: rendered alpha must exceed this.
        pub alpha_threshold: f32,
        pub _pad: u32,
    }
}

gpu_struct! {
    /// Constants of one fixed-order sum of loss partials into the loss history.
    pub struct ReduceParams {
        pub count: u32,
        /// Slot of `loss_history` written.
        pub slot: u32,
        /// Nonzero: add to the slot (a second loss term of the same iteration) instead of
        /// overwriting it.
        pub accumulate: u32,
        pub _pad: u32,
    }
}

gpu_struct! {
    /// Constants of one Adam step over one parameter group.
    pub struct AdamParams {
        pub lr: f32,
        pub beta1: f32,
        pub beta2: f32,
        pub eps: f32,
        /// `1 − β1`, `1 − β2` rounded from f64: `1.0 − 0.999` in f32 is off by 5e-5 relative.
        pub one_minus_beta1: f32,
        pub one_minus_beta2: f32,
        /// `1 − β1ᵗ` and `1 − β2ᵗ`, computed on the host in f64 (it knows `t`).
        pub bias_correction1: f32,
        pub bias_correction2: f32,
        /// Values in the group (flat f32).
        pub count: u32,
        /// Nonzero: zero the gradient after reading it (the backward accumulates).
        pub zero_grads: u32,
        pub _pad0: u32,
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
        pub _pad0: u32,
    }
}

gpu_struct! {
    /// Constants of one `entropy` dispatch (Shannon entropy of softmax rows, sort keys).
    pub struct EntropyParams {
        pub count: u32,
        pub codewords: u32,
        pub _pad0: u32,
        pub _pad1: u32,
    }
}

gpu_struct! {
    /// Constants of one `isotropic` dispatch (the scale regulariser's gradient).
    pub struct IsotropicParams {
        /// Gaussians, one thread each.
        pub count: u32,
        /// λ of `L_iso = λ/(3N) Σ_i Σ_j |s_ij − s̄_i|` (N = `count`).
        pub weight: f32,
        pub _pad0: u32,
        pub _pad1: u32,
    }
}

gpu_struct! {
    /// Constants of the VQ kernels (`vq_assign`, `vq_accumulate`, `vq_update`).
    pub struct VqParams {
        /// Features in the batch (N), their dimension (D), codewords (L).
        pub count: u32,
        pub dim: u32,
        pub codewords: u32,
        /// Reservoir rows `vq_update` may draw dead-code replacements from.
        pub reservoir_rows: u32,
        /// Confidence temperature τ and the mask threshold γ on `max_k p_nk`.
        pub temperature: f32,
        pub min_confidence: f32,
        /// EMA decay λ (0: replace, the warm start), ε, dead-code threshold δ.
        pub decay: f32,
        pub eps: f32,
        pub dead_threshold: f32,
        pub _pad0: u32,
        pub _pad1: u32,
        pub _pad2: u32,
    }
}

gpu_struct! {
    /// Constants of the semantic kernels (`semantic_softmax`, `semantic_rasterize`,
    /// `semantic_rasterize_backward`, `semantic_decode`) over one frozen view.
    pub struct SemanticParams {
        /// Gaussians and codewords L (logit channels; `weight_vec4s` = ⌈L/4⌉).
        pub num_gaussians: u32,
        pub codewords: u32,
        pub weight_vec4s: u32,
        /// Embedding dimension D.
        pub dim: u32,
        /// Full-resolution size and the frozen view's 16×16 tiles per row.
        pub width: u32,
        pub height: u32,
        pub tiles_x: u32,
        pub tile_size: u32,
        /// Grid stride and offset; compact size `out_width × out_height`.
        pub stride: u32,
        pub offset_x: u32,
        pub offset_y: u32,
        pub out_width: u32,
        pub out_height: u32,
        /// `λ_cos/P` and `λ_l1/(D·P)` (P = compact samples).
        pub scale_cos: f32,
        pub scale_l1: f32,
        pub _pad0: u32,
    }
}

/// The WGSL preamble every kernel is compiled behind.
pub fn wgsl_preamble() -> String {
    let mut s = String::from("// Generated from crates/xgs-raster/src/layout.rs; do not edit.\n");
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
    s.push_str(&VqParams::wgsl());
    s.push_str(&SemanticParams::wgsl());
    s.push_str("const ALPHA_MIN: f32 = 0.003921569;\nconst ALPHA_MAX: f32 = 0.99;\nconst T_MIN: f32 = 0.0001;\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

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
        check::<VqParams>("VqParams", VqParams::rust_offsets());
        check::<SemanticParams>("SemanticParams", SemanticParams::rust_offsets());
    }
}
