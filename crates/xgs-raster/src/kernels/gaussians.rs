//! Gaussians and their gradients resident on the GPU, in the padded layout the kernels read.

use super::buffers::storage;
use crate::gpu::{GpuContext, GpuError};
use crate::scene::{Gaussians, Gradients, sh_coeffs};

/// Gaussians resident on the GPU, padded to vec4s where the kernels read vectors.
pub struct GpuGaussians {
    /// Number of Gaussians.
    pub len: u32,
    /// SH degree, as [`Gaussians::sh_degree`].
    pub sh_degree: u32,
    /// Feature channels per Gaussian, as [`Gaussians::channels`].
    pub channels: u32,
    /// `vec4` per Gaussian (w unused).
    pub means: wgpu::Buffer,
    /// `vec4` per Gaussian, `w, x, y, z`.
    pub quats: wgpu::Buffer,
    /// `vec4` per Gaussian (w unused).
    pub log_scales: wgpu::Buffer,
    /// One `f32` per Gaussian.
    pub opacity_logits: wgpu::Buffer,
    /// RGB triples, `sh_coeffs(sh_degree)` per Gaussian, unpadded.
    pub sh: wgpu::Buffer,
    /// `feature_vec4s()` vec4s per Gaussian, zero-padded past `channels`.
    pub features: wgpu::Buffer,
}

fn upload(gpu: &GpuContext, label: &str, data: &[f32]) -> wgpu::Buffer {
    let buf = storage(gpu, label, (data.len() * 4) as u64);
    if !data.is_empty() {
        gpu.queue.write_buffer(&buf, 0, bytemuck::cast_slice(data));
    }
    buf
}

fn pad4<const N: usize>(v: &[[f32; N]]) -> Vec<f32> {
    v.iter()
        .flat_map(|a| (0..4).map(move |k| if k < N { a[k] } else { 0.0 }))
        .collect()
}

impl GpuGaussians {
    /// Feature vec4s per Gaussian: `channels` rounded up to whole vec4s.
    pub fn feature_vec4s(&self) -> u32 {
        self.channels.div_ceil(4)
    }

    /// Uploads `g`, padded; arrays whose lengths disagree are an `Err`.
    pub fn upload(gpu: &GpuContext, g: &Gaussians) -> Result<GpuGaussians, GpuError> {
        g.validate().map_err(GpuError::Input)?;
        let n = u32::try_from(g.len()).map_err(|_| GpuError::Input("too many Gaussians".into()))?;
        let c = g.channels as usize;
        let fv = c.div_ceil(4) * 4;
        let mut features = vec![0.0f32; g.len() * fv];
        for i in 0..g.len() {
            features[i * fv..i * fv + c].copy_from_slice(&g.features[i * c..(i + 1) * c]);
        }
        let sh: Vec<f32> = g.sh.iter().flatten().copied().collect();
        Ok(GpuGaussians {
            len: n,
            sh_degree: g.sh_degree,
            channels: g.channels,
            means: upload(gpu, "means", &pad4(&g.means)),
            quats: upload(gpu, "quats", &pad4(&g.quats)),
            log_scales: upload(gpu, "log_scales", &pad4(&g.log_scales)),
            opacity_logits: upload(gpu, "opacity_logits", &g.opacity_logits),
            sh: upload(gpu, "sh", &sh),
            features: upload(gpu, "features", &features),
        })
    }

    /// A copy made on the GPU (no host round trip): how mapping hands tracking a frozen
    /// snapshot of the map it keeps optimising.
    pub fn duplicate(&self, gpu: &GpuContext) -> GpuGaussians {
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        let mut copy = |b: &wgpu::Buffer| {
            let out = storage(gpu, "gaussians snapshot", b.size());
            enc.copy_buffer_to_buffer(b, 0, &out, 0, b.size());
            out
        };
        let g = GpuGaussians {
            len: self.len,
            sh_degree: self.sh_degree,
            channels: self.channels,
            means: copy(&self.means),
            quats: copy(&self.quats),
            log_scales: copy(&self.log_scales),
            opacity_logits: copy(&self.opacity_logits),
            sh: copy(&self.sh),
            features: copy(&self.features),
        };
        gpu.submit([enc.finish()]);
        g
    }

