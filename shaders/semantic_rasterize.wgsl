// Forward of the semantic phase over a frozen view: blends the per-Gaussian mixture weights w_i
// (semantic_softmax's output) at the samples of a stride-s grid with offset (o_y, o_x), one
// thread per sample, into a compact out_height × out_width image of L-channel weights.
// Geometry is frozen, so projection, depth sort, binning and every pixel's last contributor
// come from one full-resolution render of the view, done once (xgs_raster::semantic::
// FrozenView): a sample at pixel (u, v) walks its 16×16 tile's depth-ordered list up to that
// pixel's last contributor with the rasterizer's own alpha rule, so it blends exactly the
// Gaussians the rasterizer would, and the cost is proportional to the samples (1/s² of the
// image) instead of to the Gaussians. Samples outside the image (rigid H_s × W_s shape) are 0.
// `WEIGHT_VEC4S` is substituted by the host; accumulators are named registers. `SAMPLE` and
// `WALK` are the thread's sample and the splat walk this kernel shares with its backward
// (shaders/include/semantic_sample.wgsl, semantic_walk.wgsl).
// Reference: crates/xgs-raster/src/reference/semantic_rasterize.rs.

const WEIGHT_VEC4S: u32 = {{WEIGHT_VEC4S}}u;

@group(0) @binding(0) var<uniform> params: SemanticParams;
@group(0) @binding(1) var<storage, read> isect_range_from_tile: array<vec2<u32>>;
@group(0) @binding(2) var<storage, read> gaussian_from_isect: array<u32>;
@group(0) @binding(3) var<storage, read> splats: array<Splat>;
@group(0) @binding(4) var<storage, read> last_isect_from_pixel: array<u32>;
@group(0) @binding(5) var<storage, read> weights: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> weights_from_sample: array<vec4<f32>>;

@compute @workgroup_size(SAMPLE_TILE, SAMPLE_TILE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
{{SAMPLE}}
{{DECL}}
    if (u < params.height && v < params.width) {
{{WALK}}
    }
{{STORE}}
}
