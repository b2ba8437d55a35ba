//! Reference of the projection kernel: each 3D Gaussian to its screen-space ellipse (mean,
//! conic, opacity, colour, pixel extent) or culled, exactly as specified for the GPU kernel.
//!
//! [`project_one`] keeps every intermediate in [`ProjectInter`] so that the backward
//! (`project_backward`) differentiates the very same computation.

use super::sh;
use super::types::{Camera64, Gaussians64, Mat3, mat_mul, mat_vec, transpose};

/// Low-pass dilation added to the 2D covariance (pixels²).
pub const DILATION: f64 = 0.3;
/// Gaussians (and pixel contributions) below this opacity are dropped; shared with the kernels.
pub use crate::kernels::layout::ALPHA_MIN;

/// One Gaussian's projection, the input of the rasterizer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Projected {
    /// Full-resolution pixel coordinates of the projected (unclamped) mean.
    pub mean2d: [f64; 2],
    /// Camera-frame `z`.
    pub depth: f64,
    /// Inverse 2D covariance `(A, B, C)`: power `= −½(A dx² + C dy²) − B dx dy`.
    pub conic: [f64; 3],
    /// `sigmoid(logit)`.
    pub opacity: f64,
    /// SH colour seen from the camera, clamped at 0.
    pub rgb: [f64; 3],
    /// Half-widths `(rx, ry)` in pixels of the box holding `alpha ≥ 1/255`.
    pub extent: [f64; 2],
    /// False when culled (non-finite, outside near/far, too faint, degenerate).
    pub visible: bool,
}

/// Every intermediate of one visible Gaussian's projection.
#[derive(Clone, Copy, Debug)]
pub struct ProjectInter {
    /// Mean in the camera frame.
    pub p_c: [f64; 3],
    /// Length of the raw quaternion.
    pub q_norm: f64,
    /// Normalised quaternion `w, x, y, z`.
    pub q: [f64; 4],
    /// Rotation of the normalised quaternion.
    pub r_q: Mat3,
    /// `exp(log_scale)`.
    pub scale: [f64; 3],
    /// `M = R(q)·diag(s)`, so `Σ = M Mᵀ`.
    pub m: Mat3,
    /// Covariance in the camera frame, `W Σ Wᵀ`.
    pub sigma_c: Mat3,
    /// Rows of the 2×3 Jacobian.
    pub jac: [[f64; 3]; 2],
    /// `Some(limit)` where `x/z` (resp. `y/z`) was clamped to `limit`.
    pub clamped: [Option<f64>; 2],
    /// `(a, b, c)` of the dilated 2D covariance.
    pub cov2d: [f64; 3],
    /// Determinant of the dilated 2D covariance.
    pub det: f64,
    /// Unnormalised view vector `p_world − centre` and its length.
    pub view: [f64; 3],
    /// Length of `view`.
    pub view_len: f64,
    /// `view / view_len`, the SH direction.
    pub dir: [f64; 3],
    /// SH sum + 0.5 per channel, before the clamp at 0.
    pub rgb_raw: [f64; 3],
    /// The projection itself.
    pub out: Projected,
}

