// The EMA codebook update, per codeword l:
//   N_l ← λN_l + (1−λ)c_l,  M_l ← λM_l + (1−λ)s_l,  E_l = M_l/(N_l + ε),
// and a dead code (new N_l < δ) restarts from a reservoir feature: M_l ← x̃, N_l ← 1 + ε, where
// x̃ = reservoir row `reservoir_row_from_codeword[l]` (picked by the host; NO_RESTART: no row
// is worth it, the code stays dead and keeps its plain EMA until one is). λ = 0 is the warm
// start (N = c, M = s). c and s are the sums of vq_accumulate's per-chunk partials, added in
// chunk order (deterministic). E is written twice: L×D (the codebook every consumer reads) and
// transposed D×L (vq_assign's threads, one per codeword, then read neighbouring words). Two
// entry points dispatched in this order within one pass: `codewords` (one thread per (l, d))
// reads the old N_l and writes M and E; `counts` (one thread per l) then writes N_l, so no
// thread reads an N_l another has already replaced.
// Reference: crates/xgs-raster/src/reference/vq_update.rs.

@group(0) @binding(0) var<uniform> params: VqParams;
@group(0) @binding(1) var<storage, read> partial_count: array<f32>;
@group(0) @binding(2) var<storage, read> partial_sum: array<f32>;
@group(0) @binding(3) var<storage, read> reservoir: array<f32>;
@group(0) @binding(4) var<storage, read> reservoir_row_from_codeword: array<u32>;
@group(0) @binding(5) var<storage, read_write> ema_count: array<f32>;
@group(0) @binding(6) var<storage, read_write> ema_sum: array<f32>;
@group(0) @binding(7) var<storage, read_write> codebook: array<f32>;
@group(0) @binding(8) var<storage, read_write> codebook_t: array<f32>;

fn batch_count(l: u32) -> f32 {
    var c = 0.0;
    for (var k = 0u; k < params.chunks; k++) {
        c += partial_count[k * params.codewords + l];
    }
    return c;
}

fn new_count(l: u32) -> f32 {
    return params.decay * ema_count[l] + (1.0 - params.decay) * batch_count(l);
}

const NO_RESTART: u32 = 0xffffffffu;

fn restarts(l: u32, n: f32) -> bool {
    return n < params.dead_threshold && params.reservoir_rows > 0u
        && reservoir_row_from_codeword[l] != NO_RESTART;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn codewords(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (i >= params.codewords * params.dim) {
        return;
    }
    let l = i / params.dim;
    let d = i % params.dim;
    let n = new_count(l);
    var s = 0.0;
    let stride = params.codewords * params.dim;
    for (var k = 0u; k < params.chunks; k++) {
        s += partial_sum[k * stride + i];
    }
    var m = params.decay * ema_sum[i] + (1.0 - params.decay) * s;
    var n_used = n;
    if (restarts(l, n)) {
        let row = min(reservoir_row_from_codeword[l], params.reservoir_rows - 1u);
        m = reservoir[row * params.dim + d];
        n_used = 1.0 + params.eps;
    }
    ema_sum[i] = m;
    let e = m / (n_used + params.eps);
    codebook[i] = e;
    codebook_t[d * params.codewords + l] = e;
}

@compute @workgroup_size(ROW_WORKGROUP_SIZE)
fn counts(@builtin(global_invocation_id) gid: vec3<u32>) {
    let l = gid.x;
    if (l >= params.codewords) {
        return;
    }
    let n = new_count(l);
    ema_count[l] = select(n, 1.0 + params.eps, restarts(l, n));
}
