// Shannon entropy (nats) of each row's softmax, one thread per row, plus the keys that sort
// rows by descending entropy (ascending key, stable, so ties keep the lower index first):
//   p = softmax(z), H = −Σ_k p_k ln p_k = ln S − Σ_k e_k (z_k − m) / S,
//   with m = max z, e_k = exp(z_k − m), S = Σ e_k (no log of a vanishing p is taken).
// key = ~bits(max(H, 0)) & 0x7fffffff: for non-negative floats the bit pattern orders like the
// value (and ~bits always has its top bit set, so clearing it keeps the order). With
// `masked`, rows whose supervision is below `min_supervision` (never-trained Gaussians, whose
// zero logits have the maximum entropy ln L) get key 0xffffffff: after every supervised row,
// in index order.
// Rows are vec4-padded (⌈L/4⌉ vec4s); padding lanes are never read.
// Reference: crates/xgs-raster/src/reference/entropy.rs.

@group(0) @binding(0) var<uniform> ep: EntropyParams;
@group(0) @binding(1) var<storage, read> logits: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> entropy: array<f32>;
@group(0) @binding(3) var<storage, read_write> key_from_row: array<u32>;
@group(0) @binding(4) var<storage, read_write> row_from_key: array<u32>;
@group(0) @binding(5) var<storage, read> supervision: array<f32>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (i >= ep.count) {
        return;
    }
    let l = ep.codewords;
    let lv = (l + 3u) / 4u;
    var m = -3.4e38;
    for (var v = 0u; v < lv; v++) {
        m = max_valid_lanes(m, logits[i * lv + v], v, l);
    }
    var s = 0.0;
    var t = 0.0;
    for (var v = 0u; v < lv; v++) {
        let d = logits[i * lv + v] - vec4<f32>(m);
        let e = select(vec4<f32>(0.0), exp(d), lane_valid(v, l));
        s += e.x + e.y + e.z + e.w;
        t += dot(e, select(vec4<f32>(0.0), d, lane_valid(v, l)));
    }
    let h = max(log(s) - t / s, 0.0);
    entropy[i] = h;
    var key = (~bitcast<u32>(h)) & 0x7fffffffu;
    if (ep.masked != 0u && !(supervision[i] >= ep.min_supervision)) {
        key = 0xffffffffu;
    }
    key_from_row[i] = key;
    row_from_key[i] = i;
}
