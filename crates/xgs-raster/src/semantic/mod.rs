//! The semantic phase's GPU side: per-Gaussian codebook logits learnt on a stride-s grid over
//! views whose geometry is frozen.
//!
//! A [`FrozenView`] is captured once per view from one ordinary full-resolution render (no
//! feature channels): its splats, tile lists and per-pixel last contributors. Every semantic
//! iteration then runs `semantic_softmax` (w = softmax(z) per Gaussian) → `semantic_rasterize`
//! (blend w at the grid samples only) → `semantic_decode` `decode` → `loss_reduce` →
//! `loss_backward` (F = Eᵀw as a tiled matrix product, masked cos + L1 against the target rows,
//! dL/dF in place, dL/dw = E·dL/dF tiled again; the one-thread-per-sample `loss` where the
//! grid's P×D features would not fit one buffer) → `semantic_rasterize_backward` (dL/dw_i, no
//! geometry gradients) → `semantic_softmax::backward` (dL/dz) → Adam on the logits. Projection, sorting
//! and binning are not repeated, so a step's work is proportional to the samples, 1/s² of the
//! image. Targets are a table of D-dimensional rows on the GPU (a region table, or a dense
//! map's cells) and one row index per sample, built on the host (`NO_TARGET` = masked).
//!
//! The files: `inputs` (what an iteration is given: the grid, the targets, the loss weights),
//! `view` (the frozen geometry), `field` (the logits and their kernels), `iteration` (one
//! iteration recorded into one submission).

mod field;
mod inputs;
mod iteration;
mod view;

pub use crate::kernels::layout::MAX_CODEWORDS;
pub use field::SemanticField;
pub(crate) use field::timestamp_set;
pub use inputs::{NO_TARGET, SampleGrid, SemanticLoss, SemanticStep, TargetTable, upload_f32};
pub use view::FrozenView;
