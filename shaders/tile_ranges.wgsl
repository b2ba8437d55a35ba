// Start and end of each tile's run in the tile-sorted intersection list (ranges start cleared
// to empty). Reference: crates/xgs-raster/src/reference/tile_ranges.rs.

@group(0) @binding(0) var<uniform> sp: SortParams;
@group(0) @binding(1) var<storage, read> tile_from_isect: array<u32>;
@group(0) @binding(2) var<storage, read_write> isect_range_from_tile: array<vec2<u32>>;
@group(0) @binding(3) var<storage, read> dynamic_count: array<u32>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    var count = sp.count;
    if (sp.dynamic != 0u) {
        count = min(count, dynamic_count[0]);
    }
    if (i >= count) {
        return;
    }
    let t = tile_from_isect[i];
    if (i == 0u || tile_from_isect[i - 1u] != t) {
        isect_range_from_tile[t].x = i;
    }
    if (i + 1u == count || tile_from_isect[i + 1u] != t) {
        isect_range_from_tile[t].y = i + 1u;
    }
}
