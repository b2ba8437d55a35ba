// Projection (EWA splatting): one thread per Gaussian. Writes the screen-space splat, its colour
// from spherical harmonics, its depth sort key and the output tiles it covers.
// Reference: crates/xgs-raster/src/reference/project.rs.

@group(0) @binding(0) var<uniform> params: RenderParams;
@group(0) @binding(1) var<storage, read> means: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> quats: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> log_scales: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> opacity_logits: array<f32>;
@group(0) @binding(5) var<storage, read> sh: array<f32>;
@group(0) @binding(6) var<storage, read> features: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> splats: array<Splat>;
@group(0) @binding(8) var<storage, read_write> rgb_from_gaussian: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read_write> depth_key_from_gaussian: array<u32>;
@group(0) @binding(10) var<storage, read_write> gaussian_from_key: array<u32>;
@group(0) @binding(11) var<storage, read> camera: CameraPose;

const SH_C0: f32 = 0.28209479177387814;
const SH_C1: f32 = 0.4886025119029199;

fn finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

fn finite4(v: vec4<f32>) -> bool {
    return finite(v.x) && finite(v.y) && finite(v.z) && finite(v.w);
}

fn sh_coeff(i: u32, k: u32) -> vec3<f32> {
    let b = (i * (params.sh_degree + 1u) * (params.sh_degree + 1u) + k) * 3u;
    return vec3<f32>(sh[b], sh[b + 1u], sh[b + 2u]);
}

// 3DGS's computeColorFromSH, before the +0.5 and the clamp.
fn eval_sh(i: u32, dir: vec3<f32>) -> vec3<f32> {
    var c = SH_C0 * sh_coeff(i, 0u);
    let deg = params.sh_degree;
    if (deg >= 1u) {
        let x = dir.x;
        let y = dir.y;
        let z = dir.z;
        c += SH_C1 * (-y * sh_coeff(i, 1u) + z * sh_coeff(i, 2u) - x * sh_coeff(i, 3u));
        if (deg >= 2u) {
            let xx = x * x;
            let yy = y * y;
            let zz = z * z;
            c += 1.0925484305920792 * x * y * sh_coeff(i, 4u)
                - 1.0925484305920792 * y * z * sh_coeff(i, 5u)
                + 0.31539156525252005 * (2.0 * zz - xx - yy) * sh_coeff(i, 6u)
                - 1.0925484305920792 * x * z * sh_coeff(i, 7u)
                + 0.5462742152960396 * (xx - yy) * sh_coeff(i, 8u);
            if (deg >= 3u) {
                c += -0.5900435899266435 * y * (3.0 * xx - yy) * sh_coeff(i, 9u)
                    + 2.890611442640554 * x * y * z * sh_coeff(i, 10u)
                    - 0.4570457994644658 * y * (4.0 * zz - xx - yy) * sh_coeff(i, 11u)
                    + 0.3731763325901154 * z * (2.0 * zz - 3.0 * xx - 3.0 * yy) * sh_coeff(i, 12u)
                    - 0.4570457994644658 * x * (4.0 * zz - xx - yy) * sh_coeff(i, 13u)
                    + 1.445305721320277 * z * (xx - yy) * sh_coeff(i, 14u)
                    - 0.5900435899266435 * x * (xx - 3.0 * yy) * sh_coeff(i, 15u);
            }
        }
    }
    return c;
}

