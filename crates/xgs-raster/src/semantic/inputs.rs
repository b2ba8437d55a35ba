//! What a semantic iteration is given: where its samples are, the target rows they are
//! compared with, and how the loss weighs the two terms.

use super::view::FrozenView;
use crate::gpu::{GpuContext, GpuError};
use crate::kernels::buffers::storage;

/// A sample grid: stride and offset `(o_y, o_x)`; the compact size is rigid,
/// `⌈H/s⌉ × ⌈W/s⌉`, with samples past the image edge masked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SampleGrid {
    /// Samples are every `stride`-th pixel.
    pub stride: u32,
    /// Pixel `(row, column)` of sample (0, 0), each `< stride`.
    pub offset: [u32; 2],
}

impl SampleGrid {
    /// Compact grid size `(columns, rows)` over a `width × height` image.
    pub fn size(&self, width: u32, height: u32) -> (u32, u32) {
        let s = self.stride.max(1);
        (width.div_ceil(s), height.div_ceil(s))
    }

    /// The full-resolution pixel `(u, v)` of compact sample `(m, n)`, `None` outside.
    pub fn pixel(&self, m: u32, n: u32, width: u32, height: u32) -> Option<(u32, u32)> {
        let u = self.offset[0] + m * self.stride;
        let v = self.offset[1] + n * self.stride;
        (u < height && v < width).then_some((u, v))
    }
}

/// Target row of a masked sample (background, outside the image).
pub const NO_TARGET: u32 = u32::MAX;

/// A storage buffer holding `data` (a codebook for [`SemanticStep::codebook`], tests).
pub fn upload_f32(gpu: &GpuContext, label: &str, data: &[f32]) -> wgpu::Buffer {
    let b = storage(gpu, label, (data.len() * 4) as u64);
    if !data.is_empty() {
        gpu.queue.write_buffer(&b, 0, bytemuck::cast_slice(data));
    }
    b
}

/// A table of D-dimensional target rows on the GPU (a region-feature table, or a dense map's
/// cells in row-major cell order).
pub struct TargetTable {
    /// Number of rows.
    pub rows: u32,
    /// D, the length of a row.
    pub dim: u32,
    pub(super) buffer: wgpu::Buffer,
}

impl TargetTable {
    /// Uploads `table` (row-major, `dim` per row); a length that is no multiple of `dim`, or
    /// `dim = 0`, is an `Err`.
    pub fn upload(gpu: &GpuContext, table: &[f32], dim: u32) -> Result<TargetTable, GpuError> {
        if dim == 0 || !table.len().is_multiple_of(dim as usize) {
            return Err(GpuError::Input(format!(
                "target table of {} values, D = {dim}",
                table.len()
            )));
        }
        let buffer = storage(gpu, "semantic target table", (table.len() * 4) as u64);
        if !table.is_empty() {
            gpu.queue
                .write_buffer(&buffer, 0, bytemuck::cast_slice(table));
        }
        Ok(TargetTable {
            rows: (table.len() / dim as usize) as u32,
            dim,
            buffer,
        })
    }
}

/// Loss weights: `λ_cos·Σ(1 − cos)/V + λ_l1·Σ|F − t|/(D·V)` over the V valid samples (the
/// target rows that are not [`NO_TARGET`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SemanticLoss {
    /// Weight of the cosine term.
    pub lambda_cos: f32,
    /// Weight of the L1 term.
    pub lambda_l1: f32,
}

/// One semantic iteration's inputs.
pub struct SemanticStep<'a> {
    /// The view's frozen geometry.
    pub view: &'a FrozenView,
    /// `L×D` codebook (e.g. `vq::GpuVq::codebook`).
    pub codebook: &'a wgpu::Buffer,
    /// The target rows.
    pub table: &'a TargetTable,
    /// One row of `table` per compact sample (row-major), [`NO_TARGET`] = masked.
    pub rows: &'a [u32],
    /// Where the samples are.
    pub grid: SampleGrid,
    /// The loss weights.
    pub loss: SemanticLoss,
    /// Adam's learning rate for the logits.
    pub lr: f32,
}
