// Densification statistics (3DGS's `add_densification_stats`), after a mapping backward: every
// Gaussian the last render did not cull adds the norm of its screen-space mean gradient, in
// NDC units (the pixel gradient times half the image size, so one threshold serves every
// resolution), and one view, into stats_from_gaussian. The mapper densifies where the mean
// over views is large. Reference: crates/xgs-raster/src/reference/densify_stats.rs.

@group(0) @binding(0) var<uniform> params: DensifyStatsParams;
@group(0) @binding(1) var<storage, read> splats: array<Splat>;
// dL/d(splat) as the rasterizer's backward leaves it: 8 floats per Gaussian, (x, y) first.
@group(0) @binding(2) var<storage, read> v_splat_from_gaussian: array<f32>;
// (Σ ‖dL/d xy_ndc‖, views) per Gaussian.
@group(0) @binding(3) var<storage, read_write> stats_from_gaussian: array<vec2<f32>>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (i >= params.count) {
        return;
    }
    let r = splats[i].tile_rect;
    if (r.x > r.z || r.y > r.w) {
        return;
    }
    let g = vec2<f32>(v_splat_from_gaussian[i * 8u], v_splat_from_gaussian[i * 8u + 1u]) * vec2<f32>(params.half_width, params.half_height);
    stats_from_gaussian[i] += vec2<f32>(length(g), 1.0);
}
