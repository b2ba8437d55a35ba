//! Renders a map for the Thinker: colour, depth, alpha and the per-pixel codebook weights
//! `w(x)` (the Gaussians' `softmax(z)` splatted in place of their logits).

use xgs_raster::{Camera, GpuContext, GpuGaussians, RenderOptions, Renderer};

use super::decode::codebook_weights;
use crate::Result;
use crate::map::MapData;

/// One view of a map, row-major `height × width`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SemanticRender {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Colour.
    pub rgb: Vec<[f32; 3]>,
    /// Depth `Σ wᵢzᵢ / α` where `α > 1e-4`, else 0.
    pub depth: Vec<f32>,
    /// Accumulated opacity.
    pub alpha: Vec<f32>,
    /// `L` blended codebook weights per pixel (empty for a colour-only map).
    pub weights: Vec<f32>,
    /// L (0 for a colour-only map).
    pub codewords: usize,
}

/// The map's Gaussians on the GPU with `softmax(z)` as their feature channels (what the
/// pixel relevance splats); a colour-only map uploads with no channels.
pub fn upload_weights(gpu: &GpuContext, map: &MapData) -> Result<GpuGaussians> {
    let mut g = map.gaussians.clone();
    if map.semantic.is_some() {
        g.features = codebook_weights(map)?;
    } else {
        g.channels = 0;
        g.features.clear();
    }
    Ok(GpuGaussians::upload(gpu, &g)?)
}

/// Renders `gaussians` (from [`upload_weights`]) seen by `camera`.
pub fn render_map(
    renderer: &mut Renderer,
    gaussians: &GpuGaussians,
    camera: &Camera,
) -> Result<SemanticRender> {
    let out = renderer.render(gaussians, camera, &RenderOptions::default())?;
    let depth = out
        .depth
        .iter()
        .zip(&out.alpha)
        .map(|(&d, &a)| if a > 1e-4 { d / a } else { 0.0 })
        .collect();
    Ok(SemanticRender {
        width: out.width,
        height: out.height,
        rgb: out.rgb,
        depth,
        alpha: out.alpha,
        weights: out.features,
        codewords: gaussians.channels as usize,
    })
}
