// Backward of `rasterize`: one workgroup per output tile, one thread per pixel, walking the
// tile's list back to front from the last Gaussian any of its pixels blended. Each thread
// rebuilds its transmittance from the final one (T_before = T_after / (1 − alpha)) and the
// normalised colour / depth / features "behind" (3DGS's recurrence), and produces dL/d of each
// Gaussian's screen-space parameters. Per-pixel contributions are summed over the subgroup
// first (where the adapter has subgroups) and then added with float atomics (or a CAS loop on
// u32 where the adapter lacks them). The sum order of atomics is not fixed, so gradients agree
// across runs to rounding, not bit for bit. Reference: reference/rasterize_backward.rs.
{{ENABLE_SUBGROUPS}}

const FEATURE_VEC4S: u32 = {{FEATURE_VEC4S}}u;
const FEATURE_SLOTS: u32 = {{FEATURE_SLOTS}}u;
const TILE: u32 = {{TILE}}u;
const BATCH: u32 = {{BATCH}}u;

@group(0) @binding(0) var<uniform> params: RenderParams;
@group(0) @binding(1) var<storage, read> isect_range_from_tile: array<vec2<u32>>;
@group(0) @binding(2) var<storage, read> gaussian_from_isect: array<u32>;
@group(0) @binding(3) var<storage, read> splats: array<Splat>;
@group(0) @binding(4) var<storage, read> rgb_from_gaussian: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> features: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> t_from_pixel: array<f32>;
@group(0) @binding(7) var<storage, read> last_isect_from_pixel: array<u32>;
@group(0) @binding(8) var<storage, read> v_rgbd_from_pixel: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read> v_alpha_from_pixel: array<f32>;
@group(0) @binding(10) var<storage, read> v_features_from_pixel: array<vec4<f32>>;
// Per Gaussian: d mean2d (x, y), d conic (A, B, C), d opacity, d depth, unused.
@group(0) @binding(11) var<storage, read_write> v_splat_from_gaussian: array<{{ATOMIC_F32}}>;
// Per Gaussian: d rgb (3), unused.
@group(0) @binding(12) var<storage, read_write> v_rgb_from_gaussian: array<{{ATOMIC_F32}}>;
// Per Gaussian: d features, FEATURE_VEC4S·4 floats.
@group(0) @binding(13) var<storage, read_write> v_features_from_gaussian: array<{{ATOMIC_F32}}>;

var<workgroup> batch_xy_opacity_depth: array<vec4<f32>, BATCH>;
var<workgroup> batch_conic_gaussian: array<vec4<f32>, BATCH>;
var<workgroup> tile_range: vec2<u32>;
var<workgroup> tile_last: atomic<u32>;
var<workgroup> tile_end: u32;

{{ADD_FUNCTIONS}}

