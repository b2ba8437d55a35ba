//! Reference of `odometry_system`, in f64: every residual of one odometry linearisation with
//! its Jacobian (for finite-difference checks) and their normal-equation system.
//!
//! Poses are row-major 4×4 `T_cr` (reference camera → current camera); Jacobians are of the
//! left perturbation `T_cr ← exp(ξ)·T_cr`, `ξ = (ρ, θ)`.

// `!(x > y)` is true for NaN too, as the WGSL it mirrors: a NaN depth or count must fail the test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::kernels::layout::{
    ODOMETRY_CANDIDATES, ODOMETRY_COST, ODOMETRY_COUNT, ODOMETRY_EXPOSURE, ODOMETRY_G,
    ODOMETRY_INLIER_SIGMAS, ODOMETRY_INLIERS, ODOMETRY_SYSTEM_LEN,
};

/// Depth jumps above this fraction between neighbours are edges: no normal there (as WGSL).
pub const NORMAL_MAX_JUMP: f64 = 0.05;

/// One pyramid level as the system kernel reads it.
pub struct OdometryLevel<'a> {
    /// Level intrinsics (pixel edges on integers).
    pub fx: f64,
    /// Focal length y.
    pub fy: f64,
    /// Principal point x.
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
    /// Level width.
    pub width: u32,
    /// Level height.
    pub height: u32,
    /// `(intensity, depth)` of the render at the reference pose.
    pub reference: &'a [[f64; 2]],
    /// `(intensity, depth)` of the observed frame.
    pub observed: &'a [[f64; 2]],
    /// Intensity gradients of the observed frame.
    pub gradient: &'a [[f64; 2]],
}

/// The residuals' weights and gates (the f64 mirror of the odometry fields of
/// [`OdometryParams`](crate::kernels::layout::OdometryParams)).
#[derive(Clone, Copy, Debug)]
#[allow(missing_docs)]
pub struct OdometryWeights {
    pub photometric_sigma: f64,
    pub geometric_sigma: f64,
    pub photometric_weight: f64,
    pub geometric_weight: f64,
    pub huber_k: f64,
    pub max_point_distance: f64,
    pub min_depth: f64,
}

/// One residual.
#[derive(Clone, Copy, Debug)]
pub struct Residual {
    /// Reference pixel (level index).
    pub pixel: u32,
    /// Point-to-plane (else photometric).
    pub geometric: bool,
    /// The residual.
    pub r: f64,
    /// `∂r/∂ξ`.
    pub jacobian: [f64; 6],
    /// Weight in the normal equations (term weight × Huber weight / σ²).
    pub weight: f64,
    /// Robust cost (term weight × Huber ρ(r/σ)).
    pub cost: f64,
    /// Photometric only: the rendered and observed intensities (exposure sums).
    pub intensities: [f64; 2],
}

type V3 = [f64; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}

/// `T·(p, w)` for a row-major 4×4.
pub fn transform(t: &[[f64; 4]; 4], p: V3, w: f64) -> V3 {
    [0, 1, 2].map(|i| t[i][0] * p[0] + t[i][1] * p[1] + t[i][2] * p[2] + t[i][3] * w)
}

/// (weight / σ², cost) of the Huber loss on `r/σ`.
pub fn huber(r: f64, sigma: f64, k: f64) -> (f64, f64) {
    let e = r.abs() / sigma;
    if e <= k {
        (1.0 / (sigma * sigma), 0.5 * e * e)
    } else {
        (k / e / (sigma * sigma), k * (e - 0.5 * k))
    }
}

impl OdometryLevel<'_> {
    fn backproject(&self, x: f64, y: f64, z: f64) -> V3 {
        [(x - self.cx) / self.fx * z, (y - self.cy) / self.fy * z, z]
    }

    fn reference_depth(&self, x: u32, y: u32) -> f64 {
        self.reference[(y * self.width + x) as usize][1]
    }
}

/// Every residual at `pose` (`T_cr`), in pixel order, photometric before geometric.
pub fn odometry_residuals(
    l: &OdometryLevel,
    wt: &OdometryWeights,
    pose: &[[f64; 4]; 4],
) -> Vec<Residual> {
    let mut out = Vec::new();
    for p in 0..l.width * l.height {
        let Some(px) = warp(l, wt, pose, p) else {
            continue;
        };
        if wt.photometric_weight > 0.0 {
            out.extend(photometric_residual(l, wt, &px));
        }
        if wt.geometric_weight > 0.0 {
            out.extend(geometric_residual(l, wt, pose, &px));
        }
    }
    out
}

