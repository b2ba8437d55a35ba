//! The semantic phase: online distillation of per-Gaussian codeword logits with geometry frozen
//! ([`phase`]), the grid-sampled targets it is supervised with (`targets`), the codebook's
//! seeding (`vq_seeding`), feature renders of a finished map (`renders`) and the scores of
//! its renders ([`eval`]).

#[doc(hidden)]
pub mod eval;
#[doc(hidden)]
pub mod phase;
mod renders;
pub use renders::FeatureRenders;
mod targets;
mod vq_seeding;
