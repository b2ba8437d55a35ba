// Hard nearest-codeword assignment of N observed features, one thread per feature, with the
// paper's confidence p_n = max_k softmax(−‖x_n − e_k‖/τ)_k: a feature whose confidence is below
// γ (`min_confidence`) is masked (assigned NONE) and counts nowhere; the assignment itself
// stays hard. The softmax's normaliser is built online (running minimum distance m and
// Σ exp(−(d_k − m)/τ), rescaled when m drops), so one pass over the codebook suffices.
// Ties go to the lowest index. Reference: crates/xgs-raster/src/reference/vq_assign.rs.

const NONE: u32 = 0xffffffffu;

@group(0) @binding(0) var<uniform> params: VqParams;
@group(0) @binding(1) var<storage, read> features: array<f32>;
@group(0) @binding(2) var<storage, read> codebook: array<f32>;
@group(0) @binding(3) var<storage, read_write> codeword_from_feature: array<u32>;
@group(0) @binding(4) var<storage, read_write> confidence_from_feature: array<f32>;

@compute @workgroup_size(ROW_WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let n = gid.x + gid.y * nwg.x * ROW_WORKGROUP_SIZE;
    if (n >= params.count) {
        return;
    }
    let dim = params.dim;
    let xbase = n * dim;
    var best = 0u;
    var m = 0.0;
    var s = 0.0;
    for (var l = 0u; l < params.codewords; l++) {
        let ebase = l * dim;
        var d2 = 0.0;
        for (var d = 0u; d < dim; d++) {
            let e = features[xbase + d] - codebook[ebase + d];
            d2 += e * e;
        }
        let dist = sqrt(d2);
        if (l == 0u) {
            m = dist;
            s = 1.0;
        } else if (dist < m) {
            s = s * exp(-(m - dist) / params.temperature) + 1.0;
            m = dist;
            best = l;
        } else {
            s += exp(-(dist - m) / params.temperature);
        }
    }
    let p = 1.0 / max(s, 1.0);
    confidence_from_feature[n] = p;
    codeword_from_feature[n] = select(NONE, best, p >= params.min_confidence && params.codewords > 0u);
}
