// Stable LSD radix sort of (u32 key, u32 value) pairs, 4 bits per pass. Per pass: `histogram`
// counts each block's digits, the prefix sum turns the digit-major counts into output offsets,
// and `scatter` moves every pair to offset + its stable rank inside the block.
// Ranks come from one workgroup scan over packed 16-bit counters (16 digits in 8 words), so no
// subgroup operations are needed. Reference: crates/xgs-raster/src/reference/radix_sort.rs.

@group(0) @binding(0) var<uniform> sp: SortParams;
@group(0) @binding(1) var<storage, read> keys_in: array<u32>;
@group(0) @binding(2) var<storage, read> values_in: array<u32>;
@group(0) @binding(3) var<storage, read_write> digit_offsets: array<u32>;
@group(0) @binding(4) var<storage, read_write> keys_out: array<u32>;
@group(0) @binding(5) var<storage, read_write> values_out: array<u32>;
@group(0) @binding(6) var<storage, read> dynamic_count: array<u32>;

const BLOCK: u32 = 1024u;
var<workgroup> hist: array<atomic<u32>, 16>;
var<workgroup> lo_words: array<vec4<u32>, 256>;
var<workgroup> hi_words: array<vec4<u32>, 256>;
var<workgroup> block_offsets: array<u32, 16>;

fn element_count() -> u32 {
    if (sp.dynamic != 0u) {
        return min(sp.count, dynamic_count[0]);
    }
    return sp.count;
}

fn digit_of(key: u32) -> u32 {
    return (key >> sp.shift) & 15u;
}

@compute @workgroup_size(256)
fn histogram(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>,
             @builtin(num_workgroups) nwg: vec3<u32>) {
    let block = workgroup_index(wid, nwg);
    if (block >= sp.num_blocks) {
        return;
    }
    if (lid < 16u) {
        atomicStore(&hist[lid], 0u);
    }
    workgroupBarrier();
    let count = element_count();
    for (var k = 0u; k < 4u; k++) {
        let i = block * BLOCK + k * 256u + lid;
        if (i < count) {
            atomicAdd(&hist[digit_of(keys_in[i])], 1u);
        }
    }
    workgroupBarrier();
    if (lid < 16u) {
        digit_offsets[lid * sp.num_blocks + block] = atomicLoad(&hist[lid]);
    }
}

// Counter of digit d inside the packed (lo, hi) words: word d/2, half d%2.
fn counter(lo: vec4<u32>, hi: vec4<u32>, d: u32) -> u32 {
    let w = select(lo, hi, d >= 8u)[(d >> 1u) & 3u];
    return (w >> ((d & 1u) * 16u)) & 0xffffu;
}

fn one_hot(d: u32, upper: bool) -> vec4<u32> {
    let lane = vec4<u32>(0u, 1u, 2u, 3u) == vec4<u32>((d >> 1u) & 3u);
    let hit = select(vec4<u32>(0u), vec4<u32>(1u << ((d & 1u) * 16u)), lane);
    return select(vec4<u32>(0u), hit, (d >= 8u) == upper);
}

@compute @workgroup_size(256)
fn scatter(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>,
           @builtin(num_workgroups) nwg: vec3<u32>) {
    let block = workgroup_index(wid, nwg);
    if (block >= sp.num_blocks) {
        return;
    }
    if (lid < 16u) {
        block_offsets[lid] = digit_offsets[lid * sp.num_blocks + block];
    }
    // Each thread owns 4 consecutive pairs, so thread order is input order (stability).
    let base = block * BLOCK + lid * 4u;
    let count = element_count();
    var keys: vec4<u32>;
    var rank_in_thread: vec4<u32>;
    var lo = vec4<u32>(0u);
    var hi = vec4<u32>(0u);
    for (var k = 0u; k < 4u; k++) {
        if (base + k < count) {
            let key = keys_in[base + k];
            let d = digit_of(key);
            keys[k] = key;
            rank_in_thread[k] = counter(lo, hi, d);
            lo += one_hot(d, false);
            hi += one_hot(d, true);
        }
    }
    lo_words[lid] = lo;
    hi_words[lid] = hi;
    workgroupBarrier();
    for (var off = 1u; off < 256u; off <<= 1u) {
        var tl = vec4<u32>(0u);
        var th = vec4<u32>(0u);
        if (lid >= off) {
            tl = lo_words[lid - off];
            th = hi_words[lid - off];
        }
        workgroupBarrier();
        lo_words[lid] += tl;
        hi_words[lid] += th;
        workgroupBarrier();
    }
    let before_lo = lo_words[lid] - lo;
    let before_hi = hi_words[lid] - hi;
    for (var k = 0u; k < 4u; k++) {
        if (base + k < count) {
            let d = digit_of(keys[k]);
            let dst = block_offsets[d] + counter(before_lo, before_hi, d) + rank_in_thread[k];
            keys_out[dst] = keys[k];
            values_out[dst] = values_in[base + k];
        }
    }
}
