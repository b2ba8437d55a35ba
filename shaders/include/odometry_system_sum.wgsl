// No kernel: the text odometry_system.wgsl and odometry_solve.wgsl splice in at
// `SYSTEM_SUM` (crates/xgs-raster/src/kernels/odometry_system.rs, `with_system_sum`). Not in
// the prelude: its workgroup array would then be declared in every kernel, and a driver may
// size a kernel's shared-memory carve-out by what its module declares.
var<workgroup> system_scratch: array<f32, ODOMETRY_SCRATCH_LEN>;

// Σ of every invocation's normal-equation system `acc` over a workgroup of
// ODOMETRY_WORKGROUP_SIZE invocations, `lid` the local index, by a tree in a fixed order (the
// same order in the per-workgroup partials and in the solver's sum of them, so a system is
// bit-identical run to run). The sum lands in system_scratch[0 .. ODOMETRY_SYSTEM_LEN]; call
// from uniform control flow (it holds barriers).
fn workgroup_system_sum(lid: u32, acc: ptr<function, array<f32, ODOMETRY_SYSTEM_LEN>>) {
    let base = lid * ODOMETRY_SYSTEM_LEN;
    for (var k = 0u; k < ODOMETRY_SYSTEM_LEN; k++) {
        system_scratch[base + k] = (*acc)[k];
    }
    workgroupBarrier();
    for (var s = ODOMETRY_WORKGROUP_SIZE / 2u; s > 0u; s >>= 1u) {
        if (lid < s) {
            let other = (lid + s) * ODOMETRY_SYSTEM_LEN;
            for (var k = 0u; k < ODOMETRY_SYSTEM_LEN; k++) {
                system_scratch[base + k] += system_scratch[other + k];
            }
        }
        workgroupBarrier();
    }
}
