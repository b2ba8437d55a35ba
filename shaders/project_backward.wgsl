// Backward of `project`: one thread per Gaussian turns dL/d(screen-space splat, colour) into
// dL/d(mean, quaternion, log-scale, opacity logit, SH), and adds its share of dL/dτ for the
// left pose perturbation T_cw ← exp(τ)·T_cw, τ = (ρ, θ). The pose gradient is reduced per
// workgroup in a fixed-order tree and then over workgroups by `reduce_pose`, so it is
// deterministic. The clamped projection Jacobian is differentiated exactly (where x/z is
// clamped, tx = z·limit: no gradient to x, ∂tx/∂z = limit). Reference: reference/project_backward.rs.

@group(0) @binding(0) var<uniform> params: RenderParams;
@group(0) @binding(1) var<storage, read> means: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> quats: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> log_scales: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> camera: CameraPose;
@group(0) @binding(5) var<storage, read> sh: array<f32>;
@group(0) @binding(6) var<storage, read> splats: array<Splat>;
@group(0) @binding(7) var<storage, read> v_splat_from_gaussian: array<f32>;
@group(0) @binding(8) var<storage, read> v_rgb_from_gaussian: array<f32>;
@group(0) @binding(9) var<storage, read_write> v_means: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read_write> v_quats: array<vec4<f32>>;
@group(0) @binding(11) var<storage, read_write> v_log_scales: array<vec4<f32>>;
@group(0) @binding(12) var<storage, read_write> v_opacity_logits: array<f32>;
@group(0) @binding(13) var<storage, read_write> v_sh: array<f32>;
@group(0) @binding(14) var<storage, read_write> v_pose_from_workgroup: array<f32>;

const SH_C0: f32 = 0.28209479177387814;
const SH_C1: f32 = 0.4886025119029199;
const C2 = array<f32, 5>(1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792, 0.5462742152960396);
const C3 = array<f32, 7>(-0.5900435899266435, 2.890611442640554, -0.4570457994644658, 0.3731763325901154, -0.4570457994644658, 1.445305721320277, -0.5900435899266435);

var<workgroup> pose_partial: array<array<f32, 6>, WORKGROUP_SIZE>;

fn outer(u: vec3<f32>, v: vec3<f32>) -> mat3x3<f32> {
    return mat3x3<f32>(u * v.x, u * v.y, u * v.z);
}

// Value and gradient (wrt dir) of SH basis function k at dir.
struct Basis {
    y: f32,
    grad: vec3<f32>,
}

