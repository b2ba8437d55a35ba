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
