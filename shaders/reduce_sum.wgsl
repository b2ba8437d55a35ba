// Sums `count` loss partials into loss_history[slot] (or adds to it when `accumulate`), in one
// workgroup and a fixed order: thread i sums partials i, i+WORKGROUP_SIZE, … sequentially, then a tree.
// No float atomics, so the sum is bit-identical run to run on one device.
// Reference: crates/xgs-raster/src/reference/reduce_sum.rs.

@group(0) @binding(0) var<uniform> rp: ReduceParams;
@group(0) @binding(1) var<storage, read> loss_partial_from_workgroup: array<f32>;
@group(0) @binding(2) var<storage, read_write> loss_history: array<f32>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(local_invocation_index) lid: u32) {
    var acc = 0.0;
    for (var i = lid; i < rp.count; i += WORKGROUP_SIZE) {
        acc += loss_partial_from_workgroup[i];
    }
    let sum = workgroup_tree_sum(lid, acc);
    if (lid == 0u) {
        var total = sum;
        if (rp.accumulate != 0u) {
            total += loss_history[rp.slot];
        }
        loss_history[rp.slot] = total;
    }
}
