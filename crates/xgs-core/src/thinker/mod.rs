//! The Thinker: what is read out of a semantic map (decoded features, prompt relevance,
//! entropy tokens for generative VLMs). It reads maps; it never changes or optimises them.
//!
//! Definitions (docs/ARCHITECTURE.md, "Thinker", says why):
//! - A Gaussian's codebook weights are `wᵢ = softmax(zᵢ)` over its `L` logits `zᵢ`
//!   (`Gaussians::features`, `channels = L`); its decoded feature is `f̂ᵢ = Eᵀwᵢ` (`E` the
//!   `L×D` codebook), normalised `f̃ᵢ = f̂ᵢ / (‖f̂ᵢ‖ + ε)`.
//! - A pixel's weights `w(x)` are the alpha-blended `wᵢ` of the Gaussians covering it.

pub mod calibrate;
pub mod decode;
pub mod gpu;
// The grounding benchmark and its oracle serve `xgs bench-thinker`; not an API.
#[doc(hidden)]
pub mod grounding;
#[doc(hidden)]
pub mod oracle;
pub mod prompt;
pub mod render;
pub mod select;

pub use calibrate::Threshold;
pub use decode::{codebook_weights, decode_features, decode_weights, entropy_f64};
pub use gpu::{RelevanceImage, Thinker, Tokens};
pub use prompt::Prompt;
pub use render::{SemanticRender, render_map, upload_weights};

/// `ε` of `f̃ = f̂ / (‖f̂‖ + ε)`.
pub const NORM_EPS: f32 = 1e-6;
/// The relevance temperature τ (the paper's default).
pub const DEFAULT_TAU: f32 = 10.0;
/// The canonical negative phrases of the contrastive relevance.
pub use crate::map::CANONICAL_NEGATIVES;

#[cfg(test)]
mod tests;
