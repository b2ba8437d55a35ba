//! Host-side scene description shared by the GPU pipeline and the CPU reference.
//!
//! Conventions (the whole crate follows them; see docs/ARCHITECTURE.md):
//! - Camera frame is OpenCV's: x right, y down, z forward. `world_to_camera` maps world points
//!   into that frame: `p_c = R p_w + t`.
//! - Pixel (row m, column n) of a render has its centre at `(o_w + n·s + 0.5, o_h + m·s + 0.5)` in
//!   full-resolution pixel coordinates, where `s` is the grid stride and `(o_h, o_w)` the grid
//!   offset; a full render is `s = 1`, offset 0 (same convention as gsplat).
//! - Quaternions are stored `w, x, y, z` and need not be normalised; scales are stored as
//!   natural logs; opacity as a logit.
//! - Colour is spherical harmonics (3DGS layout): `sh[i·K + k]` is the RGB coefficient `k` of
//!   Gaussian `i`, `K = (degree + 1)²`; colour = `max(0, Σ_k Y_k(dir)·sh_k + 0.5)`.

/// Gaussians, struct-of-arrays, as uploaded to the GPU.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Gaussians {
    /// Centres in world coordinates.
    pub means: Vec<[f32; 3]>,
    /// Rotations, `w, x, y, z`, normalised by the kernels (any non-zero length works).
    pub quats: Vec<[f32; 4]>,
    /// Natural logs of the axis scales, so any real value is a valid scale to optimise.
    pub log_scales: Vec<[f32; 3]>,
    /// Opacities as logits (opacity = sigmoid), for the same reason.
    pub opacity_logits: Vec<f32>,
    /// Spherical-harmonics degree, 0..=3.
    pub sh_degree: u32,
    /// `len() * sh_coeffs()` RGB coefficients.
    pub sh: Vec<[f32; 3]>,
    /// Number of feature channels per Gaussian (0 = none).
    pub channels: u32,
    /// `len() * channels` values, Gaussian-major.
    pub features: Vec<f32>,
}

/// SH basis constant of degree 0: colour `c` is stored as `(c - 0.5) / SH_C0`.
pub const SH_C0: f32 = 0.282_094_8;

impl Gaussians {
    /// Number of Gaussians (the length of `means`).
    pub fn len(&self) -> usize {
        self.means.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.means.is_empty()
    }

    /// Coefficients per colour channel for this SH degree.
    pub fn sh_coeffs(&self) -> usize {
        sh_coeffs(self.sh_degree)
    }

    /// Checks that all arrays agree in length.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.len();
        let check = |name: &str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(format!("{name}: {got} entries, expected {want}"))
            }
        };
        if self.sh_degree > 3 {
            return Err(format!("sh_degree {} > 3", self.sh_degree));
        }
        check("quats", self.quats.len(), n)?;
        check("log_scales", self.log_scales.len(), n)?;
        check("opacity_logits", self.opacity_logits.len(), n)?;
        check("sh", self.sh.len(), n * self.sh_coeffs())?;
        check("features", self.features.len(), n * self.channels as usize)?;
        Ok(())
    }

    /// Appends one Gaussian with a plain RGB colour (degree-0 SH) and the given features.
    pub fn push_rgb(
        &mut self,
        mean: [f32; 3],
        quat: [f32; 4],
        log_scale: [f32; 3],
        opacity_logit: f32,
        rgb: [f32; 3],
        features: &[f32],
    ) {
        debug_assert_eq!(self.sh_degree, 0);
        debug_assert_eq!(features.len(), self.channels as usize);
        self.means.push(mean);
        self.quats.push(quat);
        self.log_scales.push(log_scale);
        self.opacity_logits.push(opacity_logit);
        self.sh.push(rgb.map(|c| (c - 0.5) / SH_C0));
        self.features.extend_from_slice(features);
    }
}

/// SH coefficients per colour channel of degree `degree`: `(degree + 1)²`.
pub fn sh_coeffs(degree: u32) -> usize {
    ((degree + 1) * (degree + 1)) as usize
}

/// A pinhole camera with its world-to-camera pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Row-major 3×3 rotation of world-to-camera.
    pub rotation: [[f32; 3]; 3],
    /// Translation of world-to-camera: `p_c = R p_w + t`.
    pub translation: [f32; 3],
    /// Focal length along x, in pixels.
    pub fx: f32,
    /// Focal length along y, in pixels.
    pub fy: f32,
    /// Principal point x, in pixels from the left edge.
    pub cx: f32,
    /// Principal point y, in pixels from the top edge.
    pub cy: f32,
    /// Image width in pixels (full resolution, before any grid stride).
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Gaussians whose centre is nearer than this (camera z) are culled.
    pub near: f32,
    /// Gaussians whose centre is farther than this are culled.
    pub far: f32,
}

