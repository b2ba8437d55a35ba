// Decoding and loss of the semantic phase. The rendered L-channel weights w(x) decode to
// F(x) = Eᵀw(x) ∈ R^D with the shared codebook E (L×D, row-major).
// `decode` writes F (P×D; renders, evaluation): a P×L by L×D matrix product, tiled — one
// workgroup per DECODE_PIX samples × 64 components, each of its DECODE_THREADS threads keeping
// DECODE_PIX × DECODE_CPT outputs (DECODE_CPT components, DECODE_THREADS apart) in named
// registers, so neighbouring threads read neighbouring codebook words and write neighbouring
// outputs (one thread per sample would write D floats apart). The weights every thread needs
// at once are handed out by the host's staging choice ({{STAGING}}): workgroup memory, or one
// weight per subgroup lane shuffled to the others (a CPU adapter pays every load and shuffle
// per lane).
// `loss`, one thread per grid sample, compares F with the sample's target
// row of `target_table` (target_row_from_sample = NONE: background or outside the image, mask
// 0) with λ_sem·[cos + L1] as loss_features does — scale_cos·(1 − cos) + scale_l1·Σ_d|F − t|,
// norms clamped at 1e-8 — and writes the loss per sample and dL/dw(x) = E·dL/dF (L channels),
// the input of semantic_rasterize_backward. F is recomputed in the second pass rather than
// stored (D floats per sample). `WEIGHT_VEC4S` is substituted by the host; the codebook is
// read by all threads of a workgroup at the same address (a broadcast).
// Reference: crates/xgs-raster/src/reference/semantic_decode.rs.

const WEIGHT_VEC4S: u32 = {{WEIGHT_VEC4S}}u;
const NONE: u32 = 0xffffffffu;

@group(0) @binding(0) var<uniform> params: SemanticParams;
@group(0) @binding(1) var<storage, read> codebook: array<f32>;
@group(0) @binding(2) var<storage, read> weights_from_sample: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> target_table: array<f32>;
@group(0) @binding(4) var<storage, read> target_row_from_sample: array<u32>;
@group(0) @binding(5) var<storage, read_write> features_from_sample: array<f32>;
@group(0) @binding(6) var<storage, read_write> v_weights_from_sample: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> loss_from_sample: array<f32>;

fn codeword4(k: u32, d: u32) -> vec4<f32> {
    let dim = params.dim;
    let l = k * 4u;
    // Padding codewords (l ≥ L) read as 0.
    return vec4<f32>(
        select(0.0, codebook[min(l, params.codewords - 1u) * dim + d], l < params.codewords),
        select(0.0, codebook[min(l + 1u, params.codewords - 1u) * dim + d], l + 1u < params.codewords),
        select(0.0, codebook[min(l + 2u, params.codewords - 1u) * dim + d], l + 2u < params.codewords),
        select(0.0, codebook[min(l + 3u, params.codewords - 1u) * dim + d], l + 3u < params.codewords));
}

fn samples() -> u32 {
    return params.out_width * params.out_height;
}

// Samples per decode workgroup, components per thread, threads (host-chosen).
const DECODE_PIX: u32 = {{DECODE_PIX}}u;
const DECODE_CPT: u32 = {{DECODE_CPT}}u;
const DECODE_THREADS: u32 = {{DECODE_THREADS}}u;
const DECODE_BLOCK: u32 = DECODE_THREADS * DECODE_CPT;
var<workgroup> w_sh: array<vec4<f32>, DECODE_PIX * WEIGHT_VEC4S>;

// Weight l of sample p, 0 past the samples or the codewords.
fn weight_at(p: u32, l: u32) -> f32 {
    let ok = p < samples() && l < params.codewords;
    let lc = min(l, params.codewords - 1u);
    return select(0.0, weights_from_sample[min(p, samples() - 1u) * WEIGHT_VEC4S + lc / 4u][lc % 4u], ok);
}

@compute @workgroup_size(DECODE_THREADS)
fn decode(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>,
          @builtin(num_workgroups) nwg: vec3<u32>{{SUBGROUP_ARGS}}) {
    let group = workgroup_index(wid, nwg);
    let dim = params.dim;
    let dchunks = (dim + DECODE_BLOCK - 1u) / DECODE_BLOCK;
    let p0 = (group / dchunks) * DECODE_PIX;
    let dbase = (group % dchunks) * DECODE_BLOCK + lid;
    let codewords = params.codewords;
{{DECL_F}}
{{DECODE_LOOP}}
{{STORE_F}}
}

@compute @workgroup_size(ROW_WORKGROUP_SIZE)
fn loss(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let p = gid.x + gid.y * nwg.x * ROW_WORKGROUP_SIZE;
    if (p >= samples()) {
        return;
    }
    let row = target_row_from_sample[p];
{{DECL_V}}
    if (row == NONE) {
{{STORE_V}}
        loss_from_sample[p] = 0.0;
        return;
    }
{{LOAD_W}}
    let tbase = row * params.dim;
    var ft = 0.0;
    var ff = 0.0;
    var tt = 0.0;
    var l1 = 0.0;
    for (var d = 0u; d < params.dim; d++) {
        var f = 0.0;
{{DOT_F}}
        let t = target_table[tbase + d];
        ft += f * t;
        ff += f * f;
        tt += t * t;
        l1 += abs(f - t);
    }
    let nf_raw = sqrt(ff);
    let nf = max(nf_raw, 1e-8);
    let nt = max(sqrt(tt), 1e-8);
    let cos = ft / (nf * nt);
    loss_from_sample[p] = params.scale_cos * (1.0 - cos) + params.scale_l1 * l1;
    // d(1 − cos)/dF = −t/(|F||t|) + cos·F/|F|² (the second term only where |F| is not clamped).
    let a = -params.scale_cos / (nf * nt);
    let b = select(0.0, params.scale_cos * cos / (nf * nf), nf_raw > 1e-8);
    for (var d = 0u; d < params.dim; d++) {
        var f = 0.0;
{{DOT_F}}
        let t = target_table[tbase + d];
        let g = a * t + b * f + params.scale_l1 * sign(f - t);
{{ACC_V}}
    }
{{STORE_V}}
}

