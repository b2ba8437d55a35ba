//! f64 mirrors of the scene types, so the reference (and its finite-difference tests) can work
//! without f32 rounding; conversions from and to the f32 types the GPU uses.
//!
//! Conversions never panic: a Gaussian whose arrays are too short (see [`Gaussians::validate`])
//! reads its missing values as NaN, and the projection culls it like any non-finite Gaussian.

use crate::scene::{Camera, Gaussians, Gradients, OutputGrads, RenderOutput};

/// [`Gaussians`] in f64, same layout.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Gaussians64 {
    /// [`Gaussians::means`], in f64.
    pub means: Vec<[f64; 3]>,
    /// [`Gaussians::quats`], in f64.
    pub quats: Vec<[f64; 4]>,
    /// [`Gaussians::log_scales`], in f64.
    pub log_scales: Vec<[f64; 3]>,
    /// [`Gaussians::opacity_logits`], in f64.
    pub opacity_logits: Vec<f64>,
    /// [`Gaussians::sh_degree`], in f64.
    pub sh_degree: u32,
    /// [`Gaussians::sh`], in f64.
    pub sh: Vec<[f64; 3]>,
    /// [`Gaussians::channels`], in f64.
    pub channels: usize,
    /// [`Gaussians::features`], in f64.
    pub features: Vec<f64>,
}

/// [`Camera`] in f64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera64 {
    /// [`Camera::rotation`], in f64.
    pub rotation: [[f64; 3]; 3],
    /// [`Camera::translation`], in f64.
    pub translation: [f64; 3],
    /// [`Camera::fx`], in f64.
    pub fx: f64,
    /// [`Camera::fy`], in f64.
    pub fy: f64,
    /// [`Camera::cx`], in f64.
    pub cx: f64,
    /// [`Camera::cy`], in f64.
    pub cy: f64,
    /// [`Camera::width`], in f64.
    pub width: u32,
    /// [`Camera::height`], in f64.
    pub height: u32,
    /// [`Camera::near`], in f64.
    pub near: f64,
    /// [`Camera::far`], in f64.
    pub far: f64,
}

/// [`RenderOutput`] in f64.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Render64 {
    /// [`RenderOutput::width`], in f64.
    pub width: u32,
    /// [`RenderOutput::height`], in f64.
    pub height: u32,
    /// [`RenderOutput::rgb`], in f64.
    pub rgb: Vec<[f64; 3]>,
    /// [`RenderOutput::depth`], in f64.
    pub depth: Vec<f64>,
    /// [`RenderOutput::alpha`], in f64.
    pub alpha: Vec<f64>,
    /// [`RenderOutput::features`], in f64.
    pub features: Vec<f64>,
    /// [`RenderOutput::final_t`], in f64.
    pub final_t: Vec<f64>,
    /// [`RenderOutput::n_contrib`], in f64.
    pub n_contrib: Vec<u32>,
    /// [`RenderOutput::touched`], in f64.
    pub touched: Vec<u32>,
}

/// [`OutputGrads`] in f64 (empty vectors, or missing entries, mean zero).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OutputGrads64 {
    /// [`OutputGrads::rgb`], in f64.
    pub rgb: Vec<[f64; 3]>,
    /// [`OutputGrads::depth`], in f64.
    pub depth: Vec<f64>,
    /// [`OutputGrads::alpha`], in f64.
    pub alpha: Vec<f64>,
    /// [`OutputGrads::features`], in f64.
    pub features: Vec<f64>,
}

/// [`Gradients`] in f64.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Gradients64 {
    /// [`Gradients::means`], in f64.
    pub means: Vec<[f64; 3]>,
    /// [`Gradients::quats`], in f64.
    pub quats: Vec<[f64; 4]>,
    /// [`Gradients::log_scales`], in f64.
    pub log_scales: Vec<[f64; 3]>,
    /// [`Gradients::opacity_logits`], in f64.
    pub opacity_logits: Vec<f64>,
    /// [`Gradients::sh`], in f64.
    pub sh: Vec<[f64; 3]>,
    /// [`Gradients::features`], in f64.
    pub features: Vec<f64>,
    /// [`Gradients::pose`], in f64.
    pub pose: [f64; 6],
}

