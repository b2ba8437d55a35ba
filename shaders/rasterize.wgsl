// Front-to-back alpha blending: one workgroup per 16×16 output tile, one thread per output pixel.
// The tile's depth-ordered Gaussians are staged through workgroup memory 256 at a time; a thread
// stops when its transmittance would fall below T_MIN, the workgroup when all threads have.
// How each thread reads the staged entries is the host's choice (`Staging`): straight from
// workgroup memory (GPUs), or one entry per subgroup lane, shuffled to the others (CPU adapters,
// which pay every workgroup-memory load per lane).
// `FEATURE_VEC4S` is substituted by the host (channels / 4, rounded up) so the feature
// accumulators are a fixed-size register array. Reference: crates/xgs-raster/src/reference/rasterize.rs.

const FEATURE_VEC4S: u32 = {{FEATURE_VEC4S}}u;
const FEATURE_SLOTS: u32 = {{FEATURE_SLOTS}}u;
// Tile side and batch size (= threads per workgroup), substituted by the host.
const TILE: u32 = {{TILE}}u;
const BATCH: u32 = {{BATCH}}u;

@group(0) @binding(0) var<uniform> params: RenderParams;
@group(0) @binding(1) var<storage, read> isect_range_from_tile: array<vec2<u32>>;
@group(0) @binding(2) var<storage, read> gaussian_from_isect: array<u32>;
@group(0) @binding(3) var<storage, read> splats: array<Splat>;
@group(0) @binding(4) var<storage, read> rgb_from_gaussian: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> features: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> rgbd_from_pixel: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> t_from_pixel: array<f32>;
@group(0) @binding(8) var<storage, read_write> last_isect_from_pixel: array<u32>;
@group(0) @binding(9) var<storage, read_write> count_from_pixel: array<u32>;
@group(0) @binding(10) var<storage, read_write> features_from_pixel: array<vec4<f32>>;
@group(0) @binding(11) var<storage, read_write> touched_from_gaussian: array<atomic<u32>>;

var<workgroup> batch_xy_opacity_depth: array<vec4<f32>, BATCH>;
var<workgroup> batch_conic_gaussian: array<vec4<f32>, BATCH>;
var<workgroup> batch_touched: array<atomic<u32>, BATCH>;
var<workgroup> tile_range: vec2<u32>;
var<workgroup> done_count: atomic<u32>;
var<workgroup> all_done: u32;

@compute @workgroup_size(BATCH)
fn main(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>{{SUBGROUP_ARGS}}) {
    let lid3 = vec2<u32>(lid % TILE, lid / TILE);
    let tile = wid.x + wid.y * params.tiles_x;
    let n = wid.x * TILE + lid3.x;
    let m = wid.y * TILE + lid3.y;
    let inside = n < params.out_width && m < params.out_height;
    let px = vec2<f32>(f32(params.offset_x + n * params.stride) + 0.5,
                       f32(params.offset_y + m * params.stride) + 0.5);
    if (lid == 0u) {
        tile_range = isect_range_from_tile[tile];
        atomicStore(&done_count, 0u);
    }
    let range = workgroupUniformLoad(&tile_range);
    var done = !inside;
    if (done) {
        atomicAdd(&done_count, 1u);
    }

    var t = 1.0;
    var rgb = vec3<f32>(0.0);
    var depth = 0.0;
    // One named accumulator per vec4 (host-generated): registers, never an indexed array
    // the compiler might spill to local memory.
{{FEAT_DECL}}
    var count = 0u;
    var last = 0u;
    let total = range.y - range.x;
    let batches = (total + BATCH - 1u) / BATCH;
    for (var b = 0u; b < batches; b++) {
        workgroupBarrier();
        if (lid == 0u) {
            all_done = atomicLoad(&done_count);
        }
        if (workgroupUniformLoad(&all_done) == BATCH) {
            break;
        }
        let start = range.x + b * BATCH;
        let n_batch = min(BATCH, range.y - start);
        if (lid < n_batch) {
            let g = gaussian_from_isect[start + lid];
            let s = splats[g];
            batch_xy_opacity_depth[lid] = staged_xy_opacity_depth(s);
            batch_conic_gaussian[lid] = staged_conic_gaussian(s, g);
        }
        if (params.count_touched != 0u) {
            atomicStore(&batch_touched[lid], 0u);
        }
        workgroupBarrier();
{{ENTRY_LOOP_OPEN}}
{{SPLAT_ALPHA}}
            if (alpha == 0.0) {
                continue;
            }
            let next_t = t * (1.0 - alpha);
            if (next_t < T_MIN) {
                done = true;
                atomicAdd(&done_count, 1u);
                {{STOP}}
            }
            let w = alpha * t;
            let g = bitcast<u32>(cg.w);
            rgb += w * {{ENTRY_RGB}};
            depth += w * xo.w;
{{FEAT_ACCUM}}
            t = next_t;
            count += 1u;
            last = start + j + 1u;
            if (params.count_touched != 0u) {
                atomicAdd(&batch_touched[j], 1u);
            }
{{ENTRY_LOOP_CLOSE}}
        if (params.count_touched != 0u) {
            workgroupBarrier();
            if (lid < n_batch) {
                let hits = atomicLoad(&batch_touched[lid]);
                if (hits > 0u) {
                    atomicAdd(&touched_from_gaussian[bitcast<u32>(batch_conic_gaussian[lid].w)], hits);
                }
            }
        }
    }
    if (inside) {
        let pix = m * params.out_width + n;
        rgbd_from_pixel[pix] = vec4<f32>(rgb + t * params.background.xyz, depth);
        t_from_pixel[pix] = t;
        last_isect_from_pixel[pix] = last;
        count_from_pixel[pix] = count;
{{FEAT_STORE}}
    }
}
