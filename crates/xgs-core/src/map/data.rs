//! A map in memory: the Gaussians and, with semantics, the codebook that reads their logits.
//! Apart from the files that hold it, which all take it.

use xgs_raster::Gaussians;

/// The semantic side of a map: per-Gaussian codebook logits live in `Gaussians::features`
/// (`channels` = L); this is the codebook that turns them into D-dimensional embeddings.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Semantic {
    /// Embedding dimension D.
    pub dim: usize,
    /// Name of the encoder the embeddings come from (e.g. "clip-vit-b16").
    pub encoder: String,
    /// `L × D`, row-major.
    pub codebook: Vec<f32>,
    /// Per Gaussian, how many keyframe phases supervised its logits (0: never; its logits are
    /// the untrained zeros). `None`: unknown (every Gaussian counts as supervised).
    pub supervision: Option<Vec<f32>>,
    /// `K × D` embeddings of the negative phrases, from the map's encoder.
    pub negatives: Option<Vec<f32>>,
}

/// A map in memory.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MapData {
    /// The Gaussians (with semantic logits as features when `semantic` is set).
    pub gaussians: Gaussians,
    /// `None` for a colour-only map (the PLY alone never carries it).
    pub semantic: Option<Semantic>,
}