fn sh_basis(k: u32, d: vec3<f32>) -> Basis {
    let x = d.x;
    let y = d.y;
    let z = d.z;
    switch k {
        case 0u: { return Basis(SH_C0, vec3<f32>(0.0)); }
        case 1u: { return Basis(-SH_C1 * y, vec3<f32>(0.0, -SH_C1, 0.0)); }
        case 2u: { return Basis(SH_C1 * z, vec3<f32>(0.0, 0.0, SH_C1)); }
        case 3u: { return Basis(-SH_C1 * x, vec3<f32>(-SH_C1, 0.0, 0.0)); }
        case 4u: { return Basis(C2[0] * x * y, C2[0] * vec3<f32>(y, x, 0.0)); }
        case 5u: { return Basis(C2[1] * y * z, C2[1] * vec3<f32>(0.0, z, y)); }
        case 6u: { return Basis(C2[2] * (2.0 * z * z - x * x - y * y), C2[2] * vec3<f32>(-2.0 * x, -2.0 * y, 4.0 * z)); }
        case 7u: { return Basis(C2[3] * x * z, C2[3] * vec3<f32>(z, 0.0, x)); }
        case 8u: { return Basis(C2[4] * (x * x - y * y), C2[4] * vec3<f32>(2.0 * x, -2.0 * y, 0.0)); }
        case 9u: { return Basis(C3[0] * y * (3.0 * x * x - y * y), C3[0] * vec3<f32>(6.0 * x * y, 3.0 * x * x - 3.0 * y * y, 0.0)); }
        case 10u: { return Basis(C3[1] * x * y * z, C3[1] * vec3<f32>(y * z, x * z, x * y)); }
        case 11u: { return Basis(C3[2] * y * (4.0 * z * z - x * x - y * y), C3[2] * vec3<f32>(-2.0 * x * y, 4.0 * z * z - x * x - 3.0 * y * y, 8.0 * y * z)); }
        case 12u: { return Basis(C3[3] * z * (2.0 * z * z - 3.0 * x * x - 3.0 * y * y), C3[3] * vec3<f32>(-6.0 * x * z, -6.0 * y * z, 6.0 * z * z - 3.0 * x * x - 3.0 * y * y)); }
        case 13u: { return Basis(C3[4] * x * (4.0 * z * z - x * x - y * y), C3[4] * vec3<f32>(4.0 * z * z - 3.0 * x * x - y * y, -2.0 * x * y, 8.0 * x * z)); }
        case 14u: { return Basis(C3[5] * z * (x * x - y * y), C3[5] * vec3<f32>(2.0 * x * z, -2.0 * y * z, x * x - y * y)); }
        default: { return Basis(C3[6] * x * (x * x - 3.0 * y * y), C3[6] * vec3<f32>(3.0 * x * x - 3.0 * y * y, -6.0 * x * y, 0.0)); }
    }
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    var v_rho = vec3<f32>(0.0);
    var v_theta = vec3<f32>(0.0);
    let pose_only = params.pose_only != 0u;
    var visible = false;
    if (i < params.num_gaussians) {
        let r = splats[i].tile_rect;
        visible = r.x <= r.z && r.y <= r.w;
        if (!visible && !pose_only) {
            v_means[i] = vec4<f32>(0.0);
            v_quats[i] = vec4<f32>(0.0);
            v_log_scales[i] = vec4<f32>(0.0);
            v_opacity_logits[i] = 0.0;
            let k3 = (params.sh_degree + 1u) * (params.sh_degree + 1u) * 3u;
            for (var j = 0u; j < k3; j++) {
                v_sh[i * k3 + j] = 0.0;
            }
        }
    }
    if (visible) {
        // Recompute the forward intermediates (cheaper than storing them).
        let p = means[i].xyz;
        let view3 = mat3x3<f32>(camera.view[0].xyz, camera.view[1].xyz, camera.view[2].xyz);
        let pc = (camera.view * vec4<f32>(p, 1.0)).xyz;
        let raw = quats[i];
        let qn = length(raw);
        let q = raw / qn;
        let w = q.x;
        let x = q.y;
        let y = q.z;
        let z = q.w;
        let rq = rotation_from_quat(q);
        let s = exp(log_scales[i].xyz);
        let m = mat3x3<f32>(rq[0] * s.x, rq[1] * s.y, rq[2] * s.z);
        let sigma_c = view3 * (m * transpose(m)) * transpose(view3);
        let wf = f32(params.width);
        let hf = f32(params.height);
        let tan_x = 0.5 * wf / params.fx;
        let tan_y = 0.5 * hf / params.fy;
        let rz = 1.0 / pc.z;
        let ux = pc.x * rz;
        let uy = pc.y * rz;
        let cx = clamp(ux, -(params.cx / params.fx + 0.3 * tan_x), (wf - params.cx) / params.fx + 0.3 * tan_x);
        let cy = clamp(uy, -(params.cy / params.fy + 0.3 * tan_y), (hf - params.cy) / params.fy + 0.3 * tan_y);
        let j0 = vec3<f32>(params.fx * rz, 0.0, -params.fx * cx * rz);
        let j1 = vec3<f32>(0.0, params.fy * rz, -params.fy * cy * rz);
        let a = dot(j0, sigma_c * j0) + 0.3;
        let b = dot(j0, sigma_c * j1);
        let c = dot(j1, sigma_c * j1) + 0.3;
        let det = a * c - b * b;

        let vs0 = i * 8u;
        let v_xy = vec2<f32>(v_splat_from_gaussian[vs0], v_splat_from_gaussian[vs0 + 1u]);
        let v_con = vec3<f32>(v_splat_from_gaussian[vs0 + 2u], v_splat_from_gaussian[vs0 + 3u], v_splat_from_gaussian[vs0 + 4u]);
        let v_opacity = v_splat_from_gaussian[vs0 + 5u];
        let v_depth = v_splat_from_gaussian[vs0 + 6u];

        // conic = (c, −b, a) / det.
        let id2 = 1.0 / (det * det);
        let v_a = v_con.x * (-c * c * id2) + v_con.y * (b * c * id2) + v_con.z * (1.0 / det - a * c * id2);
        let v_b = v_con.x * (2.0 * b * c * id2) + v_con.y * (-1.0 / det - 2.0 * b * b * id2) + v_con.z * (2.0 * a * b * id2);
        let v_c = v_con.x * (1.0 / det - a * c * id2) + v_con.y * (a * b * id2) + v_con.z * (-a * a * id2);
        // dL/dΣ_c (as a full matrix; b reads Σ_c[j0][j1] once) and dL/dJ.
        let g = v_a * outer(j0, j0) + v_b * outer(j0, j1) + v_c * outer(j1, j1);
        let v_j0 = 2.0 * v_a * (sigma_c * j0) + v_b * (sigma_c * j1);
        let v_j1 = v_b * (sigma_c * j0) + 2.0 * v_c * (sigma_c * j1);

        var v_pc = vec3<f32>(v_xy.x * params.fx * rz, v_xy.y * params.fy * rz,
            -v_xy.x * params.fx * pc.x * rz * rz - v_xy.y * params.fy * pc.y * rz * rz + v_depth);
        let rz2 = rz * rz;
        v_pc.z += -v_j0.x * params.fx * rz2 - v_j1.y * params.fy * rz2;
        if (cx == ux) {
            // j0.z = −fx·x/z²
            v_pc.x += -v_j0.z * params.fx * rz2;
            v_pc.z += v_j0.z * 2.0 * params.fx * pc.x * rz2 * rz;
        } else {
            // j0.z = −fx·limit/z
            v_pc.z += v_j0.z * params.fx * cx * rz2;
        }
        if (cy == uy) {
            v_pc.y += -v_j1.z * params.fy * rz2;
            v_pc.z += v_j1.z * 2.0 * params.fy * pc.y * rz2 * rz;
        } else {
            v_pc.z += v_j1.z * params.fy * cy * rz2;
        }

        // Colour: SH coefficients and the view direction.
        let view = p - camera.center.xyz;
        let view_len = length(view);
        let dir = view / view_len;
        let k = (params.sh_degree + 1u) * (params.sh_degree + 1u);
        var raw_rgb = vec3<f32>(0.5);
        for (var j = 0u; j < k; j++) {
            let bj = sh_basis(j, dir);
            let o = (i * k + j) * 3u;
            raw_rgb += bj.y * vec3<f32>(sh[o], sh[o + 1u], sh[o + 2u]);
        }
        let v_rgb_in = vec3<f32>(v_rgb_from_gaussian[i * 4u], v_rgb_from_gaussian[i * 4u + 1u], v_rgb_from_gaussian[i * 4u + 2u]);
        let v_rgb = select(vec3<f32>(0.0), v_rgb_in, raw_rgb >= vec3<f32>(0.0));
        var v_dir = vec3<f32>(0.0);
        for (var j = 0u; j < k; j++) {
            let bj = sh_basis(j, dir);
            let o = (i * k + j) * 3u;
            let coeff = vec3<f32>(sh[o], sh[o + 1u], sh[o + 2u]);
            v_dir += dot(v_rgb, coeff) * bj.grad;
            if (!pose_only) {
                v_sh[o] = bj.y * v_rgb.x;
                v_sh[o + 1u] = bj.y * v_rgb.y;
                v_sh[o + 2u] = bj.y * v_rgb.z;
            }
        }
        let v_view = (v_dir - dir * dot(dir, v_dir)) / view_len;

        // Pose: ρ moves p_c (and the camera centre C = −Rᵀt by −Rᵀρ); θ rotates p_c and Σ_c.
        v_rho = v_pc + view3 * v_view;
        let y_m = sigma_c * transpose(g) - transpose(g) * sigma_c;
        v_theta = cross(pc, v_pc) + vec3<f32>(y_m[2][1] - y_m[1][2], y_m[0][2] - y_m[2][0], y_m[1][0] - y_m[0][1]);

        if (!pose_only) {
            v_means[i] = vec4<f32>(transpose(view3) * v_pc + v_view, 0.0);
            let v_sigma = transpose(view3) * g * view3;
            let v_m = (v_sigma + transpose(v_sigma)) * m;
            let v_s = vec3<f32>(dot(rq[0], v_m[0]), dot(rq[1], v_m[1]), dot(rq[2], v_m[2]));
            v_log_scales[i] = vec4<f32>(v_s * s, 0.0);
            let v_r = mat3x3<f32>(v_m[0] * s.x, v_m[1] * s.y, v_m[2] * s.z);
            // v_r[col][row]: dL/dR(row, col).
            let r00 = v_r[0][0]; let r01 = v_r[1][0]; let r02 = v_r[2][0];
            let r10 = v_r[0][1]; let r11 = v_r[1][1]; let r12 = v_r[2][1];
            let r20 = v_r[0][2]; let r21 = v_r[1][2]; let r22 = v_r[2][2];
            let v_q = 2.0 * vec4<f32>(
                z * (r10 - r01) + y * (r02 - r20) + x * (r21 - r12),
                y * (r10 + r01) + z * (r20 + r02) + w * (r21 - r12) - 2.0 * x * (r11 + r22),
                x * (r10 + r01) + w * (r02 - r20) + z * (r21 + r12) - 2.0 * y * (r00 + r22),
                w * (r10 - r01) + x * (r20 + r02) + y * (r21 + r12) - 2.0 * z * (r00 + r11),
            );
            v_quats[i] = (v_q - q * dot(q, v_q)) / qn;
            let o = splats[i].xy_depth_opacity.w;
            v_opacity_logits[i] = v_opacity * o * (1.0 - o);
        }
    }
    pose_partial[lid] = array<f32, 6>(v_rho.x, v_rho.y, v_rho.z, v_theta.x, v_theta.y, v_theta.z);
    workgroupBarrier();
    for (var stride = WORKGROUP_SIZE / 2u; stride > 0u; stride >>= 1u) {
        if (lid < stride) {
            for (var k = 0u; k < 6u; k++) {
                pose_partial[lid][k] += pose_partial[lid + stride][k];
            }
        }
        workgroupBarrier();
    }
    if (lid < 6u) {
        v_pose_from_workgroup[(wid.x + wid.y * nwg.x) * 8u + lid] = pose_partial[0][lid];
    }
}

