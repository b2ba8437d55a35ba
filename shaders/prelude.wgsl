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

// Index of this workgroup in a grid the host made 2D past the per-dimension limit
// (`kernels::grid`): x + y·num_workgroups.x.
fn workgroup_index(wid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return wid.x + wid.y * nwg.x;
}

// Which lanes of vec4 `v` of a row of `l` values, padded to whole vec4s, hold a value.
fn lane_valid(v: u32, l: u32) -> vec4<bool> {
    let base = v * 4u;
    return vec4<bool>(base < l, base + 1u < l, base + 2u < l, base + 3u < l);
}

// max(m, the valid lanes of vec4 `v` of a padded row of `l` values): padding, NaN included,
// never wins.
fn max_valid_lanes(m: f32, x: vec4<f32>, v: u32, l: u32) -> f32 {
    let y = select(vec4<f32>(-3.4e38), x, lane_valid(v, l));
    return max(m, max(max(y.x, y.y), max(y.z, y.w)));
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

// The two vec4s a tile's batch stages per Gaussian `g` in workgroup memory (rasterize and its
// backward): (x, y, opacity, depth) and (conic A, B, C, g's bits).
fn staged_xy_opacity_depth(s: Splat) -> vec4<f32> {
    return vec4<f32>(s.xy_depth_opacity.xy, s.xy_depth_opacity.w, s.xy_depth_opacity.z);
}

fn staged_conic_gaussian(s: Splat, g: u32) -> vec4<f32> {
    return vec4<f32>(s.conic.xyz, bitcast<f32>(g));
}

// Columns of the skew matrix [v]×, with [v]× w = v × w.
fn skew(v: vec3<f32>) -> mat3x3<f32> {
    return mat3x3<f32>(vec3<f32>(0.0, v.z, -v.y), vec3<f32>(-v.z, 0.0, v.x), vec3<f32>(v.y, -v.x, 0.0));
}

// exp of ξ = (ρ, θ) in SE(3), as a column-major 4×4. The tracker's pose step and the odometry
// solver must move a pose by the same map.
fn se3_exp(rho: vec3<f32>, theta: vec3<f32>) -> mat4x4<f32> {
    let t2 = dot(theta, theta);
    let t1 = sqrt(t2);
    // sinθ/θ, (1 − cosθ)/θ², (θ − sinθ)/θ³ — by series near 0.
    var a = 1.0 - t2 / 6.0;
    var b = 0.5 - t2 / 24.0;
    var c = 1.0 / 6.0 - t2 / 120.0;
    if (t1 > 1e-3) {
        a = sin(t1) / t1;
        b = (1.0 - cos(t1)) / t2;
        c = (t1 - sin(t1)) / (t2 * t1);
    }
    let k = skew(theta);
    let k2 = k * k;
    let id = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    let r = id + a * k + b * k2;
    let t = (id + b * k + c * k2) * rho;
    return mat4x4<f32>(vec4<f32>(r[0], 0.0), vec4<f32>(r[1], 0.0), vec4<f32>(r[2], 0.0), vec4<f32>(t, 1.0));
}

// `m` with its rotation re-orthonormalised (Gram–Schmidt on the first two columns), so f32
// drift cannot build up over pose steps and frames.
fn orthonormal(m: mat4x4<f32>) -> mat4x4<f32> {
    let c0 = normalize(m[0].xyz);
    let c1 = normalize(m[1].xyz - dot(m[1].xyz, c0) * c0);
    let c2 = cross(c0, c1);
    return mat4x4<f32>(vec4<f32>(c0, 0.0), vec4<f32>(c1, 0.0), vec4<f32>(c2, 0.0), m[3]);
}
