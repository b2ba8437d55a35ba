// No kernel: the text that semantic_rasterize.wgsl and semantic_rasterize_backward.wgsl splice
// in at `WALK` (crates/xgs-raster/src/kernels/semantic_rasterize.rs, `frozen_view`). Sample
// (u, v) walks its tile's depth-ordered list up to the pixel's last contributor with the
// rasterizer's alpha rule; `BODY` is each kernel's use of Gaussian `g`'s blend weight
// `w` = α·T, before T is updated. It reads the kernels' bindings (params, isect_range_from_tile,
// gaussian_from_isect, splats, last_isect_from_pixel), so it is no prelude function.
    let tile = (v / params.tile_size) + (u / params.tile_size) * params.tiles_x;
    let start = isect_range_from_tile[tile].x;
    let last = last_isect_from_pixel[u * params.width + v];
    let px = vec2<f32>(f32(v) + 0.5, f32(u) + 0.5);
    var t = 1.0;
    for (var i = start; i < last; i++) {
        let g = gaussian_from_isect[i];
        let s = splats[g];
{{SPLAT_ALPHA}}
        if (alpha == 0.0) {
            continue;
        }
        let w = alpha * t;
{{BODY}}
        t = t * (1.0 - alpha);
    }
