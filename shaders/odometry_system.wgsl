// One Gauss–Newton linearisation of dense RGB-D odometry at one pyramid level: every reference
// pixel with a rendered depth is back-projected, moved by T_cr (state.pose) into the current
// camera and projected, and contributes
// - a photometric residual  r = I_obs(π(P_c)) − I_ref  (bilinear, with the observed image's
//   gradient for the Jacobian: DVO; none where the footprint touches an unobserved pixel), and
// - a point-to-plane residual  r = n_c · (V_c − P_c)  against the observed depth's point V_c at
//   the pixel P_c lands in (projective association, KinectFusion), n_c the reference normal
//   from the rendered depth's neighbours.
// Jacobians are of the left perturbation T_cr ← exp(ξ)·T_cr, ξ = (ρ, θ): ∂P_c = ρ + θ × P_c.
// Each residual gets a Huber weight on r/σ. Every pixel that lands in front of the camera is a
// candidate; one whose main-term residual is within ODOMETRY_INLIER_SIGMAS σ an inlier. A thread sums its pixels (grid-stride), then the
// workgroup a tree of whole systems in a fixed order, one partial per workgroup, no atomics.
// Reference: crates/xgs-raster/src/reference/odometry_system.rs.

@group(0) @binding(0) var<uniform> op: OdometryParams;
@group(0) @binding(1) var<storage, read> reference_from_pixel: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read> observed_from_pixel: array<vec2<f32>>;
@group(0) @binding(3) var<storage, read> observed_gradient_from_pixel: array<vec2<f32>>;
@group(0) @binding(4) var<storage, read> state: OdometryState;
@group(0) @binding(5) var<storage, read_write> system_partial_from_workgroup: array<f32>;

{{SYSTEM_SUM}}

// Depth jumps above this fraction between neighbours are edges: no normal there.
const NORMAL_MAX_JUMP: f32 = 0.05;

fn backproject(x: f32, y: f32, z: f32) -> vec3<f32> {
    return vec3<f32>((x - op.cx) / op.fx * z, (y - op.cy) / op.fy * z, z);
}

fn reference_depth(x: u32, y: u32) -> f32 {
    return reference_from_pixel[op.offset + y * op.width + x].y;
}

// (weight/σ² for the normal equations, robust cost) of residual r.
fn huber(r: f32, sigma: f32) -> vec2<f32> {
    let e = abs(r) / sigma;
    let k = op.huber_k;
    if (e <= k) {
        return vec2<f32>(1.0 / (sigma * sigma), 0.5 * e * e);
    }
    return vec2<f32>(k / e / (sigma * sigma), k * (e - 0.5 * k));
}

fn add_residual(acc: ptr<function, array<f32, ODOMETRY_SYSTEM_LEN>>, jt: vec3<f32>, jr: vec3<f32>,
                r: f32, w: f32, cost: f32) {
    let j = array<f32, 6>(jt.x, jt.y, jt.z, jr.x, jr.y, jr.z);
    var k = 0u;
    for (var a = 0u; a < 6u; a++) {
        let wa = w * j[a];
        for (var b = a; b < 6u; b++) {
            (*acc)[k] += wa * j[b];
            k++;
        }
        (*acc)[ODOMETRY_G + a] += wa * r;
    }
    (*acc)[ODOMETRY_COST] += cost;
    (*acc)[ODOMETRY_COUNT] += 1.0;
}

