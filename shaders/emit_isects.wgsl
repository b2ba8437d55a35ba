// Tile intersections, in depth order: `count_isects` writes how many tiles each depth-sorted
// Gaussian covers (prefix-summed next into `isect_offset_from_sorted`), and `emit` writes one
// (tile, Gaussian) pair per covered tile at those offsets. A stable sort by tile then keeps
// depth order inside each tile. Reference: crates/xgs-raster/src/reference/emit_isects.rs.

@group(0) @binding(0) var<uniform> params: RenderParams;
@group(0) @binding(1) var<storage, read> splats: array<Splat>;
@group(0) @binding(2) var<storage, read> gaussian_from_sorted: array<u32>;
@group(0) @binding(3) var<storage, read_write> isect_offset_from_sorted: array<u32>;
@group(0) @binding(4) var<storage, read_write> tile_from_isect: array<u32>;
@group(0) @binding(5) var<storage, read_write> gaussian_from_isect: array<u32>;

fn rect_area(r: vec4<u32>) -> u32 {
    if (r.x > r.z || r.y > r.w) {
        return 0u;
    }
    return (r.z - r.x + 1u) * (r.w - r.y + 1u);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn count_isects(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (k >= params.num_gaussians) {
        return;
    }
    isect_offset_from_sorted[k] = rect_area(splats[gaussian_from_sorted[k]].tile_rect);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn emit(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (k >= params.num_gaussians) {
        return;
    }
    let g = gaussian_from_sorted[k];
    let r = splats[g].tile_rect;
    if (rect_area(r) == 0u) {
        return;
    }
    var i = isect_offset_from_sorted[k];
    for (var ty = r.y; ty <= r.w; ty++) {
        for (var tx = r.x; tx <= r.z; tx++) {
            // Past capacity (a GPU-driven render whose buffers are too small) intersections of
            // the farthest Gaussians are dropped; the caller sees it in the count and grows.
            if (i < params.isect_capacity) {
                tile_from_isect[i] = ty * params.tiles_x + tx;
                gaussian_from_isect[i] = g;
            }
            i++;
        }
    }
}