/// Standard Hamilton rotation matrix of a unit quaternion `w, x, y, z`.
pub fn quat_to_mat(q: [f64; 4]) -> Mat3 {
    let [w, x, y, z] = q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

fn all_finite(g: &Gaussians64, i: usize) -> bool {
    let k = g.sh_coeffs();
    let ch = g.channels;
    let fin = |v: &[f64]| v.iter().all(|x| x.is_finite());
    let (Some(m), Some(q), Some(s), Some(o)) = (
        g.means.get(i),
        g.quats.get(i),
        g.log_scales.get(i),
        g.opacity_logits.get(i),
    ) else {
        return false;
    };
    let (Some(shc), Some(f)) = (
        g.sh.get(i * k..(i + 1) * k),
        g.features.get(i * ch..(i + 1) * ch),
    ) else {
        return false;
    };
    fin(m) && fin(q) && fin(s) && o.is_finite() && shc.iter().all(|c| fin(c)) && fin(f)
}

/// `tan_fov`-based limits `(−lim_neg, lim_pos)` of `x/z` (axis 0) or `y/z` (axis 1).
pub fn clamp_limits(cam: &Camera64, axis: usize) -> (f64, f64) {
    let (size, f, c) = if axis == 0 {
        (f64::from(cam.width), cam.fx, cam.cx)
    } else {
        (f64::from(cam.height), cam.fy, cam.cy)
    };
    let tan_fov = 0.5 * size / f;
    (-(c / f + 0.3 * tan_fov), (size - c) / f + 0.3 * tan_fov)
}

/// Projects Gaussian `i`, or `None` where it is culled.
///
/// Besides the specified culls, a Gaussian is culled where its 2D covariance, mean or extent
/// is not finite (e.g. `exp(log_scale)` overflowed), or the SH degree is above 3.
pub fn project_one(g: &Gaussians64, i: usize, cam: &Camera64) -> Option<ProjectInter> {
    if g.sh_degree > 3 || !all_finite(g, i) {
        return None;
    }
    let mean = g.means[i];
    let rp = mat_vec(&cam.rotation, &mean);
    let p_c = [0, 1, 2].map(|k| rp[k] + cam.translation[k]);
    let z = p_c[2];
    if !(cam.near <= z && z <= cam.far) {
        return None;
    }
    let cov3 = camera_covariance(g.quats[i], g.log_scales[i], cam)?;
    let cov2 = screen_covariance(cam, p_c, &cov3.sigma_c)?;
    let [a, b, c] = cov2.abc;
    let det = cov2.det;
    let conic = [c / det, -b / det, a / det];
    let mean2d = [cam.fx * p_c[0] / z + cam.cx, cam.fy * p_c[1] / z + cam.cy];

    let opacity = sigmoid(g.opacity_logits[i]);
    if opacity < ALPHA_MIN {
        return None;
    }
    let k = (2.0 * (255.0 * opacity).ln()).sqrt();
    let extent = [k * a.sqrt(), k * c.sqrt()];
    if !(mean2d
        .iter()
        .chain(&extent)
        .chain(&conic)
        .all(|v| v.is_finite()))
    {
        return None;
    }

    let colour = view_colour(g, i, cam);
    let out = Projected {
        mean2d,
        depth: z,
        conic,
        opacity,
        rgb: colour.rgb_raw.map(|v| v.max(0.0)),
        extent,
        visible: true,
    };
    Some(ProjectInter {
        p_c,
        q_norm: cov3.q_norm,
        q: cov3.q,
        r_q: cov3.r_q,
        scale: cov3.scale,
        m: cov3.m,
        sigma_c: cov3.sigma_c,
        jac: cov2.jac,
        clamped: cov2.clamped,
        cov2d: cov2.abc,
        det,
        view: colour.view,
        view_len: colour.view_len,
        dir: colour.dir,
        rgb_raw: colour.rgb_raw,
        out,
    })
}

/// The 3D covariance's intermediates (see [`ProjectInter`]).
struct CameraCovariance {
    q_norm: f64,
    q: [f64; 4],
    r_q: Mat3,
    scale: [f64; 3],
    m: Mat3,
    sigma_c: Mat3,
}

/// `Σ = M Mᵀ` with `M = R(q)·diag(s)`, in the camera frame `Σ_c = W Σ Wᵀ`; `None` for a zero
/// quaternion.
fn camera_covariance(
    quat: [f64; 4],
    log_scale: [f64; 3],
    cam: &Camera64,
) -> Option<CameraCovariance> {
    let q_norm = quat.iter().map(|v| v * v).sum::<f64>().sqrt();
    if q_norm == 0.0 {
        return None;
    }
    let q = quat.map(|v| v / q_norm);
    let r_q = quat_to_mat(q);
    let scale = log_scale.map(f64::exp);
    let m: Mat3 = std::array::from_fn(|r| std::array::from_fn(|c| r_q[r][c] * scale[c]));
    let sigma = mat_mul(&m, &transpose(&m));
    let sigma_c = mat_mul(&mat_mul(&cam.rotation, &sigma), &transpose(&cam.rotation));
    Some(CameraCovariance {
        q_norm,
        q,
        r_q,
        scale,
        m,
        sigma_c,
    })
}

/// The 2D covariance's intermediates (see [`ProjectInter`]).
struct ScreenCovariance {
    jac: [[f64; 3]; 2],
    clamped: [Option<f64>; 2],
    /// `(a, b, c)`, dilated.
    abc: [f64; 3],
    det: f64,
}

/// `Σ_c` through the projection Jacobian (with the view-frustum clamp of 3DGS / gsplat) at
/// the camera-frame mean `p_c`, dilated; `None` where its determinant is not positive.
fn screen_covariance(cam: &Camera64, p_c: [f64; 3], sigma_c: &Mat3) -> Option<ScreenCovariance> {
    let z = p_c[2];
    let mut clamped = [None, None];
    let mut t = [0.0; 2];
    for axis in 0..2 {
        let (lo, hi) = clamp_limits(cam, axis);
        let u = p_c[axis] / z;
        let uc = u.clamp(lo, hi);
        if uc != u {
            clamped[axis] = Some(uc);
        }
        t[axis] = z * uc;
    }
    let (fx, fy) = (cam.fx, cam.fy);
    let jac = [
        [fx / z, 0.0, -fx * t[0] / (z * z)],
        [0.0, fy / z, -fy * t[1] / (z * z)],
    ];
    let js: [[f64; 3]; 2] = std::array::from_fn(|r| {
        std::array::from_fn(|c| (0..3).map(|k| jac[r][k] * sigma_c[k][c]).sum())
    });
    let cov = |r: usize, c: usize| (0..3).map(|k| js[r][k] * jac[c][k]).sum::<f64>();
    let (a, b, c) = (cov(0, 0) + DILATION, cov(0, 1), cov(1, 1) + DILATION);
    let det = a * c - b * b;
    if !det.is_finite() || det <= 0.0 {
        return None;
    }
    Some(ScreenCovariance {
        jac,
        clamped,
        abc: [a, b, c],
        det,
    })
}

/// The view direction's intermediates and the SH colour + 0.5 (see [`ProjectInter`]).
struct ViewColour {
    view: [f64; 3],
    view_len: f64,
    dir: [f64; 3],
    rgb_raw: [f64; 3],
}

fn view_colour(g: &Gaussians64, i: usize, cam: &Camera64) -> ViewColour {
    let mean = g.means[i];
    let center = cam.center();
    let view = [0, 1, 2].map(|k| mean[k] - center[k]);
    let view_len = view.iter().map(|v| v * v).sum::<f64>().sqrt();
    let dir = if view_len > 0.0 {
        view.map(|v| v / view_len)
    } else {
        [0.0; 3]
    };
    let kc = g.sh_coeffs();
    let sum = sh::eval(g.sh_degree, &g.sh[i * kc..(i + 1) * kc], dir);
    ViewColour {
        view,
        view_len,
        dir,
        rgb_raw: sum.map(|s| s + 0.5),
    }
}

/// Projects every Gaussian; culled ones come back with `visible = false`.
pub fn project(g: &Gaussians64, cam: &Camera64) -> Vec<Projected> {
    (0..g.len())
        .map(|i| project_one(g, i, cam).map_or_else(Projected::default, |p| p.out))
        .collect()
}
