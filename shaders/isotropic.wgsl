// MonoGS's isotropic scale regulariser for mapping, backward only: ADDS
// dL/dlog_scale of L = weight/(3N) Σ_i Σ_j |s_ij − s̄_i| (s = exp(log_scale), s̄_i the mean of
// the three axes) into v_log_scales, one thread per Gaussian. It runs after the rasterizer's
// backward wrote v_log_scales and before Adam, so it must add, never overwrite; the 4th lane
// is padding and is left as it is.
// Deviations are ((s_j − s_k) + (s_j − s_l))/3, exactly 0 for equal axes whatever the
// division's rounding, so an isotropic Gaussian gets no gradient (sign(0) = 0, the
// subgradient of |x| at 0).
// Reference: crates/xgs-raster/src/reference/isotropic.rs.

@group(0) @binding(0) var<uniform> ip: IsotropicParams;
@group(0) @binding(1) var<storage, read> log_scales: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> v_log_scales: array<vec4<f32>>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (i >= ip.count) {
        return;
    }
    let s = exp(log_scales[i].xyz);
    let d = ((s - s.yzx) + (s - s.zxy)) / 3.0;
    let sg = sign(d);
    let k = ip.weight / (3.0 * f32(ip.count));
    // d(s_j − s̄)/ds_m = δ_jm − 1/3.
    let v_s = k * (sg - vec3<f32>((sg.x + sg.y + sg.z) / 3.0));
    let old = v_log_scales[i];
    v_log_scales[i] = vec4<f32>(old.xyz + v_s * s, old.w);
}