/// A reference pixel with its depth, warped into the current camera.
struct Warped {
    p: u32,
    x: u32,
    y: u32,
    /// Reference intensity and depth.
    ir: f64,
    zr: f64,
    /// The point in the reference and the current camera.
    pr: V3,
    pc: V3,
    inv_z: f64,
    /// Its projection in the current image.
    uc: [f64; 2],
}

/// Pixel `p` warped by `pose`, or `None` where the reference or the warped depth is too near.
fn warp(l: &OdometryLevel, wt: &OdometryWeights, pose: &[[f64; 4]; 4], p: u32) -> Option<Warped> {
    let w = l.width;
    let (x, y) = (p % w, p / w);
    let [ir, zr] = l.reference[p as usize];
    if !(zr > wt.min_depth) {
        return None;
    }
    let pr = l.backproject(f64::from(x) + 0.5, f64::from(y) + 0.5, zr);
    let pc = transform(pose, pr, 1.0);
    if !(pc[2] > wt.min_depth) {
        return None;
    }
    let inv_z = 1.0 / pc[2];
    let uc = [l.fx * pc[0] * inv_z + l.cx, l.fy * pc[1] * inv_z + l.cy];
    Some(Warped {
        p,
        x,
        y,
        ir,
        zr,
        pr,
        pc,
        inv_z,
        uc,
    })
}

/// The photometric residual of a warped pixel, bilinear between the observed pixel centres;
/// `None` outside the image and where the footprint touches an unobserved pixel.
fn photometric_residual(l: &OdometryLevel, wt: &OdometryWeights, px: &Warped) -> Option<Residual> {
    let (w, h) = (l.width, l.height);
    let (uc, pc, inv_z) = (px.uc, px.pc, px.inv_z);
    let s = [uc[0] - 0.5, uc[1] - 0.5];
    let i0 = [s[0].floor(), s[1].floor()];
    if !(i0[0] >= 0.0 && i0[1] >= 0.0 && i0[0] + 1.0 < f64::from(w) && i0[1] + 1.0 < f64::from(h)) {
        return None;
    }
    let f = [s[0] - i0[0], s[1] - i0[1]];
    let q = (i0[1] as u32 * w + i0[0] as u32) as usize;
    let wu = w as usize;
    let k = [
        (1.0 - f[0]) * (1.0 - f[1]),
        f[0] * (1.0 - f[1]),
        (1.0 - f[0]) * f[1],
        f[0] * f[1],
    ];
    let idx = [q, q + 1, q + wu, q + wu + 1];
    if idx.iter().any(|&i| l.observed[i][0] < 0.0) {
        return None;
    }
    let i_obs: f64 = (0..4).map(|m| k[m] * l.observed[idx[m]][0]).sum();
    let g = [0, 1].map(|c| (0..4).map(|m| k[m] * l.gradient[idx[m]][c]).sum::<f64>());
    let r = i_obs - px.ir;
    let gi = [
        g[0] * l.fx * inv_z,
        g[1] * l.fy * inv_z,
        -(g[0] * l.fx * pc[0] + g[1] * l.fy * pc[1]) * inv_z * inv_z,
    ];
    let jr = cross(pc, gi);
    let (hw, c) = huber(r, wt.photometric_sigma, wt.huber_k);
    Some(Residual {
        pixel: px.p,
        geometric: false,
        r,
        jacobian: [gi[0], gi[1], gi[2], jr[0], jr[1], jr[2]],
        weight: wt.photometric_weight * hw,
        cost: wt.photometric_weight * c,
        intensities: [px.ir, i_obs],
    })
}

