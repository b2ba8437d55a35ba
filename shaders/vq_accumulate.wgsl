// Per-codeword counts c_l and sums s_l of the features assigned to it (vq_assign's output;
// NONE counts nowhere), as one reduction over the assignments: the features are cut into
// `chunks` chunks of `chunk_features`, and one workgroup per (chunk, 64 components of D) walks
// its chunk once, each thread adding its component of every feature into the row of that
// feature's codeword (workgroup memory, 64 codewords × 64 components; a second walk only when
// L > 64). A thread touches only its own column, so no atomics and no barriers: the sums'
// order is fixed and the result bit-identical on one device. Each chunk's sums are a partial
// (partial_sum, chunk-major: [chunk][l][d]); vq_update adds the partials in chunk order. The
// workgroups with the first components also count, one thread per codeword. Work: N·D
// additions and (L/64)·N·D/64 assignment reads in all, instead of a walk over all N per codeword.
// Reference: crates/xgs-raster/src/reference/vq_accumulate.rs.

const NONE: u32 = 0xffffffffu;
const BLOCK: u32 = 64u;

@group(0) @binding(0) var<uniform> params: VqParams;
@group(0) @binding(1) var<storage, read> features: array<f32>;
@group(0) @binding(2) var<storage, read> codeword_from_feature: array<u32>;
@group(0) @binding(3) var<storage, read_write> partial_count: array<f32>;
@group(0) @binding(4) var<storage, read_write> partial_sum: array<f32>;

var<workgroup> acc: array<f32, BLOCK * BLOCK>;

@compute @workgroup_size(BLOCK)
fn main(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>,
        @builtin(num_workgroups) nwg: vec3<u32>) {
    let group = workgroup_index(wid, nwg);
    let dim = params.dim;
    let codewords = params.codewords;
    let dchunks = (dim + BLOCK - 1u) / BLOCK;
    let chunk = group / dchunks;
    if (chunk >= params.chunks) {
        return;
    }
    let d = (group % dchunks) * BLOCK + lid;
    let dc = min(d, dim - 1u);
    let start = chunk * params.chunk_features;
    let end = min(params.count, start + params.chunk_features);
    for (var b0 = 0u; b0 < codewords; b0 += BLOCK) {
        for (var k = 0u; k < BLOCK; k++) {
            acc[k * BLOCK + lid] = 0.0;
        }
        var count = 0.0;
        for (var n = start; n < end; n++) {
            let a = codeword_from_feature[n];
            // a is the same for every thread: the branch does not diverge.
            if (a != NONE && a >= b0 && a < b0 + BLOCK) {
                acc[(a - b0) * BLOCK + lid] += features[n * dim + dc];
            }
            count += select(0.0, 1.0, a == b0 + lid);
        }
        let rows = min(BLOCK, codewords - b0);
        if (d < dim) {
            for (var k = 0u; k < rows; k++) {
                partial_sum[(chunk * codewords + b0 + k) * dim + d] = acc[k * BLOCK + lid];
            }
        }
        if (group % dchunks == 0u && lid < rows) {
            partial_count[chunk * codewords + b0 + lid] = count;
        }
    }
}
