//! What an optimisation step is given besides the Gaussians and the camera: the target image
//! it is compared with and the learning rate of each parameter group.

use crate::gpu::{GpuContext, GpuError};
use crate::kernels::buffers::storage;

/// A target image on the GPU: RGB and depth (metres, ≤ 0 = invalid) per output pixel.
pub struct Target {
    /// Width of the output grid it is compared with.
    pub width: u32,
    /// Its height.
    pub height: u32,
    /// `vec4` (r, g, b, depth) per pixel, as the loss kernel reads it.
    pub rgbd: wgpu::Buffer,
    /// Per-pixel loss weight (`weight_from_pixel`); `None`: 1 everywhere.
    pub weight: Option<wgpu::Buffer>,
}

impl Target {
    /// Uploads a `width × height` target; lengths other than `width·height` are an `Err`.
    pub fn upload(
        gpu: &GpuContext,
        width: u32,
        height: u32,
        rgb: &[[f32; 3]],
        depth: &[f32],
    ) -> Result<Target, GpuError> {
        let t = Target {
            width,
            height,
            rgbd: storage(gpu, "target_rgbd_from_pixel", (width * height) as u64 * 16),
            weight: None,
        };
        t.write(gpu, rgb, depth)?;
        Ok(t)
    }

    /// Overwrites the target in place (a new frame of the same size: no new buffer).
    pub fn write(&self, gpu: &GpuContext, rgb: &[[f32; 3]], depth: &[f32]) -> Result<(), GpuError> {
        let px = (self.width * self.height) as usize;
        if rgb.len() != px || depth.len() != px {
            return Err(GpuError::Input(format!(
                "target {}×{}: {} colours and {} depths",
                self.width,
                self.height,
                rgb.len(),
                depth.len()
            )));
        }
        let data: Vec<[f32; 4]> = rgb
            .iter()
            .zip(depth)
            .map(|(c, d)| [c[0], c[1], c[2], *d])
            .collect();
        gpu.queue
            .write_buffer(&self.rgbd, 0, bytemuck::cast_slice(&data));
        Ok(())
    }

    /// Weights every pixel's loss terms (0 leaves a pixel out: one the image does not
    /// observe); lengths other than `width·height` are an `Err`.
    pub fn set_weight(&mut self, gpu: &GpuContext, weight: &[f32]) -> Result<(), GpuError> {
        let px = (self.width * self.height) as usize;
        if weight.len() != px {
            return Err(GpuError::Input(format!(
                "target {}×{}: {} weights",
                self.width,
                self.height,
                weight.len()
            )));
        }
        let buf = self
            .weight
            .get_or_insert_with(|| storage(gpu, "weight_from_pixel", px as u64 * 4));
        gpu.queue.write_buffer(buf, 0, bytemuck::cast_slice(weight));
        Ok(())
    }
}

/// Per-group learning rates; `None` freezes the group.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LearningRates {
    /// Rate of [`Gaussians::means`](crate::Gaussians::means).
    pub means: Option<f32>,
    /// Rate of the raw quaternions.
    pub quats: Option<f32>,
    /// Rate of the log-scales.
    pub log_scales: Option<f32>,
    /// Rate of the opacity logits.
    pub opacity_logits: Option<f32>,
    /// Rate of every SH coefficient.
    pub sh: Option<f32>,
    /// Rate of the feature channels.
    pub features: Option<f32>,
}

impl Default for LearningRates {
    /// 3DGS's rates (position at MonoGS's SLAM scale), features frozen.
    fn default() -> Self {
        LearningRates {
            means: Some(1.6e-4),
            quats: Some(1e-3),
            log_scales: Some(5e-3),
            opacity_logits: Some(5e-2),
            sh: Some(2.5e-3),
            features: None,
        }
    }
}
