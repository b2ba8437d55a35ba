// Feature loss over the first `channels` channels: per pixel
// valid·(scale_a·(1 − cos(f, t)) + scale_b·Σ_c |f_c − t_c|), cosine with norms clamped at 1e-8.
// One thread per pixel writes dL/df into v_features_from_pixel (overwriting it; padding lanes
// 0) and each workgroup's loss into loss_partial_from_workgroup (a fixed-order tree sum; no
// float atomics, so the result is bit-identical run to run). `reduce_sum` adds the partials.
// `valid` is a weight (1 valid, 0 masked), not differentiated.
// Reference: crates/xgs-raster/src/reference/loss_features.rs.

@group(0) @binding(0) var<uniform> lp: LossParams;
@group(0) @binding(1) var<storage, read> features_from_pixel: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> target_features_from_pixel: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> feature_valid_from_pixel: array<f32>;
@group(0) @binding(4) var<storage, read_write> v_features_from_pixel: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> loss_partial_from_workgroup: array<f32>;

const COS_EPS: f32 = 1e-8;

// 1 on the lanes of vec4 `k` that hold a real channel.
fn lanes(k: u32) -> vec4<f32> {
    let c = vec4<u32>(4u * k) + vec4<u32>(0u, 1u, 2u, 3u);
    return select(vec4<f32>(0.0), vec4<f32>(1.0), c < vec4<u32>(lp.channels));
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>,
        @builtin(num_workgroups) nwg: vec3<u32>) {
    let group = workgroup_index(wid, nwg);
    let pix = group * WORKGROUP_SIZE + lid;
    var loss = 0.0;
    if (pix < lp.pixels) {
        let base = pix * lp.feature_vec4s;
        let valid = feature_valid_from_pixel[pix];
        if (valid == 0.0) {
            for (var k = 0u; k < lp.feature_vec4s; k++) {
                v_features_from_pixel[base + k] = vec4<f32>(0.0);
            }
        } else {
            var ff = 0.0;
            var tt = 0.0;
            var ft = 0.0;
            var l1 = 0.0;
            for (var k = 0u; k < lp.feature_vec4s; k++) {
                let m = lanes(k);
                let f = m * features_from_pixel[base + k];
                let t = m * target_features_from_pixel[base + k];
                ff += dot(f, f);
                tt += dot(t, t);
                ft += dot(f, t);
                l1 += dot(abs(f - t), vec4<f32>(1.0));
            }
            let nf_raw = sqrt(ff);
            let nf = max(nf_raw, COS_EPS);
            let nt = max(sqrt(tt), COS_EPS);
            let cos = ft / (nf * nt);
            loss = valid * (lp.scale_a * (1.0 - cos) + lp.scale_b * l1);
            // d|f|/df = f/|f| only where the norm is not clamped.
            let k_norm = select(0.0, cos / (nf * nf), nf_raw > COS_EPS);
            let inv_nn = 1.0 / (nf * nt);
            for (var k = 0u; k < lp.feature_vec4s; k++) {
                let m = lanes(k);
                let f = m * features_from_pixel[base + k];
                let t = m * target_features_from_pixel[base + k];
                let d_cos = t * inv_nn - k_norm * f;
                let g = valid * (-lp.scale_a * d_cos + lp.scale_b * sign(f - t));
                v_features_from_pixel[base + k] = m * g;
            }
        }
    }
    let total = workgroup_tree_sum(lid, loss);
    if (lid == 0u) {
        loss_partial_from_workgroup[group] = total;
    }
}