    /// Reads the Gaussians back (for saving maps and tests).
    pub fn download(&self, gpu: &GpuContext) -> Result<Gaussians, GpuError> {
        let n = self.len as usize;
        let v4 = |b: &wgpu::Buffer| gpu.read::<[f32; 4]>(b, n);
        let means = v4(&self.means)?
            .into_iter()
            .map(|a| [a[0], a[1], a[2]])
            .collect();
        let quats = v4(&self.quats)?;
        let log_scales = v4(&self.log_scales)?
            .into_iter()
            .map(|a| [a[0], a[1], a[2]])
            .collect();
        let opacity_logits = gpu.read::<f32>(&self.opacity_logits, n)?;
        let sh = gpu.read::<[f32; 3]>(&self.sh, n * sh_coeffs(self.sh_degree))?;
        let c = self.channels as usize;
        let fv = self.feature_vec4s() as usize * 4;
        let padded = gpu.read::<f32>(&self.features, n * fv)?;
        let features = (0..n)
            .flat_map(|i| padded[i * fv..i * fv + c].to_vec())
            .collect();
        Ok(Gaussians {
            means,
            quats,
            log_scales,
            opacity_logits,
            sh_degree: self.sh_degree,
            sh,
            channels: self.channels,
            features,
        })
    }
}

/// Gradients resident on the GPU, laid out as [`GpuGaussians`] (vec4-padded where it is).
pub struct GpuGradients {
    /// Number of Gaussians these are the gradients of.
    pub len: u32,
    /// Their SH degree.
    pub sh_degree: u32,
    /// Their feature channels.
    pub channels: u32,
    /// dL/d(means), vec4-padded.
    pub means: wgpu::Buffer,
    /// dL/d(raw quaternions), vec4.
    pub quats: wgpu::Buffer,
    /// dL/d(log-scales), vec4-padded.
    pub log_scales: wgpu::Buffer,
    /// dL/d(opacity logits).
    pub opacity_logits: wgpu::Buffer,
    /// dL/d(SH coefficients), RGB triples.
    pub sh: wgpu::Buffer,
    /// Accumulated with atomics by the rasterizer backward: cleared by each backward.
    pub features: wgpu::Buffer,
    /// dL/dτ, τ = (ρ, θ) (6 floats of 8).
    pub pose: wgpu::Buffer,
}

impl GpuGradients {
    /// Gradient buffers shaped for `g` (contents undefined until a backward writes them).
    pub fn new(gpu: &GpuContext, g: &GpuGaussians) -> GpuGradients {
        let n = g.len as u64;
        GpuGradients {
            len: g.len,
            sh_degree: g.sh_degree,
            channels: g.channels,
            means: storage(gpu, "v_means", n * 16),
            quats: storage(gpu, "v_quats", n * 16),
            log_scales: storage(gpu, "v_log_scales", n * 16),
            opacity_logits: storage(gpu, "v_opacity_logits", n * 4),
            sh: storage(gpu, "v_sh", n * sh_coeffs(g.sh_degree) as u64 * 12),
            features: storage(gpu, "v_features", n * g.feature_vec4s() as u64 * 16),
            pose: storage(gpu, "v_pose", 32),
        }
    }

    /// Reads the gradients back, unpadded, as [`Gradients`].
    pub fn download(&self, gpu: &GpuContext) -> Result<Gradients, GpuError> {
        let n = self.len as usize;
        let v4 = |b: &wgpu::Buffer| gpu.read::<[f32; 4]>(b, n);
        let c = self.channels as usize;
        let fv = self.channels.div_ceil(4) as usize * 4;
        let padded = gpu.read::<f32>(&self.features, n * fv)?;
        let pose = gpu.read::<f32>(&self.pose, 6)?;
        Ok(Gradients {
            means: v4(&self.means)?
                .into_iter()
                .map(|a| [a[0], a[1], a[2]])
                .collect(),
            quats: v4(&self.quats)?,
            log_scales: v4(&self.log_scales)?
                .into_iter()
                .map(|a| [a[0], a[1], a[2]])
                .collect(),
            opacity_logits: gpu.read::<f32>(&self.opacity_logits, n)?,
            sh: gpu.read::<[f32; 3]>(&self.sh, n * sh_coeffs(self.sh_degree))?,
            features: (0..n)
                .flat_map(|i| padded[i * fv..i * fv + c].to_vec())
                .collect(),
            pose: [pose[0], pose[1], pose[2], pose[3], pose[4], pose[5]],
        })
    }
}
