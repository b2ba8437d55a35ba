//! The optimisation kernels' structs: the losses, their reduction into the history, Adam, and
//! the mapping step's regulariser and densification statistics.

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
