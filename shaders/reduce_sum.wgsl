// Sums `count` loss partials into loss_history[slot] (or adds to it when `accumulate`), in one
// workgroup and a fixed order: thread i sums partials i, i+256, … sequentially, then a tree.
// No float atomics, so the sum is bit-identical run to run on one device.
// Reference: crates/xgs-raster/src/reference/reduce_sum.rs.

@group(0) @binding(0) var<uniform> rp: ReduceParams;
@group(0) @binding(1) var<storage, read> loss_partial_from_workgroup: array<f32>;
@group(0) @binding(2) var<storage, read_write> loss_history: array<f32>;

var<workgroup> partial: array<f32, 256>;

@compute @workgroup_size(256)
fn main(@builtin(local_invocation_index) lid: u32) {
    var acc = 0.0;
    for (var i = lid; i < rp.count; i += 256u) {
        acc += loss_partial_from_workgroup[i];
    }
    partial[lid] = acc;
    workgroupBarrier();
    for (var s = 128u; s > 0u; s >>= 1u) {
        if (lid < s) {
            partial[lid] += partial[lid + s];
        }
        workgroupBarrier();
    }
    if (lid == 0u) {
        var total = partial[0];
        if (rp.accumulate != 0u) {
            total += loss_history[rp.slot];
        }
        loss_history[rp.slot] = total;
    }
}
