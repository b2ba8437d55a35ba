//! Reference of `pose_update`: `T_cw ← exp((ρ, k·θ))·T_cw` with `τ = (ρ, θ)` and a rotation
//! scale `k` (so one Adam learning rate serves translation and rotation), in f64, and the
//! norm of the applied step that the tracker's convergence test reads.

/// SE(3) exponential of `τ = (ρ, θ)`: rotation (row-major) and translation.
pub fn se3_exp(tau: [f64; 6]) -> ([[f64; 3]; 3], [f64; 3]) {
    let rho = [tau[0], tau[1], tau[2]];
    let w = [tau[3], tau[4], tau[5]];
    let t2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    let t = t2.sqrt();
    let (a, b, c) = if t < 1e-8 {
        (1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        (t.sin() / t, (1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    };
    let k = [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]];
    let mut k2 = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            k2[i][j] = (0..3).map(|m| k[i][m] * k[m][j]).sum();
        }
    }
    let mut r = [[0.0; 3]; 3];
    let mut v = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let id = if i == j { 1.0 } else { 0.0 };
            r[i][j] = id + a * k[i][j] + b * k2[i][j];
            v[i][j] = id + b * k[i][j] + c * k2[i][j];
        }
    }
    let tr = [0, 1, 2].map(|i| (0..3).map(|j| v[i][j] * rho[j]).sum());
    (r, tr)
}

/// `exp(τ)·(rotation, translation)` for a world-to-camera pose ([`pose_update_scaled`] with
/// `k = 1`).
pub fn pose_update(
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
    tau: [f64; 6],
) -> ([[f64; 3]; 3], [f64; 3]) {
    let (r, t, _) = pose_update_scaled(rotation, translation, tau, 1.0);
    (r, t)
}

/// The rotation scale the kernel uses for the value stored in `τ[6]`: 0 or negative (and
/// NaN) read as 1, so callers that leave it zero get the plain step.
pub fn rotation_scale(k: f64) -> f64 {
    if k > 0.0 { k } else { 1.0 }
}

/// `exp((ρ, k·θ))·(rotation, translation)` and `‖(ρ, k·θ)‖`, the applied step's norm. `k` is
/// read through [`rotation_scale`].
pub fn pose_update_scaled(
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
    tau: [f64; 6],
    k: f64,
) -> ([[f64; 3]; 3], [f64; 3], f64) {
    let k = rotation_scale(k);
    let step: [f64; 6] = std::array::from_fn(|i| if i < 3 { tau[i] } else { k * tau[i] });
    let norm = step.iter().map(|x| x * x).sum::<f64>().sqrt();
    let (rs, ts) = se3_exp(step);
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|m| rs[i][m] * rotation[m][j]).sum();
        }
    }
    let t = [0, 1, 2].map(|i| (0..3).map(|m| rs[i][m] * translation[m]).sum::<f64>() + ts[i]);
    (r, t, norm)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ID: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

    fn angle(r: &[[f64; 3]; 3]) -> f64 {
        ((r[0][0] + r[1][1] + r[2][2] - 1.0) / 2.0)
            .clamp(-1.0, 1.0)
            .acos()
    }

    /// `k` scales the rotation's angle and leaves a pure translation alone; zero, negative and
    /// NaN scales give the unscaled step; the norm is that of the applied 6-vector.
    #[test]
    fn scale_multiplies_the_rotation_angle() {
        let tau = [0.0, 0.0, 0.0, 0.01, -0.02, 0.015];
        let base = angle(&se3_exp(tau).0);
        for k in [1.0, 3.0, 0.5] {
            let (r, t, norm) = pose_update_scaled(ID, [0.0; 3], tau, k);
            assert!((angle(&r) - k * base).abs() < 1e-12, "k {k}");
            assert!(t.iter().all(|x| x.abs() < 1e-15));
            let want = k * (0.01f64.powi(2) + 0.02f64.powi(2) + 0.015f64.powi(2)).sqrt();
            assert!((norm - want).abs() < 1e-15, "k {k}: {norm} vs {want}");
        }
        let pure_t = [0.1, -0.2, 0.05, 0.0, 0.0, 0.0];
        let (_, t, norm) = pose_update_scaled(ID, [0.0; 3], pure_t, 3.0);
        assert_eq!(t, [0.1, -0.2, 0.05]);
        assert!((norm - (0.01f64 + 0.04 + 0.0025).sqrt()).abs() < 1e-15);

        let tau = [0.03, -0.01, 0.02, 0.2, -0.1, 0.3];
        let (r1, t1) = pose_update(ID, [0.3, 0.1, -0.2], tau);
        for k in [0.0, -2.0, f64::NAN, 1.0] {
            let (r, t, _) = pose_update_scaled(ID, [0.3, 0.1, -0.2], tau, k);
            assert_eq!((r, t), (r1, t1), "k {k}");
        }
    }
}
