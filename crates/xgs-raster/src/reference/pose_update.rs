//! Reference of `pose_update`: `T_cw ← exp(τ)·T_cw` with `τ = (ρ, θ)`, in f64.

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

/// `exp(τ)·(rotation, translation)` for a world-to-camera pose.
pub fn pose_update(
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
    tau: [f64; 6],
) -> ([[f64; 3]; 3], [f64; 3]) {
    let (rs, ts) = se3_exp(tau);
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|m| rs[i][m] * rotation[m][j]).sum();
        }
    }
    let t = [0, 1, 2].map(|i| (0..3).map(|m| rs[i][m] * translation[m]).sum::<f64>() + ts[i]);
    (r, t)
}
