// One Levenberg–Marquardt step of dense odometry, on the GPU so a frame's steps need no
// readback: sum the system partials (fixed order), accept the evaluated pose if its mean robust
// cost did not rise (or at a level's first step), then solve
// (H + λ·diag H) ξ = −g at the accepted pose and propose T_cr ← exp(ξ)·T_accepted.
// A rejected step keeps the accepted pose and retries with λ × 8; an accepted one divides λ by 4.
// A proposed step with ‖ρ‖ + ‖θ‖ below `convergence` ends the level: the pose cannot move
// further (after rejections too, as λ grows near a cost floor).
// Reference: crates/xgs-raster/src/reference/odometry_solve.rs.

@group(0) @binding(0) var<uniform> op: OdometryParams;
@group(0) @binding(1) var<storage, read> system_partial_from_workgroup: array<f32>;
@group(0) @binding(2) var<storage, read_write> state: OdometryState;

{{SYSTEM_SUM}}

// Residuals below this many leave the 6-DoF system underdetermined in practice.
const MIN_RESIDUALS: f32 = 12.0;
const LAMBDA_MIN: f32 = 1e-7;
const LAMBDA_MAX: f32 = 1e4;

fn sys_at(k: u32) -> f32 {
    return state.accepted_system[k / 4u][k % 4u];
}

fn solve_and_step() {
    var sys: array<f32, ODOMETRY_SYSTEM_LEN>;
    for (var k = 0u; k < ODOMETRY_SYSTEM_LEN; k++) {
        sys[k] = system_scratch[k];
    }
    for (var v = 0u; v < ODOMETRY_SYSTEM_LEN / 4u; v++) {
        state.system[v] = vec4<f32>(sys[4u * v], sys[4u * v + 1u], sys[4u * v + 2u], sys[4u * v + 3u]);
    }
    state.counters.x += 1u;
    let count = sys[ODOMETRY_COUNT];
    let mean = select(3.0e38, sys[ODOMETRY_COST] / count, count > 0.0);
    var lambda = state.lm.x;
    var accept = false;
    if (op.step == 0u) {
        state.counters.y = 0u;
        lambda = op.lambda_init;
        accept = true;
    } else {
        accept = mean <= state.lm.y;
        if (accept) {
            lambda = max(lambda * 0.25, LAMBDA_MIN);
        } else {
            lambda = min(lambda * 8.0, LAMBDA_MAX);
            state.counters.z += 1u;
        }
    }
    if (accept) {
        state.accepted = state.pose;
        state.accepted_system = state.system;
        state.lm.y = mean;
    }
    state.lm.x = lambda;
    if (!(sys_at(ODOMETRY_COUNT) >= MIN_RESIDUALS)) {
        // Too little to align against: keep the pose, end the level.
        state.pose = state.accepted;
        state.counters.y = 1u;
        state.lm.z = 0.0;
        return;
    }
    // A = H + λ·diag(H) (full from the upper triangle), b = −g.
    var a: array<f32, 36>;
    var k = 0u;
    for (var i = 0u; i < 6u; i++) {
        for (var j = i; j < 6u; j++) {
            let v = sys_at(k);
            a[i * 6u + j] = v;
            a[j * 6u + i] = v;
            k++;
        }
    }
    var trace = 0.0;
    for (var i = 0u; i < 6u; i++) {
        trace += a[i * 7u];
    }
    for (var i = 0u; i < 6u; i++) {
        // The tiny ridge keeps a direction nothing constrains (a flat wall's slide) at zero.
        a[i * 7u] = a[i * 7u] * (1.0 + lambda) + 1e-9 * trace;
    }
    // Cholesky A = L Lᵀ in place (lower triangle).
    for (var j = 0u; j < 6u; j++) {
        var d = a[j * 7u];
        for (var m = 0u; m < j; m++) {
            d -= a[j * 6u + m] * a[j * 6u + m];
        }
        if (!(d > 0.0)) {
            state.pose = state.accepted;
            state.counters.w += 1u;
            state.lm.x = min(lambda * 8.0, LAMBDA_MAX);
            return;
        }
        let l = sqrt(d);
        a[j * 7u] = l;
        for (var i = j + 1u; i < 6u; i++) {
            var s = a[i * 6u + j];
            for (var m = 0u; m < j; m++) {
                s -= a[i * 6u + m] * a[j * 6u + m];
            }
            a[i * 6u + j] = s / l;
        }
    }
    var x: array<f32, 6>;
    for (var i = 0u; i < 6u; i++) {
        var s = -sys_at(ODOMETRY_G + i);
        for (var m = 0u; m < i; m++) {
            s -= a[i * 6u + m] * x[m];
        }
        x[i] = s / a[i * 7u];
    }
    for (var ii = 0u; ii < 6u; ii++) {
        let i = 5u - ii;
        var s = x[i];
        for (var m = i + 1u; m < 6u; m++) {
            s -= a[m * 6u + i] * x[m];
        }
        x[i] = s / a[i * 7u];
    }
    let rho = vec3<f32>(x[0], x[1], x[2]);
    let theta = vec3<f32>(x[3], x[4], x[5]);
    let norm = length(rho) + length(theta);
    state.lm.z = norm;
    state.pose = orthonormal(se3_exp(rho, theta) * state.accepted);
    if (norm < op.convergence) {
        state.counters.y = 1u;
    }
}

@compute @workgroup_size(ODOMETRY_WORKGROUP_SIZE)
fn main(@builtin(local_invocation_index) lid: u32) {
    let skip = state.counters.y != 0u && op.step != 0u;
    var acc: array<f32, ODOMETRY_SYSTEM_LEN>;
    if (!skip) {
        for (var g = lid; g < op.partials; g += ODOMETRY_WORKGROUP_SIZE) {
            for (var k = 0u; k < ODOMETRY_SYSTEM_LEN; k++) {
                acc[k] += system_partial_from_workgroup[g * ODOMETRY_SYSTEM_LEN + k];
            }
        }
    }
    workgroup_system_sum(lid, &acc);
    // Every invocation read `state` above; only now may one write it.
    storageBarrier();
    if (lid == 0u && !skip) {
        solve_and_step();
    }
}
