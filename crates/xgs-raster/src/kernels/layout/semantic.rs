//! The feature kernels' structs and constants: vector quantisation, the semantic phase, and
//! the Thinker's relevance and entropy.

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
