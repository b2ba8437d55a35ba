// Contrastive prompt relevance of weight rows (Gaussians or pixels), one thread per row:
//   w = softmax(z) (rows of logits) or the row itself (rows of splatted weights),
//   f̂ = Eᵀw, f̃ = f̂ / (‖f̂‖ + ε),
//   r = min_n softmax(τ·[f̃·t⁺, f̃·t⁻ₙ])₀ = min_n 1 / (1 + exp(τ·(f̃·t⁻ₙ − f̃·t⁺))).
// Nothing D-dimensional is touched per row: the host folds the codebook into the tables
// s⁺ = E t⁺ (L), s⁻ₙ = E t⁻ₙ (K×L) and the Gram matrix G = E Eᵀ (L×L), so f̂·t = s·w and
// ‖f̂‖² = wᵀGw, L² + (K+1)·L multiply-adds per row instead of (K+2)·L·D.
// Rows whose weights sum below min_mass (pixels no Gaussian covers) get 0.
// Rows and table rows are vec4-padded (Lv = ⌈L/4⌉ vec4s); padding lanes are never read.
// Reference: crates/xgs-raster/src/reference/relevance.rs.

const MAX_VEC4S: u32 = 32u; // L ≤ 128

@group(0) @binding(0) var<uniform> rp: RelevanceParams;
@group(0) @binding(1) var<storage, read> rows: array<vec4<f32>>;
// [s⁺ | s⁻₀ … s⁻_{K−1} | G₀ … G_{L−1}], each Lv vec4s.
@group(0) @binding(2) var<storage, read> tables: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> relevance: array<f32>;

@compute @workgroup_size(RELEVANCE_WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * RELEVANCE_WORKGROUP_SIZE;
    if (i >= rp.count) {
        return;
    }
    let l = rp.codewords;
    let lv = (l + 3u) / 4u;
    var w: array<vec4<f32>, MAX_VEC4S>;
    var m = -3.4e38;
    for (var v = 0u; v < lv; v++) {
        let x = rows[i * lv + v];
        w[v] = x;
        m = max_valid_lanes(m, x, v, l);
    }
    var mass = 0.0;
    for (var v = 0u; v < lv; v++) {
        var x = w[v];
        if (rp.logits != 0u) {
            x = exp(w[v] - vec4<f32>(m));
        }
        // select, not a multiply by a 0/1 mask: padding may hold anything, NaN included.
        x = select(vec4<f32>(0.0), x, lane_valid(v, l));
        w[v] = x;
        mass += x.x + x.y + x.z + x.w;
    }
    if (rp.logits != 0u) {
        for (var v = 0u; v < lv; v++) {
            w[v] = w[v] / mass;
        }
        mass = 1.0;
    }
    if (!(mass >= rp.min_mass)) {
        relevance[i] = 0.0;
        return;
    }
    let g0 = (1u + rp.negatives) * lv;
    var q = 0.0;
    for (var j = 0u; j < l; j++) {
        var gw = 0.0;
        for (var v = 0u; v < lv; v++) {
            gw += dot(tables[g0 + j * lv + v], w[v]);
        }
        q += w[j / 4u][j % 4u] * gw;
    }
    let inv = 1.0 / (sqrt(max(q, 0.0)) + rp.eps);
    var pos = 0.0;
    for (var v = 0u; v < lv; v++) {
        pos += dot(tables[v], w[v]);
    }
    pos *= inv;
    var r = 1.0;
    for (var n = 0u; n < rp.negatives; n++) {
        var neg = 0.0;
        for (var v = 0u; v < lv; v++) {
            neg += dot(tables[(1u + n) * lv + v], w[v]);
        }
        r = min(r, 1.0 / (1.0 + exp(rp.tau * (neg * inv - pos))));
    }
    relevance[i] = r;
}
