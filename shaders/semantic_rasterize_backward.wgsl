// Backward of semantic_rasterize to the per-Gaussian mixture weights only: geometry is frozen,
// so a sample's blend weights α_i·T_i are constants and dL/dw_i = Σ_samples α_i·T_i·dL/dw(x)
// (no alpha, conic or projection gradients). One thread per sample walks the same list as the
// forward (front to back, T recomputed exactly as there) and adds into
// v_weights_from_gaussian with float atomics (or a compare-exchange loop on the u32 bits
// where the adapter lacks them); masked samples (dL/dw(x) = 0) return at once.
// `WEIGHT_VEC4S` is substituted by the host; `SAMPLE` and `WALK` are the forward's sample and
// walk (shaders/include/semantic_sample.wgsl, semantic_walk.wgsl). Reference:
// crates/xgs-raster/src/reference/semantic_rasterize.rs (`semantic_rasterize_backward`).
{{ENABLE}}
const WEIGHT_VEC4S: u32 = {{WEIGHT_VEC4S}}u;

@group(0) @binding(0) var<uniform> params: SemanticParams;
@group(0) @binding(1) var<storage, read> isect_range_from_tile: array<vec2<u32>>;
@group(0) @binding(2) var<storage, read> gaussian_from_isect: array<u32>;
@group(0) @binding(3) var<storage, read> splats: array<Splat>;
@group(0) @binding(4) var<storage, read> last_isect_from_pixel: array<u32>;
@group(0) @binding(5) var<storage, read> v_weights_from_sample: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> v_weights_from_gaussian: array<{{ATOMIC}}>;

{{ADD_FN}}

fn add4(i: u32, v: vec4<f32>) {
    if (any(v != vec4<f32>(0.0))) {
        add(i, v.x);
        add(i + 1u, v.y);
        add(i + 2u, v.z);
        add(i + 3u, v.w);
    }
}

@compute @workgroup_size(SAMPLE_TILE, SAMPLE_TILE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
{{SAMPLE}}
    if (u >= params.height || v >= params.width) {
        return;
    }
{{LOAD}}
    if (!any_nonzero) {
        return;
    }
{{WALK}}
}