impl Camera {
    /// Identity pose looking down +z.
    pub fn identity(width: u32, height: u32, fx: f32, fy: f32, cx: f32, cy: f32) -> Self {
        Camera {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation: [0.0; 3],
            fx,
            fy,
            cx,
            cy,
            width,
            height,
            near: 0.01,
            far: 1000.0,
        }
    }

    /// Camera centre in world coordinates, `-Rᵀ t`.
    pub fn center(&self) -> [f32; 3] {
        let r = &self.rotation;
        let t = &self.translation;
        let mut c = [0.0; 3];
        for (j, cj) in c.iter_mut().enumerate() {
            *cj = -(r[0][j] * t[0] + r[1][j] * t[1] + r[2][j] * t[2]);
        }
        c
    }
}

/// How to render: full image or a strided grid of pixels, and what else to produce.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Grid stride `s ≥ 1`; 1 renders every pixel.
    pub stride: u32,
    /// Grid offset `(o_h, o_w)`, each `< stride`.
    pub offset: [u32; 2],
    /// Colour composited behind the Gaussians, weighted by the final transmittance.
    pub background: [f32; 3],
    /// Count, per Gaussian, the output pixels it was blended into.
    pub count_touched: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            stride: 1,
            offset: [0, 0],
            background: [0.0; 3],
            count_touched: false,
        }
    }
}

impl RenderOptions {
    /// A strided-grid render: every `stride`-th pixel from row `offset_h`, column `offset_w`.
    pub fn grid(stride: u32, offset_h: u32, offset_w: u32) -> Self {
        RenderOptions {
            stride,
            offset: [offset_h, offset_w],
            ..Default::default()
        }
    }

    /// Output size `(width, height)` of the compact render for a camera.
    pub fn output_size(&self, camera: &Camera) -> (u32, u32) {
        let s = self.stride.max(1);
        let w = camera.width.saturating_sub(self.offset[1]).div_ceil(s);
        let h = camera.height.saturating_sub(self.offset[0]).div_ceil(s);
        (w, h)
    }
}

/// Per-pixel outputs of a render, row-major over the (compact) output grid.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RenderOutput {
    /// Output width: the camera's, or the grid's compact width.
    pub width: u32,
    /// Output height.
    pub height: u32,
    /// Colour, composited over the background.
    pub rgb: Vec<[f32; 3]>,
    /// Expected depth `Σ wᵢ zᵢ` (not divided by alpha).
    pub depth: Vec<f32>,
    /// Accumulated alpha `1 - T_final`.
    pub alpha: Vec<f32>,
    /// `width·height·channels`, pixel-major.
    pub features: Vec<f32>,
    /// Transmittance after the last blended Gaussian.
    pub final_t: Vec<f32>,
    /// Number of Gaussians blended into the pixel (alpha ≥ 1/255, before termination).
    pub n_contrib: Vec<u32>,
    /// Per Gaussian: output pixels it was blended into (empty unless requested).
    pub touched: Vec<u32>,
}

/// dL/d(outputs) of a render, laid out as [`RenderOutput`] (empty vectors mean zero).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OutputGrads {
    /// dL/d[`RenderOutput::rgb`].
    pub rgb: Vec<[f32; 3]>,
    /// dL/d[`RenderOutput::depth`].
    pub depth: Vec<f32>,
    /// dL/d[`RenderOutput::alpha`].
    pub alpha: Vec<f32>,
    /// dL/d[`RenderOutput::features`].
    pub features: Vec<f32>,
}

/// dL/d(every parameter) of [`Gaussians`], same layout, plus the camera pose.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Gradients {
    /// dL/d[`Gaussians::means`].
    pub means: Vec<[f32; 3]>,
    /// dL/d[`Gaussians::quats`] (of the raw, unnormalised quaternion).
    pub quats: Vec<[f32; 4]>,
    /// dL/d[`Gaussians::log_scales`].
    pub log_scales: Vec<[f32; 3]>,
    /// dL/d[`Gaussians::opacity_logits`].
    pub opacity_logits: Vec<f32>,
    /// dL/d[`Gaussians::sh`].
    pub sh: Vec<[f32; 3]>,
    /// dL/d[`Gaussians::features`].
    pub features: Vec<f32>,
    /// dL/dτ for the left perturbation `T_cw ← exp(τ)·T_cw`, `τ = (ρ, θ)`.
    pub pose: [f32; 6],
}