fn widen<const N: usize>(v: [f32; N]) -> [f64; N] {
    v.map(f64::from)
}

fn narrow<const N: usize>(v: [f64; N]) -> [f32; N] {
    v.map(|x| x as f32)
}

/// Element `i` of a slice, or an all-NaN value where the slice is too short.
fn get_or_nan<const N: usize>(v: &[[f32; N]], i: usize) -> [f64; N] {
    v.get(i).map_or([f64::NAN; N], |x| widen(*x))
}

impl From<&Gaussians> for Gaussians64 {
    fn from(g: &Gaussians) -> Self {
        let n = g.len();
        let k = g.sh_coeffs();
        let ch = g.channels as usize;
        Gaussians64 {
            means: g.means.iter().map(|m| widen(*m)).collect(),
            quats: (0..n).map(|i| get_or_nan(&g.quats, i)).collect(),
            log_scales: (0..n).map(|i| get_or_nan(&g.log_scales, i)).collect(),
            opacity_logits: (0..n)
                .map(|i| g.opacity_logits.get(i).map_or(f64::NAN, |&x| f64::from(x)))
                .collect(),
            sh_degree: g.sh_degree,
            sh: (0..n * k).map(|j| get_or_nan(&g.sh, j)).collect(),
            channels: ch,
            features: (0..n * ch)
                .map(|j| g.features.get(j).map_or(f64::NAN, |&x| f64::from(x)))
                .collect(),
        }
    }
}

impl Gaussians64 {
    /// Number of Gaussians.
    pub fn len(&self) -> usize {
        self.means.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.means.is_empty()
    }

    /// SH coefficients per colour channel.
    pub fn sh_coeffs(&self) -> usize {
        crate::scene::sh_coeffs(self.sh_degree)
    }

    /// Rounds to the f32 layout (what the GPU would be given).
    pub fn to_f32(&self) -> Gaussians {
        Gaussians {
            means: self.means.iter().map(|m| narrow(*m)).collect(),
            quats: self.quats.iter().map(|m| narrow(*m)).collect(),
            log_scales: self.log_scales.iter().map(|m| narrow(*m)).collect(),
            opacity_logits: self.opacity_logits.iter().map(|&x| x as f32).collect(),
            sh_degree: self.sh_degree,
            sh: self.sh.iter().map(|m| narrow(*m)).collect(),
            channels: self.channels as u32,
            features: self.features.iter().map(|&x| x as f32).collect(),
        }
    }
}

impl From<&Camera> for Camera64 {
    fn from(c: &Camera) -> Self {
        Camera64 {
            rotation: c.rotation.map(widen),
            translation: widen(c.translation),
            fx: c.fx.into(),
            fy: c.fy.into(),
            cx: c.cx.into(),
            cy: c.cy.into(),
            width: c.width,
            height: c.height,
            near: c.near.into(),
            far: c.far.into(),
        }
    }
}

impl Camera64 {
    /// Camera centre in world coordinates, `-Rᵀ t`.
    pub fn center(&self) -> [f64; 3] {
        let r = &self.rotation;
        let t = &self.translation;
        std::array::from_fn(|j| -(r[0][j] * t[0] + r[1][j] * t[1] + r[2][j] * t[2]))
    }

    /// The pose `T_cw ← δ(τ)·T_cw` with `δ(τ) = (Rodrigues(θ), ρ)`, `τ = (ρ, θ)`.
    ///
    /// `δ` agrees with `exp(τ)` to first order, so derivatives at `τ = 0` (what the
    /// finite-difference tests take) are those of the left perturbation `exp(τ)·T_cw`.
    pub fn perturbed(&self, tau: [f64; 6]) -> Camera64 {
        let d = rodrigues([tau[3], tau[4], tau[5]]);
        let rotation = mat_mul(&d, &self.rotation);
        let dt = mat_vec(&d, &self.translation);
        let translation = [dt[0] + tau[0], dt[1] + tau[1], dt[2] + tau[2]];
        Camera64 {
            rotation,
            translation,
            ..*self
        }
    }
}

