// The image pyramids of dense RGB-D odometry. Level 0 comes from the render at the reference
// pose (intensity, surface depth where the render is opaque) and from the observed frame
// (intensity, sensor depth); each coarser level halves both sides. Levels are concatenated in
// one buffer per image, `op.offset` pixels in. Intensity is Rec. 601 luma of linear-in-[0, 1]
// colour: one channel keeps the Jacobians 6-wide per pixel and the reduction small. An
// observed pixel with a negative colour holds no observation (an undistorted frame's border):
// its intensity is ODOMETRY_UNOBSERVED and its depth 0 on every level, and no gradient reads
// across it.
// Reference: crates/xgs-raster/src/reference/odometry_pyramid.rs.

@group(0) @binding(0) var<uniform> op: OdometryParams;
// The render at the reference pose: (r, g, b, Σ wᵢ zᵢ) and transmittance, per pixel.
@group(0) @binding(1) var<storage, read> rgbd_from_pixel: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> t_from_pixel: array<f32>;
// The observed frame: exposure-corrected (r, g, b) and depth (≤ 0: none); r < 0: unobserved.
@group(0) @binding(3) var<storage, read> observed_rgbd_from_pixel: array<vec4<f32>>;
// (intensity, depth; 0 = none) of every level; observed intensity < 0: unobserved.
@group(0) @binding(4) var<storage, read_write> reference_from_pixel: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read_write> observed_from_pixel: array<vec2<f32>>;
// Central-difference intensity gradient (per level pixel) of the observed pyramid.
@group(0) @binding(6) var<storage, read_write> observed_gradient_from_pixel: array<vec2<f32>>;

fn luma(c: vec3<f32>) -> f32 {
    return dot(c, vec3<f32>(0.299, 0.587, 0.114));
}

fn level_pixel(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return workgroup_index(wid, nwg) * WORKGROUP_SIZE + lid;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn base(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let p = level_pixel(wid, nwg, lid);
    if (p >= op.width * op.height) {
        return;
    }
    let r = rgbd_from_pixel[p];
    let alpha = 1.0 - t_from_pixel[p];
    var z = 0.0;
    // Only nearly opaque pixels have a surface to align. The depth is the render's Σ wᵢ zᵢ,
    // not divided by alpha: that is what the mapping loss fits to the sensor's depth, so it is
    // where a sensor sees the map's surface (divided, a pixel at alpha 0.97 lies 3 % too far).
    if (alpha > op.alpha_threshold && r.w > 0.0) {
        z = r.w;
    }
    reference_from_pixel[p] = vec2<f32>(luma(r.xyz), z);
    let o = observed_rgbd_from_pixel[p];
    if (o.x < 0.0) {
        observed_from_pixel[p] = vec2<f32>(ODOMETRY_UNOBSERVED, 0.0);
        return;
    }
    // `!(z > 0)` also catches NaN.
    let zo = select(0.0, o.w, o.w > 0.0);
    observed_from_pixel[p] = vec2<f32>(luma(o.xyz), zo);
}

// Mean intensity of the 2×2 block (unobserved if any of it is); mean of the depths within
// `depth_merge` of the block's nearest, so a block on a depth edge keeps the front surface
// instead of inventing one between.
fn merge(a: vec2<f32>, b: vec2<f32>, c: vec2<f32>, d: vec2<f32>) -> vec2<f32> {
    let seen = a.x >= 0.0 && b.x >= 0.0 && c.x >= 0.0 && d.x >= 0.0;
    let i = select(ODOMETRY_UNOBSERVED, 0.25 * (a.x + b.x + c.x + d.x), seen);
    let zs = vec4<f32>(a.y, b.y, c.y, d.y);
    var zmin = 1e30;
    for (var k = 0; k < 4; k++) {
        if (zs[k] > 0.0) {
            zmin = min(zmin, zs[k]);
        }
    }
    var sum = 0.0;
    var n = 0.0;
    for (var k = 0; k < 4; k++) {
        if (zs[k] > 0.0 && zs[k] <= zmin * (1.0 + op.depth_merge)) {
            sum += zs[k];
            n += 1.0;
        }
    }
    return vec2<f32>(i, select(0.0, sum / n, n > 0.0));
}

// Indices of level pixel `p`'s 2×2 block in the finer level: (x, y), (x+1, y), (x, y+1),
// (x+1, y+1).
fn source_block(p: u32) -> vec4<u32> {
    let i = op.src_offset + 2u * (p / op.width) * op.src_width + 2u * (p % op.width);
    return vec4<u32>(i, i + 1u, i + op.src_width, i + op.src_width + 1u);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn downsample_reference(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                        @builtin(local_invocation_index) lid: u32) {
    let p = level_pixel(wid, nwg, lid);
    if (p >= op.width * op.height) {
        return;
    }
    let q = source_block(p);
    reference_from_pixel[op.offset + p] = merge(reference_from_pixel[q.x], reference_from_pixel[q.y],
                                                reference_from_pixel[q.z], reference_from_pixel[q.w]);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn downsample_observed(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                       @builtin(local_invocation_index) lid: u32) {
    let p = level_pixel(wid, nwg, lid);
    if (p >= op.width * op.height) {
        return;
    }
    let q = source_block(p);
    observed_from_pixel[op.offset + p] = merge(observed_from_pixel[q.x], observed_from_pixel[q.y],
                                               observed_from_pixel[q.z], observed_from_pixel[q.w]);
}

fn intensity(x: u32, y: u32) -> f32 {
    return observed_from_pixel[op.offset + y * op.width + x].x;
}

fn seen(x: u32, y: u32) -> bool {
    return intensity(x, y) >= 0.0;
}

// Central differences inside, one-sided at the borders and beside unobserved pixels, 0 at an
// unobserved pixel (per level pixel).
@compute @workgroup_size(WORKGROUP_SIZE)
fn gradients(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
             @builtin(local_invocation_index) lid: u32) {
    let p = level_pixel(wid, nwg, lid);
    if (p >= op.width * op.height) {
        return;
    }
    let x = p % op.width;
    let y = p / op.width;
    if (!seen(x, y)) {
        observed_gradient_from_pixel[op.offset + p] = vec2<f32>(0.0);
        return;
    }
    let x0 = select(x, x - 1u, x > 0u && seen(max(x, 1u) - 1u, y));
    let x1 = select(x, x + 1u, x + 1u < op.width && seen(min(x + 1u, op.width - 1u), y));
    let y0 = select(y, y - 1u, y > 0u && seen(x, max(y, 1u) - 1u));
    let y1 = select(y, y + 1u, y + 1u < op.height && seen(x, min(y + 1u, op.height - 1u)));
    let gx = select(0.0, (intensity(x1, y) - intensity(x0, y)) / f32(x1 - x0), x1 > x0);
    let gy = select(0.0, (intensity(x, y1) - intensity(x, y0)) / f32(y1 - y0), y1 > y0);
    observed_gradient_from_pixel[op.offset + p] = vec2<f32>(gx, gy);
}