/// The point-to-plane residual of a warped pixel against the observed depth, along the
/// reference normal; `None` at the border, at depth edges, outside the image or where the
/// observed point is missing or too far.
fn geometric_residual(
    l: &OdometryLevel,
    wt: &OdometryWeights,
    pose: &[[f64; 4]; 4],
    px: &Warped,
) -> Option<Residual> {
    let (w, h) = (l.width, l.height);
    let (x, y, zr, uc) = (px.x, px.y, px.zr, px.uc);
    if !(x > 0 && y > 0 && x + 1 < w && y + 1 < h) {
        return None;
    }
    let zl = l.reference_depth(x - 1, y);
    let zx = l.reference_depth(x + 1, y);
    let zu = l.reference_depth(x, y - 1);
    let zd = l.reference_depth(x, y + 1);
    let jump = NORMAL_MAX_JUMP * zr;
    let smooth = [zl, zx, zu, zd]
        .iter()
        .all(|&z| z > 0.0 && (z - zr).abs() < jump);
    let ix = [uc[0].floor(), uc[1].floor()];
    if !(smooth && ix[0] >= 0.0 && ix[1] >= 0.0 && ix[0] < f64::from(w) && ix[1] < f64::from(h)) {
        return None;
    }
    let (xf, yf) = (f64::from(x) + 0.5, f64::from(y) + 0.5);
    let dx = sub(
        l.backproject(xf + 1.0, yf, zx),
        l.backproject(xf - 1.0, yf, zl),
    );
    let dy = sub(
        l.backproject(xf, yf + 1.0, zd),
        l.backproject(xf, yf - 1.0, zu),
    );
    let c = cross(dx, dy);
    let mut n = c.map(|v| v / norm(c));
    if dot(n, px.pr) > 0.0 {
        n = n.map(|v| -v);
    }
    let nc = transform(pose, n, 0.0);
    let zo = l.observed[(ix[1] as u32 * w + ix[0] as u32) as usize][1];
    if !(zo > wt.min_depth) {
        return None;
    }
    let vc = l.backproject(ix[0] + 0.5, ix[1] + 0.5, zo);
    let d = sub(vc, px.pc);
    if !(norm(d) < wt.max_point_distance) {
        return None;
    }
    let r = dot(nc, d);
    let jr = cross(nc, vc);
    let (hw, c) = huber(r, wt.geometric_sigma, wt.huber_k);
    Some(Residual {
        pixel: px.p,
        geometric: true,
        r,
        jacobian: [-nc[0], -nc[1], -nc[2], jr[0], jr[1], jr[2]],
        weight: wt.geometric_weight * hw,
        cost: wt.geometric_weight * c,
        intensities: [0.0; 2],
    })
}

/// `(inliers, candidates)` at `pose`: the reference pixels that land in front of the current
/// camera, and those whose main-term residual (point-to-plane when its weight is > 0, else
/// photometric) is within [`ODOMETRY_INLIER_SIGMAS`] σ.
pub fn odometry_inliers(
    l: &OdometryLevel,
    wt: &OdometryWeights,
    pose: &[[f64; 4]; 4],
) -> (f64, f64) {
    let (mut inliers, mut candidates) = (0.0, 0.0);
    for p in 0..l.width * l.height {
        let Some(px) = warp(l, wt, pose, p) else {
            continue;
        };
        candidates += 1.0;
        let main = if wt.geometric_weight > 0.0 {
            geometric_residual(l, wt, pose, &px).map(|r| (r, wt.geometric_sigma))
        } else if wt.photometric_weight > 0.0 {
            photometric_residual(l, wt, &px).map(|r| (r, wt.photometric_sigma))
        } else {
            None
        };
        if main.is_some_and(|(r, sigma)| r.r.abs() < ODOMETRY_INLIER_SIGMAS * sigma) {
            inliers += 1.0;
        }
    }
    (inliers, candidates)
}

/// The normal-equation system of [`odometry_residuals`], laid out as the kernel's
/// (`ODOMETRY_*` indices of [`crate::kernels::layout`]), with [`odometry_inliers`]' counts.
pub fn odometry_system(
    l: &OdometryLevel,
    wt: &OdometryWeights,
    pose: &[[f64; 4]; 4],
) -> [f64; ODOMETRY_SYSTEM_LEN as usize] {
    let mut s = [0.0; ODOMETRY_SYSTEM_LEN as usize];
    let (inliers, candidates) = odometry_inliers(l, wt, pose);
    s[ODOMETRY_INLIERS as usize] = inliers;
    s[ODOMETRY_CANDIDATES as usize] = candidates;
    for res in odometry_residuals(l, wt, pose) {
        let j = res.jacobian;
        let mut k = 0;
        for a in 0..6 {
            for b in a..6 {
                s[k] += res.weight * j[a] * j[b];
                k += 1;
            }
            s[ODOMETRY_G as usize + a] += res.weight * j[a] * res.r;
        }
        s[ODOMETRY_COST as usize] += res.cost;
        s[ODOMETRY_COUNT as usize] += 1.0;
        if !res.geometric {
            let [ir, io] = res.intensities;
            let e = ODOMETRY_EXPOSURE as usize;
            s[e] += ir;
            s[e + 1] += io;
            s[e + 2] += ir * ir;
            s[e + 3] += ir * io;
            s[e + 4] += 1.0;
        }
    }
    s
}