// One-dimensional workgroup: subgroup builtins need it.
@compute @workgroup_size(BATCH)
fn main(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>{{SUBGROUP_ARG}}) {
    let lid3 = vec2<u32>(lid % TILE, lid / TILE);
    let tile = wid.x + wid.y * params.tiles_x;
    let n = wid.x * TILE + lid3.x;
    let m = wid.y * TILE + lid3.y;
    let inside = n < params.out_width && m < params.out_height;
    let pix = m * params.out_width + n;
    let px = vec2<f32>(f32(params.offset_x + n * params.stride) + 0.5,
                       f32(params.offset_y + m * params.stride) + 0.5);
    if (lid == 0u) {
        tile_range = isect_range_from_tile[tile];
        atomicStore(&tile_last, 0u);
    }
    workgroupBarrier();
    var last = 0u;
    var t_final = 1.0;
    var v_rgb = vec3<f32>(0.0);
    var v_depth = 0.0;
    var v_alpha_out = 0.0;
{{VFEAT_DECL}}
    if (inside) {
        last = last_isect_from_pixel[pix];
        t_final = t_from_pixel[pix];
        let v = v_rgbd_from_pixel[pix];
        v_rgb = v.xyz;
        v_depth = v.w;
        v_alpha_out = v_alpha_from_pixel[pix];
{{VFEAT_LOAD}}
        atomicMax(&tile_last, last);
    }
    workgroupBarrier();
    if (lid == 0u) {
        tile_end = atomicLoad(&tile_last);
    }
    let range = workgroupUniformLoad(&tile_range);
    let end = max(workgroupUniformLoad(&tile_end), range.x);
    // dL/dalpha_j gets −T_final/(1 − alpha_j)·(bg·dL/drgb) + dL/dalpha_out·T_final/(1 − alpha_j).
    let v_final = v_alpha_out - dot(params.background.xyz, v_rgb);

    var t = t_final;
    var acc_rgb = vec3<f32>(0.0);
    var acc_depth = 0.0;
{{ACC_DECL}}
    let batches = (end - range.x + BATCH - 1u) / BATCH;
    for (var b = 0u; b < batches; b++) {
        workgroupBarrier();
        let batch_end = end - b * BATCH;
        let batch_start = max(range.x, batch_end - min(batch_end, BATCH));
        let n_batch = batch_end - batch_start;
        if (lid < n_batch) {
            let g = gaussian_from_isect[batch_start + lid];
            let s = splats[g];
            batch_xy_opacity_depth[lid] = staged_xy_opacity_depth(s);
            batch_conic_gaussian[lid] = staged_conic_gaussian(s, g);
        }
        workgroupBarrier();
        // Back to front; every thread walks every entry so subgroup sums stay in uniform flow.
{{ENTRY_LOOP_OPEN}}
            let g = bitcast<u32>(cg.w);
{{SPLAT_ALPHA}}
            let contributes = inside && (batch_start + j) < last && alpha != 0.0;
            var v_xy = vec2<f32>(0.0);
            var v_conic = vec3<f32>(0.0);
            var v_opacity = 0.0;
            var v_z = 0.0;
            var w = 0.0;
            if (contributes) {
                let one_minus = 1.0 - alpha;
                let t_before = t / one_minus;
                w = alpha * t_before;
                let c = {{ENTRY_RGB}};
                var v_a = t_before * (dot(c - acc_rgb, v_rgb) + (xo.w - acc_depth) * v_depth);
{{ACC_UPDATE}}
                v_a += v_final * t_final / one_minus;
                acc_rgb = alpha * c + one_minus * acc_rgb;
                acc_depth = alpha * xo.w + one_minus * acc_depth;
                t = t_before;
                v_z = w * v_depth;
                if (raw_alpha < ALPHA_MAX) {
                    v_opacity = gauss * v_a;
                    let v_power = raw_alpha * v_a;
                    v_xy = v_power * vec2<f32>(cg.x * d.x + cg.y * d.y, cg.z * d.y + cg.y * d.x);
                    v_conic = v_power * vec3<f32>(-0.5 * d.x * d.x, -d.x * d.y, -0.5 * d.y * d.y);
                }
            }
            // Sum over the subgroup (identity without subgroups), one atomic per leader; a
            // subgroup none of whose pixels this Gaussian touched skips all of it (the branch
            // is uniform across the subgroup, so the sums inside stay valid).
            if ({{ANY}}(contributes)) {
                let s_xy = {{REDUCE}}(v_xy);
                let s_conic = {{REDUCE}}(v_conic);
                let s_z = {{REDUCE}}(v_z);
                let s_o = {{REDUCE}}(v_opacity);
                if ({{LEADER}}) {
                    add_splat(g * 8u + 0u, s_xy.x);
                    add_splat(g * 8u + 1u, s_xy.y);
                    add_splat(g * 8u + 2u, s_conic.x);
                    add_splat(g * 8u + 3u, s_conic.y);
                    add_splat(g * 8u + 4u, s_conic.z);
                    add_splat(g * 8u + 6u, s_z);
                    if (params.pose_only == 0u) {
                        add_splat(g * 8u + 5u, s_o);
                    }
                }
                if (params.pose_only == 0u) {
                    let s_rgb = {{REDUCE}}(w * v_rgb);
                    if ({{LEADER}}) {
                        add_rgb(g * 4u + 0u, s_rgb.x);
                        add_rgb(g * 4u + 1u, s_rgb.y);
                        add_rgb(g * 4u + 2u, s_rgb.z);
                    }
{{FEAT_GRADS}}
                }
            }
{{ENTRY_LOOP_CLOSE}}
    }
}