fn accumulate_pixel(acc: ptr<function, array<f32, ODOMETRY_SYSTEM_LEN>>, p: u32) {
    let w = op.width;
    let h = op.height;
    let x = p % w;
    let y = p / w;
    let reference = reference_from_pixel[op.offset + p];
    let zr = reference.y;
    if (!(zr > op.min_depth)) {
        return;
    }
    let pr = backproject(f32(x) + 0.5, f32(y) + 0.5, zr);
    let pc = (state.pose * vec4<f32>(pr, 1.0)).xyz;
    if (!(pc.z > op.min_depth)) {
        return;
    }
    let inv_z = 1.0 / pc.z;
    let uc = vec2<f32>(op.fx * pc.x * inv_z + op.cx, op.fy * pc.y * inv_z + op.cy);
    (*acc)[ODOMETRY_CANDIDATES] += 1.0;
    // The inlier count follows the main term: point-to-plane where there is depth.
    let geometric = op.geometric_weight > 0.0;

    if (op.photometric_weight > 0.0) {
        // Bilinear between pixel centres, which sit at i + 0.5.
        let s = uc - vec2<f32>(0.5);
        let i0 = floor(s);
        let inside = i0.x >= 0.0 && i0.y >= 0.0 && i0.x + 1.0 < f32(w) && i0.y + 1.0 < f32(h);
        // Clamped only to keep the reads in range; outside, nothing is added.
        let q = op.offset + u32(clamp(i0.y, 0.0, f32(h - 1u))) * w + u32(clamp(i0.x, 0.0, f32(w - 1u)));
        var taps = vec4<f32>(-1.0);
        if (inside) {
            taps = vec4<f32>(observed_from_pixel[q].x, observed_from_pixel[q + 1u].x,
                             observed_from_pixel[q + w].x, observed_from_pixel[q + w + 1u].x);
        }
        // A footprint that touches an unobserved pixel has nothing to compare with.
        if (inside && all(taps >= vec4<f32>(0.0))) {
            let f = s - i0;
            let k = vec4<f32>((1.0 - f.x) * (1.0 - f.y), f.x * (1.0 - f.y), (1.0 - f.x) * f.y, f.x * f.y);
            let i_obs = dot(k, taps);
            let g = k.x * observed_gradient_from_pixel[q] + k.y * observed_gradient_from_pixel[q + 1u]
                + k.z * observed_gradient_from_pixel[q + w] + k.w * observed_gradient_from_pixel[q + w + 1u];
            let r = i_obs - reference.x;
            // ∂I/∂P_c through the projection.
            let gi = vec3<f32>(g.x * op.fx * inv_z, g.y * op.fy * inv_z,
                               -(g.x * op.fx * pc.x + g.y * op.fy * pc.y) * inv_z * inv_z);
            let hw = huber(r, op.photometric_sigma);
            add_residual(acc, gi, cross(pc, gi), r, op.photometric_weight * hw.x,
                         op.photometric_weight * hw.y);
            if (!geometric && abs(r) < ODOMETRY_INLIER_SIGMAS * op.photometric_sigma) {
                (*acc)[ODOMETRY_INLIERS] += 1.0;
            }
            (*acc)[ODOMETRY_EXPOSURE] += reference.x;
            (*acc)[ODOMETRY_EXPOSURE + 1u] += i_obs;
            (*acc)[ODOMETRY_EXPOSURE + 2u] += reference.x * reference.x;
            (*acc)[ODOMETRY_EXPOSURE + 3u] += reference.x * i_obs;
            (*acc)[ODOMETRY_EXPOSURE + 4u] += 1.0;
        }
    }

    if (op.geometric_weight > 0.0 && x > 0u && y > 0u && x + 1u < w && y + 1u < h) {
        let zl = reference_depth(x - 1u, y);
        let zx = reference_depth(x + 1u, y);
        let zu = reference_depth(x, y - 1u);
        let zd = reference_depth(x, y + 1u);
        let jump = NORMAL_MAX_JUMP * zr;
        let flat_enough = zl > 0.0 && zx > 0.0 && zu > 0.0 && zd > 0.0
            && abs(zl - zr) < jump && abs(zx - zr) < jump && abs(zu - zr) < jump && abs(zd - zr) < jump;
        let ix = floor(uc);
        if (flat_enough && ix.x >= 0.0 && ix.y >= 0.0 && ix.x < f32(w) && ix.y < f32(h)) {
            let xf = f32(x) + 0.5;
            let yf = f32(y) + 0.5;
            let dx = backproject(xf + 1.0, yf, zx) - backproject(xf - 1.0, yf, zl);
            let dy = backproject(xf, yf + 1.0, zd) - backproject(xf, yf - 1.0, zu);
            var n = normalize(cross(dx, dy));
            if (dot(n, pr) > 0.0) {
                n = -n;
            }
            let nc = (state.pose * vec4<f32>(n, 0.0)).xyz;
            let zo = observed_from_pixel[op.offset + u32(ix.y) * w + u32(ix.x)].y;
            if (zo > op.min_depth) {
                let vc = backproject(ix.x + 0.5, ix.y + 0.5, zo);
                let d = vc - pc;
                if (length(d) < op.max_point_distance) {
                    let r = dot(nc, d);
                    let hw = huber(r, op.geometric_sigma);
                    add_residual(acc, -nc, cross(nc, vc), r, op.geometric_weight * hw.x,
                                 op.geometric_weight * hw.y);
                    if (abs(r) < ODOMETRY_INLIER_SIGMAS * op.geometric_sigma) {
                        (*acc)[ODOMETRY_INLIERS] += 1.0;
                    }
                }
            }
        }
    }
}

@compute @workgroup_size(ODOMETRY_WORKGROUP_SIZE)
fn main(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    var acc: array<f32, ODOMETRY_SYSTEM_LEN>;
    // A converged level skips its remaining steps (the step-0 evaluation always runs).
    let skip = state.counters.y != 0u && op.step != 0u;
    if (!skip) {
        let stride = op.groups * ODOMETRY_WORKGROUP_SIZE;
        for (var p = wid.x * ODOMETRY_WORKGROUP_SIZE + lid; p < op.width * op.height; p += stride) {
            accumulate_pixel(&acc, p);
        }
    }
    workgroup_system_sum(lid, &acc);
    if (lid < ODOMETRY_SYSTEM_LEN) {
        system_partial_from_workgroup[wid.x * ODOMETRY_SYSTEM_LEN + lid] = system_scratch[lid];
    }
}
