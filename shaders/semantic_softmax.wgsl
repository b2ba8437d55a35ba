// Per-Gaussian mixture weights over the codebook, w_i = softmax(z_i) (L logits, stored like
// GpuGaussians::features: ⌈L/4⌉ vec4s per Gaussian, padding lanes 0), and its backward
// dL/dz = w ⊙ (dL/dw − ⟨dL/dw, w⟩). One thread per Gaussian; the softmax subtracts the max.
// Run once per semantic iteration, before the frozen-view rasterizer reads the weights.
// Reference: crates/xgs-raster/src/reference/semantic_softmax.rs.

@group(0) @binding(0) var<uniform> params: SemanticParams;
@group(0) @binding(1) var<storage, read> logits: array<f32>;
@group(0) @binding(2) var<storage, read_write> weights: array<f32>;
@group(0) @binding(3) var<storage, read> v_weights: array<f32>;
@group(0) @binding(4) var<storage, read_write> v_logits: array<f32>;

fn gaussian_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn forward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gaussian_index(gid, nwg);
    if (i >= params.num_gaussians) {
        return;
    }
    let base = i * params.weight_vec4s * 4u;
    let l_count = params.codewords;
    var m = logits[base];
    for (var l = 1u; l < l_count; l++) {
        m = max(m, logits[base + l]);
    }
    var s = 0.0;
    for (var l = 0u; l < l_count; l++) {
        let e = exp(logits[base + l] - m);
        weights[base + l] = e;
        s += e;
    }
    let inv = 1.0 / s;
    for (var l = 0u; l < l_count; l++) {
        weights[base + l] *= inv;
    }
    for (var l = l_count; l < params.weight_vec4s * 4u; l++) {
        weights[base + l] = 0.0;
    }
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn backward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gaussian_index(gid, nwg);
    if (i >= params.num_gaussians) {
        return;
    }
    let base = i * params.weight_vec4s * 4u;
    var dot_wv = 0.0;
    for (var l = 0u; l < params.codewords; l++) {
        dot_wv += weights[base + l] * v_weights[base + l];
    }
    for (var l = 0u; l < params.codewords; l++) {
        v_logits[base + l] = weights[base + l] * (v_weights[base + l] - dot_wv);
    }
    for (var l = params.codewords; l < params.weight_vec4s * 4u; l++) {
        v_logits[base + l] = 0.0;
    }
}
