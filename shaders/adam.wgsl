// Adam (bias-corrected, 3DGS's settings) over one parameter group of `count` flat f32 values,
// one thread each: m ← β1 m + (1−β1) g, v ← β2 v + (1−β2) g²,
// p ← p − lr·(m/bc1)/(sqrt(v/bc2) + ε), with bc1 = 1−β1ᵗ, bc2 = 1−β2ᵗ and 1−β from the host
// (f64, rounded once).
// Optionally zeroes the gradient after reading it (the backward accumulates with atomics).
// A frozen group is not dispatched. Reference: crates/xgs-raster/src/reference/adam.rs.

@group(0) @binding(0) var<uniform> ap: AdamParams;
@group(0) @binding(1) var<storage, read_write> values: array<f32>;
@group(0) @binding(2) var<storage, read_write> grads: array<f32>;
@group(0) @binding(3) var<storage, read_write> m: array<f32>;
@group(0) @binding(4) var<storage, read_write> v: array<f32>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (i >= ap.count) {
        return;
    }
    let g = grads[i];
    let m1 = ap.beta1 * m[i] + ap.one_minus_beta1 * g;
    let v1 = ap.beta2 * v[i] + ap.one_minus_beta2 * g * g;
    let step = ap.lr * (m1 / ap.bias_correction1) / (sqrt(v1 / ap.bias_correction2) + ap.eps);
    values[i] = values[i] - step;
    m[i] = m1;
    v[i] = v1;
    if (ap.zero_grads != 0u) {
        grads[i] = 0.0;
    }
}
