// Per-codeword counts c_l and sums s_l of the features assigned to it (vq_assign's output;
// NONE counts nowhere). Deterministic, no atomics: one workgroup per (codeword, 64-wide chunk
// of D), each thread owns one component and walks the features in index order, so the sum
// order is fixed and the result bit-identical on one device. Work: L·N assignment reads
// (broadcast within a workgroup) + N·D feature reads in all.
// Reference: crates/xgs-raster/src/reference/vq_accumulate.rs.

const NONE: u32 = 0xffffffffu;

@group(0) @binding(0) var<uniform> params: VqParams;
@group(0) @binding(1) var<storage, read> features: array<f32>;
@group(0) @binding(2) var<storage, read> codeword_from_feature: array<u32>;
@group(0) @binding(3) var<storage, read_write> count_from_codeword: array<f32>;
@group(0) @binding(4) var<storage, read_write> sum_from_codeword: array<f32>;

@compute @workgroup_size(ROW_WORKGROUP_SIZE)
fn main(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>,
        @builtin(num_workgroups) nwg: vec3<u32>) {
    let group = wid.x + wid.y * nwg.x;
    let chunks = (params.dim + ROW_WORKGROUP_SIZE - 1u) / ROW_WORKGROUP_SIZE;
    let l = group / chunks;
    if (l >= params.codewords) {
        return;
    }
    let d = (group % chunks) * ROW_WORKGROUP_SIZE + lid;
    var sum = 0.0;
    var count = 0.0;
    for (var n = 0u; n < params.count; n++) {
        if (codeword_from_feature[n] == l) {
            count += 1.0;
            if (d < params.dim) {
                sum += features[n * params.dim + d];
            }
        }
    }
    if (d < params.dim) {
        sum_from_codeword[l * params.dim + d] = sum;
    }
    if (d == 0u) {
        count_from_codeword[l] = count;
    }
}
