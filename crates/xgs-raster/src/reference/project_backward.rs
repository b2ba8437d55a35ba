//! Reference of the projection's backward: dL/d(mean2d, conic, opacity, rgb, depth) of one
//! Gaussian to dL/d(mean, quaternion, log-scale, opacity logit, SH) and to the camera pose.
//!
//! Pose: for the left perturbation `T_cw ← exp(τ)·T_cw`, `τ = (ρ, θ)`, to first order
//! `p_c ← p_c + θ×p_c + ρ`, `Σ_c ← Σ_c + [θ]×Σ_c − Σ_c[θ]×`, and the camera centre moves by
//! `−Rᵀρ` (a rotation about the centre leaves it in place), which changes the SH direction.
//! Where `x/z` was clamped, `tx = z·limit`: no gradient to `x`, and `∂tx/∂z = limit` (the exact
//! derivative of the clamped Jacobian; gsplat instead drops that `z` term).

use super::project::ProjectInter;
use super::project::project_one;
use super::rasterize_backward::{ProjectedGrad, RasterGrads};
use super::sh;
use super::types::{Camera64, Gaussians64, Gradients64, Mat3, cross, mat_mul, mat_vec, transpose};

/// dL/dΣ2 (symmetric, as `(∂/∂a, ∂/∂b, ∂/∂c)` with `b` the single off-diagonal value) from
/// dL/dconic.
fn conic_backward(cov: [f64; 3], det: f64, g: [f64; 3]) -> [f64; 3] {
    let [a, b, c] = cov;
    let [ga, gb, gc] = g;
    let d2 = det * det;
    [
        (-c * c * ga + b * c * gb - b * b * gc) / d2,
        (2.0 * b * c * ga - (det + 2.0 * b * b) * gb + 2.0 * a * b * gc) / d2,
        (-b * b * ga + a * b * gb - a * a * gc) / d2,
    ]
}

/// dL/dq for the unit quaternion `q` given dL/dR_q.
fn quat_mat_backward(q: [f64; 4], g: &Mat3) -> [f64; 4] {
    let [w, x, y, z] = q;
    // ∂R[r][c]/∂(w, x, y, z) of the Hamilton matrix.
    let d: [[[f64; 4]; 3]; 3] = [
        [
            [0.0, 0.0, -4.0 * y, -4.0 * z],
            [-2.0 * z, 2.0 * y, 2.0 * x, -2.0 * w],
            [2.0 * y, 2.0 * z, 2.0 * w, 2.0 * x],
        ],
        [
            [2.0 * z, 2.0 * y, 2.0 * x, 2.0 * w],
            [0.0, -4.0 * x, 0.0, -4.0 * z],
            [-2.0 * x, -2.0 * w, 2.0 * z, 2.0 * y],
        ],
        [
            [-2.0 * y, 2.0 * z, -2.0 * w, 2.0 * x],
            [2.0 * x, 2.0 * w, 2.0 * z, 2.0 * y],
            [0.0, -4.0 * x, -4.0 * y, 0.0],
        ],
    ];
    let mut out = [0.0; 4];
    for r in 0..3 {
        for c in 0..3 {
            for (o, dk) in out.iter_mut().zip(&d[r][c]) {
                *o += g[r][c] * dk;
            }
        }
    }
    out
}

/// Adds Gaussian `i`'s parameter gradients (and its share of the pose gradient) into `out`.
pub fn project_backward_one(
    g: &Gaussians64,
    i: usize,
    cam: &Camera64,
    pi: &ProjectInter,
    pg: &ProjectedGrad,
    out: &mut Gradients64,
) {
    let (g_pc, g_sc) = screen_backward(cam, pi, pg);
    let rot = &cam.rotation;
    let g_sigma = mat_mul(&mat_mul(&transpose(rot), &g_sc), rot);
    let mut g_rho = g_pc;
    let g_theta = rotation_grad(pi, &g_pc, &g_sc);
    let mut g_mean = mat_vec(&transpose(rot), &g_pc);
    covariance_backward(i, pi, &g_sigma, out);

    let o = pi.out.opacity;
    out.opacity_logits[i] += pg.opacity * o * (1.0 - o);

    if let Some(g_view) = colour_backward(g, i, pi, pg, out) {
        // view = mean − centre, centre moves by −Rᵀρ.
        let r_gv = mat_vec(rot, &g_view);
        for k in 0..3 {
            g_mean[k] += g_view[k];
            g_rho[k] += r_gv[k];
        }
    }
    for k in 0..3 {
        out.means[i][k] += g_mean[k];
        out.pose[k] += g_rho[k];
        out.pose[3 + k] += g_theta[k];
    }
}

