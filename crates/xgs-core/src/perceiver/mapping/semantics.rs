//! Where mapping hands over to the semantic phase: a keyframe's late semantic input, the
//! window's semantic iterations on frozen geometry, and the semantic map written out. Kept
//! apart from the geometric steps because semantics are optional.

use xgs_raster::Gaussians;

use super::mapper::Mapper;
use crate::Result;

impl Mapper {
    /// The semantic input of a keyframe added earlier without one
    /// ([`crate::perceiver::online::frame_loop::Perceiver::add_semantics`]): updates the codebook and supervises the keyframe
    /// while it stays in the window, running the window's semantic iterations again. Nothing
    /// when semantics are off.
    pub fn add_semantics(
        &mut self,
        frame: usize,
        input: &crate::io::frame::SemanticInput,
    ) -> Result<()> {
        let in_window = self.window.keyframes().iter().any(|k| k.frame == frame);
        let Some(s) = &mut self.semantic else {
            return Ok(());
        };
        s.observe(frame, input, &format!("frame {frame}"), true)?;
        if let Some(m) = &self.gpu_map.gaussians {
            s.resize(m.len as usize);
        }
        if !in_window {
            // Gone from the window: the codebook learnt from it, nothing to supervise.
            s.forget(frame);
            return Ok(());
        }
        // The window's semantic iterations, now that this keyframe supervises them.
        self.optimise_semantics()
    }

    /// The semantic phase over the window, geometry frozen (nothing without semantic inputs).
    pub(super) fn optimise_semantics(&mut self) -> Result<()> {
        let views: Vec<(usize, xgs_raster::Camera)> = self
            .window
            .keyframes()
            .iter()
            .map(|k| (k.frame, self.camera(&k.pose)))
            .collect();
        match (&mut self.semantic, &self.gpu_map.gaussians) {
            (Some(s), Some(map)) if s.active() => s.optimise(map, &views),
            _ => Ok(()),
        }
    }

    /// The map for `map/`: `g` with the logits as its features (channels = L), the codebook
    /// and the supervision counts, when semantics ran (Gaussians inserted after the last
    /// semantic phase get zero logits, so the semantics always cover the whole map).
    pub fn map_data(&self, mut g: Gaussians) -> Result<crate::map::MapData> {
        let state = self.semantic.as_ref().and_then(|s| s.state(g.len()));
        let semantic = state.map(|st| {
            g.channels = st.codewords;
            g.features = st.logits.to_vec();
            st.to_map("semantic-input", None)
        });
        Ok(crate::map::MapData {
            gaussians: g,
            semantic,
        })
    }
}
