// RGB-D L1 loss: one thread per pixel writes dL/d(r, g, b, depth) into v_rgbd_from_pixel
// (overwriting it), 0 into v_alpha_from_pixel, and each workgroup's loss into
// loss_partial_from_workgroup (a fixed-order tree sum; no float atomics, so the result is
// bit-identical run to run). `reduce_sum` adds the partials into the loss history.
// Depth mask: target depth > 0 and finite, rendered alpha (1 − T) > alpha_threshold; the masks
// are not differentiated, |x| has gradient 0 at 0. Reference: crates/xgs-raster/src/reference/loss_rgbd.rs.

@group(0) @binding(0) var<uniform> lp: LossParams;
@group(0) @binding(1) var<storage, read> rgbd_from_pixel: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> t_from_pixel: array<f32>;
@group(0) @binding(3) var<storage, read> target_rgbd_from_pixel: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> weight_from_pixel: array<f32>;
@group(0) @binding(5) var<storage, read_write> v_rgbd_from_pixel: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> v_alpha_from_pixel: array<f32>;
@group(0) @binding(7) var<storage, read_write> loss_partial_from_workgroup: array<f32>;

const USE_WEIGHT: u32 = 1u;
const RGB_USES_DEPTH_MASK: u32 = 2u;
const F32_MAX: f32 = 3.40282347e38;

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>,
        @builtin(num_workgroups) nwg: vec3<u32>) {
    let group = workgroup_index(wid, nwg);
    let pix = group * WORKGROUP_SIZE + lid;
    var loss = 0.0;
    if (pix < lp.pixels) {
        let r = rgbd_from_pixel[pix];
        let t = target_rgbd_from_pixel[pix];
        let alpha = 1.0 - t_from_pixel[pix];
        var w = 1.0;
        if ((lp.flags & USE_WEIGHT) != 0u) {
            w = weight_from_pixel[pix];
        }
        let depth_ok = t.w > 0.0 && t.w <= F32_MAX && alpha > lp.alpha_threshold;
        let mask_d = select(0.0, 1.0, depth_ok);
        var mask_rgb = 1.0;
        if ((lp.flags & RGB_USES_DEPTH_MASK) != 0u) {
            mask_rgb = mask_d;
        }
        let d = r - t;
        // sign() is 0 at 0: the subgradient the reference uses.
        let k_rgb = lp.scale_a * w * mask_rgb;
        let k_d = lp.scale_b * w * mask_d;
        var v = vec4<f32>(k_rgb * sign(d.xyz), k_d * sign(d.w));
        if (mask_d == 0.0) {
            // Keeps a NaN/inf difference at an invalid depth out of the loss.
            v.w = 0.0;
        } else {
            loss = k_d * abs(d.w);
        }
        if (mask_rgb != 0.0) {
            loss += k_rgb * (abs(d.x) + abs(d.y) + abs(d.z));
        } else {
            v = vec4<f32>(0.0, 0.0, 0.0, v.w);
        }
        v_rgbd_from_pixel[pix] = v;
        v_alpha_from_pixel[pix] = 0.0;
    }
    let total = workgroup_tree_sum(lid, loss);
    if (lid == 0u) {
        loss_partial_from_workgroup[group] = total;
    }
}