fn cull(i: u32) {
    splats[i].tile_rect = vec4<u32>(1u, 1u, 0u, 0u);
    depth_key_from_gaussian[i] = 0xffffffffu;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (i >= params.num_gaussians) {
        return;
    }
    gaussian_from_key[i] = i;
    let mean = means[i];
    let quat = quats[i];
    let log_scale = log_scales[i];
    let logit = opacity_logits[i];
    // Non-finite input of any kind culls the Gaussian: a NaN must never poison the image.
    var ok = finite4(mean) && finite4(quat) && finite4(log_scale) && finite(logit);
    let k = (params.sh_degree + 1u) * (params.sh_degree + 1u) * 3u;
    for (var j = 0u; j < k; j++) {
        ok = ok && finite(sh[i * k + j]);
    }
    for (var j = 0u; j < params.feature_vec4s; j++) {
        ok = ok && finite4(features[i * params.feature_vec4s + j]);
    }
    let qn = length(quat);
    if (!ok || !(qn > 0.0)) {
        cull(i);
        return;
    }
    let p = vec3<f32>(mean.x, mean.y, mean.z);
    let pc = (camera.view * vec4<f32>(p, 1.0)).xyz;
    if (!(pc.z >= params.near && pc.z <= params.far)) {
        cull(i);
        return;
    }
    let opacity = 1.0 / (1.0 + exp(-logit));
    if (!(opacity >= ALPHA_MIN)) {
        cull(i);
        return;
    }

    // Σ = M Mᵀ with M = R(q)·diag(s); Σ_c = W Σ Wᵀ.
    let q = quat / qn;
    let rq = rotation_from_quat(q);
    let s = exp(log_scale.xyz);
    let m = mat3x3<f32>(rq[0] * s.x, rq[1] * s.y, rq[2] * s.z);
    let sigma = m * transpose(m);
    let view3 = mat3x3<f32>(camera.view[0].xyz, camera.view[1].xyz, camera.view[2].xyz);
    let sigma_c = view3 * sigma * transpose(view3);

    // Projection Jacobian with the view-frustum clamp of 3DGS / gsplat.
    let wf = f32(params.width);
    let hf = f32(params.height);
    let tan_x = 0.5 * wf / params.fx;
    let tan_y = 0.5 * hf / params.fy;
    let lim_xp = (wf - params.cx) / params.fx + 0.3 * tan_x;
    let lim_xn = params.cx / params.fx + 0.3 * tan_x;
    let lim_yp = (hf - params.cy) / params.fy + 0.3 * tan_y;
    let lim_yn = params.cy / params.fy + 0.3 * tan_y;
    let rz = 1.0 / pc.z;
    let tx = pc.z * clamp(pc.x * rz, -lim_xn, lim_xp);
    let ty = pc.z * clamp(pc.y * rz, -lim_yn, lim_yp);
    let j0 = vec3<f32>(params.fx * rz, 0.0, -params.fx * tx * rz * rz);
    let j1 = vec3<f32>(0.0, params.fy * rz, -params.fy * ty * rz * rz);
    let a = dot(j0, sigma_c * j0) + 0.3;
    let b = dot(j0, sigma_c * j1);
    let c = dot(j1, sigma_c * j1) + 0.3;
    let det = a * c - b * b;
    if (!(det > 0.0)) {
        cull(i);
        return;
    }
    let conic = vec3<f32>(c / det, -b / det, a / det);
    let xy = vec2<f32>(params.fx * pc.x * rz + params.cx, params.fy * pc.y * rz + params.cy);

    // Box of the level set alpha = 1/255, in output pixels of the (strided) grid.
    let extent = sqrt(2.0 * log(255.0 * opacity));
    let r = extent * sqrt(vec2<f32>(a, c));
    let stride = f32(params.stride);
    let off = vec2<f32>(f32(params.offset_x), f32(params.offset_y));
    let lo = max(ceil((xy - r - 0.5 - off) / stride), vec2<f32>(0.0));
    let hi = min(floor((xy + r - 0.5 - off) / stride),
        vec2<f32>(f32(params.out_width) - 1.0, f32(params.out_height) - 1.0));
    if (!(lo.x <= hi.x && lo.y <= hi.y)) {
        cull(i);
        return;
    }
    let tile_lo = vec2<u32>(lo) / params.tile_size;
    let tile_hi = vec2<u32>(hi) / params.tile_size;

    let cam = camera.center.xyz;
    let dir = normalize(p - cam);
    let rgb = max(eval_sh(i, dir) + 0.5, vec3<f32>(0.0));

    splats[i].xy_depth_opacity = vec4<f32>(xy, pc.z, opacity);
    splats[i].conic = vec4<f32>(conic, 0.0);
    splats[i].tile_rect = vec4<u32>(tile_lo, tile_hi);
    rgb_from_gaussian[i] = vec4<f32>(rgb, 0.0);
    depth_key_from_gaussian[i] = bitcast<u32>(pc.z);
}
