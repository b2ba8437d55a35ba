// Hard nearest-codeword assignment of N observed features with the paper's confidence
// p_n = max_k softmax(−‖x_n − e_k‖/τ)_k: a feature whose confidence is below γ
// (`min_confidence`) is masked (assigned NONE) and counts nowhere; the assignment itself stays
// hard. Ties go to the lowest index. Reference: crates/xgs-raster/src/reference/vq_assign.rs.
//
// The distances are an N×L×D product, so the kernel is tiled like a matrix product: one
// workgroup per FEATS features and 64 codewords at a time, each of its THREADS threads keeping
// FEATS × CPT squared distances (CPT codewords, THREADS apart) in named registers. A codeword
// component a thread reads serves FEATS features and a feature component it is handed serves CPT
// codewords. Codewords come from the transposed codebook (D×L, kept by vq_update) so that
// neighbouring threads read neighbouring words; the feature components every thread needs at
// once are handed out by the host's staging choice ({{STAGING}}): workgroup memory (a
// broadcast load on a GPU) or one component per subgroup lane, shuffled to the others (a CPU
// adapter pays a workgroup-memory load per lane). (x − e)² is summed directly, not ‖x‖² − 2x·e + ‖e‖², so
// near-equal distances keep their f32 precision. The softmax over the codewords is then built
// from workgroup memory by one thread per feature, online (running minimum m and
// Σ exp(−(d_k − m)/τ)).

const NONE: u32 = 0xffffffffu;
// Features per workgroup, codewords per thread, threads per workgroup (host-chosen).
const FEATS: u32 = {{FEATS}}u;
const CPT: u32 = {{CPT}}u;
const THREADS: u32 = {{THREADS}}u;
// Codewords handled at once, and feature components staged at once in workgroup memory.
const BLOCK: u32 = THREADS * CPT;
const DCHUNK: u32 = 64u;

@group(0) @binding(0) var<uniform> params: VqParams;
@group(0) @binding(1) var<storage, read> features: array<f32>;
@group(0) @binding(2) var<storage, read> codebook_t: array<f32>;
@group(0) @binding(3) var<storage, read_write> codeword_from_feature: array<u32>;
@group(0) @binding(4) var<storage, read_write> confidence_from_feature: array<f32>;

var<workgroup> dist_sh: array<f32, FEATS * MAX_CODEWORDS>;
var<workgroup> x_sh: array<f32, FEATS * DCHUNK>;

// Component d of feature n0 + k, 0 past the batch or the dimension (uniform control flow:
// no early return before the shuffles).
fn x_at(n: u32, d: u32) -> f32 {
    let ok = n < params.count && d < params.dim;
    return select(0.0, features[min(n, params.count - 1u) * params.dim + min(d, params.dim - 1u)], ok);
}

@compute @workgroup_size(THREADS)
fn main(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>,
        @builtin(num_workgroups) nwg: vec3<u32>{{SUBGROUP_ARGS}}) {
    let n0 = (wid.x + wid.y * nwg.x) * FEATS;
    let dim = params.dim;
    let codewords = params.codewords;
    for (var b0 = 0u; b0 < codewords; b0 += BLOCK) {
{{DECL}}
{{D_LOOP}}
{{STORE}}
    }
    workgroupBarrier();
    let n = n0 + lid;
    if (lid >= FEATS || n >= params.count) {
        return;
    }
    var best = 0u;
    var m = 0.0;
    var s = 0.0;
    for (var k = 0u; k < codewords; k++) {
        let dist = dist_sh[lid * MAX_CODEWORDS + k];
        if (k == 0u) {
            m = dist;
            s = 1.0;
        } else if (dist < m) {
            s = s * exp(-(m - dist) / params.temperature) + 1.0;
            m = dist;
            best = k;
        } else {
            s += exp(-(dist - m) / params.temperature);
        }
    }
    let p = 1.0 / max(s, 1.0);
    confidence_from_feature[n] = p;
    codeword_from_feature[n] = select(NONE, best, p >= params.min_confidence && codewords > 0u);
}