impl Render64 {
    /// Rounds to the f32 type the GPU returns, to compare with it.
    pub fn to_f32(&self) -> RenderOutput {
        RenderOutput {
            width: self.width,
            height: self.height,
            rgb: self.rgb.iter().map(|c| narrow(*c)).collect(),
            depth: self.depth.iter().map(|&x| x as f32).collect(),
            alpha: self.alpha.iter().map(|&x| x as f32).collect(),
            features: self.features.iter().map(|&x| x as f32).collect(),
            final_t: self.final_t.iter().map(|&x| x as f32).collect(),
            n_contrib: self.n_contrib.clone(),
            touched: self.touched.clone(),
        }
    }
}

impl From<&OutputGrads> for OutputGrads64 {
    fn from(g: &OutputGrads) -> Self {
        OutputGrads64 {
            rgb: g.rgb.iter().map(|c| widen(*c)).collect(),
            depth: g.depth.iter().map(|&x| x.into()).collect(),
            alpha: g.alpha.iter().map(|&x| x.into()).collect(),
            features: g.features.iter().map(|&x| x.into()).collect(),
        }
    }
}

impl Gradients64 {
    /// All-zero gradients shaped like `g`.
    pub fn zeros_like(g: &Gaussians64) -> Self {
        Gradients64 {
            means: vec![[0.0; 3]; g.len()],
            quats: vec![[0.0; 4]; g.len()],
            log_scales: vec![[0.0; 3]; g.len()],
            opacity_logits: vec![0.0; g.len()],
            sh: vec![[0.0; 3]; g.sh.len()],
            features: vec![0.0; g.features.len()],
            pose: [0.0; 6],
        }
    }

    /// Rounds to the f32 type the GPU returns, to compare with it.
    pub fn to_f32(&self) -> Gradients {
        Gradients {
            means: self.means.iter().map(|m| narrow(*m)).collect(),
            quats: self.quats.iter().map(|m| narrow(*m)).collect(),
            log_scales: self.log_scales.iter().map(|m| narrow(*m)).collect(),
            opacity_logits: self.opacity_logits.iter().map(|&x| x as f32).collect(),
            sh: self.sh.iter().map(|m| narrow(*m)).collect(),
            features: self.features.iter().map(|&x| x as f32).collect(),
            pose: narrow(self.pose),
        }
    }
}

pub(crate) type Mat3 = [[f64; 3]; 3];

pub(crate) fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    std::array::from_fn(|r| std::array::from_fn(|c| (0..3).map(|k| a[r][k] * b[k][c]).sum()))
}

pub(crate) fn transpose(a: &Mat3) -> Mat3 {
    std::array::from_fn(|r| std::array::from_fn(|c| a[c][r]))
}

pub(crate) fn mat_vec(a: &Mat3, v: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|r| a[r][0] * v[0] + a[r][1] * v[1] + a[r][2] * v[2])
}

pub(crate) fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub(crate) fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Rotation matrix of the axis-angle vector `w`.
pub(crate) fn rodrigues(w: [f64; 3]) -> Mat3 {
    let th = dot(&w, &w).sqrt();
    let k = [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]];
    let k2 = mat_mul(&k, &k);
    // sin(θ)/θ and (1 − cos θ)/θ², with their series where θ is tiny (FD steps are ~1e-6).
    let (a, b) = if th < 1e-4 {
        (1.0 - th * th / 6.0, 0.5 - th * th / 24.0)
    } else {
        (th.sin() / th, (1.0 - th.cos()) / (th * th))
    };
    std::array::from_fn(|r| {
        std::array::from_fn(|c| f64::from(u8::from(r == c)) + a * k[r][c] + b * k2[r][c])
    })
}
