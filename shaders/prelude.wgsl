// Helpers every kernel is compiled with (after the generated struct and constant preamble), so
// that code two kernels must agree on exists once. Names here are reserved in every shader.

// Rotation matrix (as columns) of the unit quaternion `q`, stored (w, x, y, z). The forward
// projection and its backward must build the same matrix or the gradients are of another
// function.
fn rotation_from_quat(q: vec4<f32>) -> mat3x3<f32> {
    let w = q.x;
    let x = q.y;
    let y = q.z;
    let z = q.w;
    return mat3x3<f32>(
        vec3<f32>(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)),
        vec3<f32>(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)),
        vec3<f32>(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)),
    );
}

var<workgroup> tree_sum_scratch: array<f32, WORKGROUP_SIZE>;

// Σ `value` over a workgroup of WORKGROUP_SIZE invocations, `lid` the local index, by a tree in
// a fixed order: no float atomics, so losses are bit-identical run to run. Every invocation
// gets the sum; call it from uniform control flow (it holds barriers), once per entry point (a
// second call would overwrite the scratch others may still be reading).
fn workgroup_tree_sum(lid: u32, value: f32) -> f32 {
    tree_sum_scratch[lid] = value;
    workgroupBarrier();
    for (var s = WORKGROUP_SIZE / 2u; s > 0u; s >>= 1u) {
        if (lid < s) {
            tree_sum_scratch[lid] += tree_sum_scratch[lid + s];
        }
        workgroupBarrier();
    }
    return tree_sum_scratch[0];
}

// Exponent of a splat's screen-space Gaussian at offset `d` from its mean, `conic` the inverse
// 2D covariance (A, B, C): −½(A·dx² + C·dy²) − B·dx·dy. Every rasterizer kernel and backward
// evaluates it in this one operation order, so they agree bit for bit on which splats blend.
fn splat_power(conic: vec3<f32>, d: vec2<f32>) -> f32 {
    return -0.5 * (conic.x * d.x * d.x + conic.z * d.y * d.y) - conic.y * d.x * d.y;
}

// The blend alpha min(ALPHA_MAX, raw_alpha) of a splat whose Gaussian has exponent `power`
// and whose opacity·exp(power) is `raw_alpha`, or 0 where the rasterizer skips it (power > 0:
// a degenerate conic; or alpha < ALPHA_MIN, 3DGS's 1/255 cut). A backward that needs exp(power)
// itself computes it once and calls this, instead of `splat_alpha`.
fn blend_alpha(power: f32, raw_alpha: f32) -> f32 {
    let alpha = min(ALPHA_MAX, raw_alpha);
    return select(alpha, 0.0, power > 0.0 || alpha < ALPHA_MIN);
}

// `blend_alpha` of the splat with mean `xy`, inverse covariance `conic` and `opacity` at pixel
// centre `px` (0: skipped); a splat above its peak (power > 0) costs no exp.
fn splat_alpha(conic: vec3<f32>, xy: vec2<f32>, opacity: f32, px: vec2<f32>) -> f32 {
    let power = splat_power(conic, px - xy);
    if (power > 0.0) {
        return 0.0;
    }
    return blend_alpha(power, opacity * exp(power));
}

// The two vec4s a tile's batch stages per Gaussian `g` in workgroup memory (rasterize and its
// backward): (x, y, opacity, depth) and (conic A, B, C, g's bits).
fn staged_xy_opacity_depth(s: Splat) -> vec4<f32> {
    return vec4<f32>(s.xy_depth_opacity.xy, s.xy_depth_opacity.w, s.xy_depth_opacity.z);
}

fn staged_conic_gaussian(s: Splat, g: u32) -> vec4<f32> {
    return vec4<f32>(s.conic.xyz, bitcast<f32>(g));
}
