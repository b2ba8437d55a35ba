//! Feature renders of a finished map for the outputs (mIoU, semantic panels): one semantic
//! field holds the logits for every view, where a field per view would upload `N × L` floats
//! and allocate its training buffers each time.

use xgs_raster::semantic::{FrozenView, SampleGrid, SemanticField};
use xgs_raster::{Camera, GpuGaussians};

use super::phase::SemanticPhase;
use crate::Result;

impl SemanticPhase {
    /// Renders of `map`'s decoded features, view after view, on one upload of the logits (a
    /// field of `N × L` floats per view otherwise); `None` before the codebook exists.
    pub fn feature_renders<'a>(
        &'a mut self,
        map: &'a GpuGaussians,
    ) -> Result<Option<FeatureRenders<'a>>> {
        if self.vq.is_none() {
            return Ok(None);
        }
        let mut field = SemanticField::new(&self.gpu, map.len, self.cfg.codewords)?;
        let n = map.len as usize * self.l();
        if self.logits.len() >= n {
            field.set_logits(&self.logits[..n])?;
        } else {
            let mut logits = self.logits.to_vec();
            logits.resize(n, 0.0);
            field.set_logits(&logits)?;
        }
        Ok(Some(FeatureRenders {
            phase: self,
            map,
            field,
        }))
    }
}

/// Feature renders of one map sharing one semantic field (see
/// [`SemanticPhase::feature_renders`]).
pub struct FeatureRenders<'a> {
    phase: &'a mut SemanticPhase,
    map: &'a GpuGaussians,
    field: SemanticField,
}

impl FeatureRenders<'_> {
    /// The decoded features seen from `cam` at stride `stride`: `(width, height, P × D)`.
    pub fn render(&mut self, cam: &Camera, stride: u32) -> Result<(u32, u32, Vec<f32>)> {
        let p = &mut *self.phase;
        let vq = p.vq.as_ref().expect("checked by feature_renders");
        let view = FrozenView::capture(&mut p.renderer, self.map, cam)?;
        let grid = SampleGrid {
            stride,
            offset: [0, 0],
        };
        let (w, h) = grid.size(p.width, p.height);
        let f = self
            .field
            .render_features(&view, grid, (&vq.codebook, p.dim as u32))?;
        Ok((w, h, f))
    }
}
