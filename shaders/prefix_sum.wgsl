// Exclusive prefix sum of u32, in place, over any count: each workgroup scans a block of 1024
// values and leaves the block's total in `block_sums`; the host scans those recursively and
// `add_block_offsets` adds them back. Reference: crates/xgs-raster/src/reference/prefix_sum.rs.

@group(0) @binding(0) var<uniform> sp: SortParams;
@group(0) @binding(1) var<storage, read_write> data: array<u32>;
@group(0) @binding(2) var<storage, read_write> block_sums: array<u32>;

const BLOCK: u32 = 1024u;
var<workgroup> partial: array<u32, 256>;

@compute @workgroup_size(256)
fn scan_blocks(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>,
               @builtin(num_workgroups) nwg: vec3<u32>) {
    let block = workgroup_index(wid, nwg);
    if (block >= sp.num_blocks) {
        return;
    }
    let base = block * BLOCK + lid * 4u;
    var v = vec4<u32>(0u);
    for (var k = 0u; k < 4u; k++) {
        if (base + k < sp.count) {
            v[k] = data[base + k];
        }
    }
    let s = vec4<u32>(v.x, v.x + v.y, v.x + v.y + v.z, v.x + v.y + v.z + v.w);
    partial[lid] = s.w;
    workgroupBarrier();
    for (var off = 1u; off < 256u; off <<= 1u) {
        var t = 0u;
        if (lid >= off) {
            t = partial[lid - off];
        }
        workgroupBarrier();
        partial[lid] += t;
        workgroupBarrier();
    }
    let before = partial[lid] - s.w;
    let excl = vec4<u32>(before, before + s.x, before + s.y, before + s.z);
    for (var k = 0u; k < 4u; k++) {
        if (base + k < sp.count) {
            data[base + k] = excl[k];
        }
    }
    if (lid == 255u) {
        block_sums[block] = partial[255];
    }
}

@compute @workgroup_size(256)
fn add_block_offsets(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>,
                     @builtin(num_workgroups) nwg: vec3<u32>) {
    let block = workgroup_index(wid, nwg);
    if (block >= sp.num_blocks) {
        return;
    }
    let add = block_sums[block];
    let base = block * BLOCK + lid * 4u;
    for (var k = 0u; k < 4u; k++) {
        if (base + k < sp.count) {
            data[base + k] += add;
        }
    }
}