// `reduce_pose` has bindings of its own, apart from `main`'s.
@group(0) @binding(20) var<uniform> sp: SortParams;
@group(0) @binding(21) var<storage, read> v_pose_partials: array<f32>;
@group(0) @binding(22) var<storage, read_write> v_pose: array<f32>;

var<workgroup> pose_sum: array<array<f32, 6>, WORKGROUP_SIZE>;

// Sums `sp.count` workgroup partials in a fixed order into v_pose[0..6].
@compute @workgroup_size(WORKGROUP_SIZE)
fn reduce_pose(@builtin(local_invocation_index) lid: u32) {
    var acc = array<f32, 6>(0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (var w = lid; w < sp.count; w += WORKGROUP_SIZE) {
        for (var k = 0u; k < 6u; k++) {
            acc[k] += v_pose_partials[w * 8u + k];
        }
    }
    pose_sum[lid] = acc;
    workgroupBarrier();
    for (var stride = WORKGROUP_SIZE / 2u; stride > 0u; stride >>= 1u) {
        if (lid < stride) {
            for (var k = 0u; k < 6u; k++) {
                pose_sum[lid][k] += pose_sum[lid + stride][k];
            }
        }
        workgroupBarrier();
    }
    if (lid < 6u) {
        v_pose[lid] = pose_sum[0][lid];
    }
}