/// dL/dp_c and dL/dΣc from the gradients of the depth, the 2D mean and the conic, through the
/// (clamped) projection Jacobian.
fn screen_backward(cam: &Camera64, pi: &ProjectInter, pg: &ProjectedGrad) -> ([f64; 3], Mat3) {
    let (fx, fy) = (cam.fx, cam.fy);
    let [x, y, z] = pi.p_c;
    let (z2, z3) = (z * z, z * z * z);
    let mut g_pc = [0.0, 0.0, pg.depth];
    g_pc[0] += pg.mean2d[0] * fx / z;
    g_pc[1] += pg.mean2d[1] * fy / z;
    g_pc[2] -= (pg.mean2d[0] * fx * x + pg.mean2d[1] * fy * y) / z2;

    let [ga, gb, gc] = conic_backward(pi.cov2d, pi.det, pg.conic);
    let g2 = [[ga, 0.5 * gb], [0.5 * gb, gc]];
    let jac = &pi.jac;
    // Σ2 = J Σc Jᵀ: dL/dΣc = Jᵀ G2 J, dL/dJ = 2 G2 J Σc.
    let g_sc: Mat3 = std::array::from_fn(|r| {
        std::array::from_fn(|c| {
            (0..2)
                .map(|u| {
                    (0..2)
                        .map(|v| jac[u][r] * g2[u][v] * jac[v][c])
                        .sum::<f64>()
                })
                .sum()
        })
    });
    let g2j: [[f64; 3]; 2] = std::array::from_fn(|u| {
        std::array::from_fn(|c| (0..2).map(|v| g2[u][v] * jac[v][c]).sum())
    });
    let g_j: [[f64; 3]; 2] = std::array::from_fn(|u| {
        std::array::from_fn(|c| 2.0 * (0..3).map(|k| g2j[u][k] * pi.sigma_c[k][c]).sum::<f64>())
    });
    g_pc[2] -= g_j[0][0] * fx / z2 + g_j[1][1] * fy / z2;
    for (axis, (f, u)) in [(fx, x), (fy, y)].into_iter().enumerate() {
        let gj = g_j[axis][2];
        match pi.clamped[axis] {
            None => {
                g_pc[axis] -= gj * f / z2;
                g_pc[2] += gj * 2.0 * f * u / z3;
            }
            Some(limit) => g_pc[2] += gj * f * limit / z2,
        }
    }
    (g_pc, g_sc)
}

/// dL/dθ of the pose's rotation: through `p_c ← p_c + θ×p_c` and
/// `Σ_c ← Σ_c + [θ]×Σ_c − Σ_c[θ]×`.
fn rotation_grad(pi: &ProjectInter, g_pc: &[f64; 3], g_sc: &Mat3) -> [f64; 3] {
    let s = &pi.sigma_c;
    let k: Mat3 = std::array::from_fn(|r| {
        std::array::from_fn(|c| {
            (0..3)
                .map(|m| s[r][m] * g_sc[m][c] - g_sc[r][m] * s[m][c])
                .sum()
        })
    });
    let g_theta_pc = cross(&pi.p_c, g_pc);
    let mut g_theta = [k[1][2] - k[2][1], k[2][0] - k[0][2], k[0][1] - k[1][0]];
    for (t, v) in g_theta.iter_mut().zip(g_theta_pc) {
        *t += v;
    }
    g_theta
}

/// Adds dL/d(log-scale) and dL/d(quaternion) of Gaussian `i` from dL/dΣ (world frame).
fn covariance_backward(i: usize, pi: &ProjectInter, g_sigma: &Mat3, out: &mut Gradients64) {
    // Σ = M Mᵀ, M = R_q diag(s).
    let g_m: Mat3 = std::array::from_fn(|r| {
        std::array::from_fn(|c| 2.0 * (0..3).map(|k| g_sigma[r][k] * pi.m[k][c]).sum::<f64>())
    });
    let g_ls = &mut out.log_scales[i];
    for c in 0..3 {
        let g_s: f64 = (0..3).map(|r| g_m[r][c] * pi.r_q[r][c]).sum();
        g_ls[c] += g_s * pi.scale[c];
    }
    let g_rq: Mat3 = std::array::from_fn(|r| std::array::from_fn(|c| g_m[r][c] * pi.scale[c]));
    let g_qn = quat_mat_backward(pi.q, &g_rq);
    let along: f64 = (0..4).map(|k| pi.q[k] * g_qn[k]).sum();
    for k in 0..4 {
        out.quats[i][k] += (g_qn[k] - pi.q[k] * along) / pi.q_norm;
    }
}

/// Adds Gaussian `i`'s SH gradients; returns dL/d(view vector) where the view has a
/// direction (`None` at the camera centre).
fn colour_backward(
    g: &Gaussians64,
    i: usize,
    pi: &ProjectInter,
    pg: &ProjectedGrad,
    out: &mut Gradients64,
) -> Option<[f64; 3]> {
    // rgb = max(sum + 0.5, 0): a clamped channel passes nothing.
    let g_sum = [0, 1, 2].map(|c| if pi.rgb_raw[c] >= 0.0 { pg.rgb[c] } else { 0.0 });
    let kc = g.sh_coeffs();
    let coeffs = &g.sh[i * kc..(i + 1) * kc];
    let g_dir = sh::eval_backward(
        g.sh_degree,
        coeffs,
        pi.dir,
        g_sum,
        &mut out.sh[i * kc..(i + 1) * kc],
    );
    (pi.view_len > 0.0).then(|| {
        let along: f64 = (0..3).map(|k| pi.dir[k] * g_dir[k]).sum();
        [0, 1, 2].map(|k| (g_dir[k] - pi.dir[k] * along) / pi.view_len)
    })
}

/// The projection's backward over all Gaussians (reference of the GPU project-backward
/// kernel): parameter and pose gradients from the rasterizer's backward.
pub fn project_backward(g: &Gaussians64, cam: &Camera64, raster: &RasterGrads) -> Gradients64 {
    let mut out = Gradients64::zeros_like(g);
    out.features.clone_from(&raster.features);
    for (i, pg) in raster.proj.iter().enumerate() {
        if let Some(pi) = project_one(g, i, cam) {
            project_backward_one(g, i, cam, &pi, pg, &mut out);
        }
    }
    out
}
