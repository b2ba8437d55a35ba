//! Reference of `odometry_solve`, in f64: one Levenberg–Marquardt step on the odometry state
//! (accept or reject the evaluated pose, damp, solve, propose `exp(ξ)·T_accepted`).

// `!(x > y)` is true for NaN too, as the WGSL it mirrors: a NaN depth or count must fail the test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::pose_update::se3_exp;
use crate::kernels::layout::{ODOMETRY_COST, ODOMETRY_COUNT, ODOMETRY_G, ODOMETRY_SYSTEM_LEN};

/// Residuals below this many leave the 6-DoF system underdetermined (as WGSL).
pub const MIN_RESIDUALS: f64 = 12.0;
const LAMBDA_MIN: f64 = 1e-7;
const LAMBDA_MAX: f64 = 1e4;

/// A system, as laid out by `odometry_system`.
pub type System = [f64; ODOMETRY_SYSTEM_LEN as usize];

/// The f64 mirror of [`OdometryState`](crate::kernels::layout::OdometryState) (poses row-major).
#[derive(Clone, Debug, PartialEq)]
#[allow(missing_docs)]
pub struct OdometryState64 {
    pub pose: [[f64; 4]; 4],
    pub accepted: [[f64; 4]; 4],
    pub system: System,
    pub accepted_system: System,
    pub lambda: f64,
    pub accepted_cost: f64,
    pub step_norm: f64,
    pub steps: u32,
    pub converged: bool,
    pub rejected: u32,
    pub failed: u32,
}

impl OdometryState64 {
    /// The state a frame starts from: `pose` proposed, nothing evaluated.
    pub fn new(pose: [[f64; 4]; 4]) -> Self {
        OdometryState64 {
            pose,
            accepted: pose,
            system: [0.0; ODOMETRY_SYSTEM_LEN as usize],
            accepted_system: [0.0; ODOMETRY_SYSTEM_LEN as usize],
            lambda: 0.0,
            accepted_cost: 0.0,
            step_norm: 0.0,
            steps: 0,
            converged: false,
            rejected: 0,
            failed: 0,
        }
    }
}

fn matmul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut m = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            m[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// `exp(ξ)` as a row-major 4×4.
pub fn se3_exp_matrix(xi: [f64; 6]) -> [[f64; 4]; 4] {
    let (r, t) = se3_exp(xi);
    let mut m = [[0.0; 4]; 4];
    for i in 0..3 {
        m[i][..3].copy_from_slice(&r[i]);
        m[i][3] = t[i];
    }
    m[3][3] = 1.0;
    m
}

/// `(H + λ·diag H + ε·tr H·I) ξ = −g` by Cholesky; `None` when not positive definite.
pub fn solve_damped(s: &System, lambda: f64) -> Option<[f64; 6]> {
    let mut a = [[0.0; 6]; 6];
    let mut k = 0;
    for i in 0..6 {
        for j in i..6 {
            a[i][j] = s[k];
            a[j][i] = s[k];
            k += 1;
        }
    }
    let trace: f64 = (0..6).map(|i| a[i][i]).sum();
    for i in 0..6 {
        a[i][i] = a[i][i] * (1.0 + lambda) + 1e-9 * trace;
    }
    let mut l = [[0.0; 6]; 6];
    for j in 0..6 {
        let d = a[j][j] - (0..j).map(|m| l[j][m] * l[j][m]).sum::<f64>();
        if !(d > 0.0) {
            return None;
        }
        l[j][j] = d.sqrt();
        for i in j + 1..6 {
            l[i][j] = (a[i][j] - (0..j).map(|m| l[i][m] * l[j][m]).sum::<f64>()) / l[j][j];
        }
    }
    let mut x = [0.0; 6];
    for i in 0..6 {
        x[i] =
            (-s[ODOMETRY_G as usize + i] - (0..i).map(|m| l[i][m] * x[m]).sum::<f64>()) / l[i][i];
    }
    for i in (0..6).rev() {
        x[i] = (x[i] - (i + 1..6).map(|m| l[m][i] * x[m]).sum::<f64>()) / l[i][i];
    }
    Some(x)
}

/// One step: `system` was evaluated at `state.pose`; `step` is its index within the level.
pub fn odometry_solve(
    state: &mut OdometryState64,
    system: &System,
    step: u32,
    convergence: f64,
    lambda_init: f64,
) {
    state.system = *system;
    state.steps += 1;
    let count = system[ODOMETRY_COUNT as usize];
    let mean = if count > 0.0 {
        system[ODOMETRY_COST as usize] / count
    } else {
        f64::MAX
    };
    let (mut lambda, accept) = if step == 0 {
        state.converged = false;
        (lambda_init, true)
    } else if mean <= state.accepted_cost {
        ((state.lambda * 0.25).max(LAMBDA_MIN), true)
    } else {
        state.rejected += 1;
        ((state.lambda * 8.0).min(LAMBDA_MAX), false)
    };
    if accept {
        state.accepted = state.pose;
        state.accepted_system = *system;
        state.accepted_cost = mean;
    }
    state.lambda = lambda;
    if !(state.accepted_system[ODOMETRY_COUNT as usize] >= MIN_RESIDUALS) {
        state.pose = state.accepted;
        state.converged = true;
        state.step_norm = 0.0;
        return;
    }
    let Some(x) = solve_damped(&state.accepted_system, lambda) else {
        state.pose = state.accepted;
        state.failed += 1;
        lambda = (lambda * 8.0).min(LAMBDA_MAX);
        state.lambda = lambda;
        return;
    };
    let n = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
    let norm = n(&x[..3]) + n(&x[3..]);
    state.step_norm = norm;
    state.pose = matmul(&se3_exp_matrix(x), &state.accepted);
    if norm < convergence {
        state.converged = true;
    }
}
