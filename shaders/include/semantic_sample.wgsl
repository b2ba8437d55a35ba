// No kernel: the text that semantic_rasterize.wgsl and semantic_rasterize_backward.wgsl splice
// in at `SAMPLE`, first in `main` (crates/xgs-raster/src/kernels/semantic_rasterize.rs,
// `frozen_view`). Thread (n, m) of the sample grid returns past the grid's edge, else takes
// `sample` (its index in the compact out_height × out_width outputs) and the pixel (u, v) it
// samples, which may lie outside the image (the kernels decide what that means).
    let n = gid.x;
    let m = gid.y;
    if (n >= params.out_width || m >= params.out_height) {
        return;
    }
    let sample = m * params.out_width + n;
    let u = params.offset_y + m * params.stride;
    let v = params.offset_x + n * params.stride;