// The loss in three passes, for grids whose decoded features fit one buffer (the host's
// choice; `loss` above otherwise): `decode` writes F, `loss_reduce` (one workgroup per sample,
// threads over d) sums F·t, |F|², |t|² and Σ|F − t| across its threads, writes the loss and
// overwrites F with dL/dF in place (0 for masked samples), and `loss_backward` forms
// dL/dw = E·dL/dF tiled like vq_assign: one workgroup per BACKWARD_FEATS samples, each thread
// BACKWARD_CPT codewords (BACKWARD_THREADS apart), BACKWARD_FEATS × BACKWARD_CPT sums in named
// registers, the dL/dF components handed out by the same staging as `decode`. Every pass
// reads and writes neighbouring words from neighbouring threads where `loss` walks D per
// thread three times (one thread per sample: its codebook reads are per-lane loads on a CPU
// adapter and 2 KB-strided writes on a GPU).
const REDUCE_THREADS: u32 = 64u;
var<workgroup> partials: array<vec4<f32>, REDUCE_THREADS>;

@compute @workgroup_size(REDUCE_THREADS)
fn loss_reduce(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>,
               @builtin(num_workgroups) nwg: vec3<u32>) {
    let p = wid.x + wid.y * nwg.x;
    if (p >= samples()) {
        return;
    }
    let dim = params.dim;
    let row = target_row_from_sample[p];
    let fbase = p * dim;
    if (row == NONE) {
        for (var d = lid; d < dim; d += REDUCE_THREADS) {
            features_from_sample[fbase + d] = 0.0;
        }
        if (lid == 0u) {
            loss_from_sample[p] = 0.0;
        }
        return;
    }
    let tbase = row * dim;
    // (F·t, |F|², |t|², Σ|F − t|) over this thread's components.
    var acc = vec4<f32>(0.0);
    for (var d = lid; d < dim; d += REDUCE_THREADS) {
        let f = features_from_sample[fbase + d];
        let t = target_table[tbase + d];
        acc += vec4<f32>(f * t, f * f, t * t, abs(f - t));
    }
    partials[lid] = acc;
    for (var half = REDUCE_THREADS / 2u; half > 0u; half /= 2u) {
        workgroupBarrier();
        if (lid < half) {
            partials[lid] += partials[lid + half];
        }
    }
    workgroupBarrier();
    let sums = partials[0];
    let nf_raw = sqrt(sums.y);
    let nf = max(nf_raw, 1e-8);
    let nt = max(sqrt(sums.z), 1e-8);
    let cos = sums.x / (nf * nt);
    if (lid == 0u) {
        loss_from_sample[p] = params.scale_cos * (1.0 - cos) + params.scale_l1 * sums.w;
    }
    // d(1 − cos)/dF = −t/(|F||t|) + cos·F/|F|² (the second term only where |F| is not clamped).
    let a = -params.scale_cos / (nf * nt);
    let b = select(0.0, params.scale_cos * cos / (nf * nf), nf_raw > 1e-8);
    for (var d = lid; d < dim; d += REDUCE_THREADS) {
        let f = features_from_sample[fbase + d];
        let t = target_table[tbase + d];
        features_from_sample[fbase + d] = a * t + b * f + params.scale_l1 * sign(f - t);
    }
}

// Samples per loss_backward workgroup, codewords per thread and threads (host-chosen); dL/dF
// components staged at once in workgroup memory.
const BACKWARD_FEATS: u32 = 16u;
const BACKWARD_CPT: u32 = {{BWD_CPT}}u;
const BACKWARD_THREADS: u32 = {{BWD_THREADS}}u;
const BACKWARD_BLOCK: u32 = BACKWARD_THREADS * BACKWARD_CPT;
const BACKWARD_DCHUNK: u32 = 64u;
var<workgroup> g_sh: array<f32, BACKWARD_FEATS * BACKWARD_DCHUNK>;

// Component d of sample p's dL/dF, 0 past the samples or the dimension.
fn grad_at(p: u32, d: u32) -> f32 {
    let ok = p < samples() && d < params.dim;
    return select(0.0, features_from_sample[min(p, samples() - 1u) * params.dim + min(d, params.dim - 1u)], ok);
}

@compute @workgroup_size(BACKWARD_THREADS)
fn loss_backward(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>,
                 @builtin(num_workgroups) nwg: vec3<u32>{{SUBGROUP_ARGS}}) {
    let p0 = (wid.x + wid.y * nwg.x) * BACKWARD_FEATS;
    let dim = params.dim;
    let lanes = WEIGHT_VEC4S * 4u;
    for (var b0 = 0u; b0 < lanes; b0 += BACKWARD_BLOCK) {
{{BWD_DECL}}
{{BWD_LOOP}}
        // Padding lanes (L ≤ l < 4·WEIGHT_VEC4S) are written 0.
{{BWD_STORE}}
    }
}
