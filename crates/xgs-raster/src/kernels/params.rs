//! The camera and render options as the kernels read them, checked on the way.

use super::buffers::storage;
use super::gaussians::GpuGaussians;
use super::layout::{CameraPose, RenderParams};
use crate::gpu::{GpuContext, GpuError};
use crate::scene::{Camera, RenderOptions};

/// Output tile side of a full render on a GPU (gsplat's 16×16).
pub const GPU_TILE: u32 = 16;
/// Output tile side of a full render on a CPU adapter (lavapipe). Every thread of a tile walks
/// the tile's whole Gaussian list, and on a CPU each of those steps costs what its loads cost
/// per lane (no shared-memory broadcast), so a smaller tile — shorter lists — pays more than
/// the extra intersections and sorting cost: measured on the demo map (llvmpipe, 96×72,
/// 9.3k Gaussians) the forward + backward takes 400 ms with 16×16 tiles, 185 ms with 8×8 and
/// 145 ms with 4×4, whose intersection sort then costs as much as the rasterizer (so 8).
pub const CPU_TILE: u32 = 8;

/// The full render's tile side for `gpu`'s adapter: [`CPU_TILE`] on CPU adapters, else
/// [`GPU_TILE`].
pub fn full_tile_size(gpu: &GpuContext) -> u32 {
    if gpu.is_cpu() { CPU_TILE } else { GPU_TILE }
}

/// Output tile side for a grid stride, given the full render's side `full`: `full` for a full
/// render; smaller for grids, so that a tile still covers a small image region and its Gaussian
/// list stays short (a 16×16-sample tile of stride 8 would span 128×128 pixels and serialise
/// most of the work).
pub fn tile_size(stride: u32, full: u32) -> u32 {
    match stride {
        0 | 1 => full,
        2 => full.min(8),
        _ => full.min(4),
    }
}

/// The camera's pose as the kernels read it.
pub fn camera_pose(cam: &Camera) -> CameraPose {
    let r = &cam.rotation;
    let t = &cam.translation;
    let c = cam.center();
    CameraPose {
        view: [
            [r[0][0], r[1][0], r[2][0], 0.0],
            [r[0][1], r[1][1], r[2][1], 0.0],
            [r[0][2], r[1][2], r[2][2], 0.0],
            [t[0], t[1], t[2], 1.0],
        ],
        center: [c[0], c[1], c[2], 0.0],
    }
}

/// A GPU buffer holding a [`CameraPose`], for renders whose pose kernels update on the GPU.
pub fn pose_buffer(gpu: &GpuContext, cam: &Camera) -> wgpu::Buffer {
    let b = storage(gpu, "camera pose", std::mem::size_of::<CameraPose>() as u64);
    gpu.queue
        .write_buffer(&b, 0, bytemuck::bytes_of(&camera_pose(cam)));
    b
}

/// The camera and options as the kernels' uniform.
pub fn render_params(
    cam: &Camera,
    opts: &RenderOptions,
    g: &GpuGaussians,
    full_tile: u32,
) -> Result<RenderParams, GpuError> {
    let ok = |x: f32| x.is_finite();
    if cam.width == 0 || cam.height == 0 {
        return Err(GpuError::Input(format!(
            "camera size {}×{}",
            cam.width, cam.height
        )));
    }
    if !(ok(cam.fx) && ok(cam.fy) && cam.fx > 0.0 && cam.fy > 0.0 && ok(cam.cx) && ok(cam.cy)) {
        return Err(GpuError::Input(format!(
            "bad intrinsics fx {} fy {} cx {} cy {}",
            cam.fx, cam.fy, cam.cx, cam.cy
        )));
    }
    if !(cam.near > 0.0 && cam.far > cam.near) {
        return Err(GpuError::Input(format!(
            "bad near/far {} / {}",
            cam.near, cam.far
        )));
    }
    if opts.stride == 0 || opts.offset[0] >= opts.stride || opts.offset[1] >= opts.stride {
        return Err(GpuError::Input(format!(
            "grid stride {} with offset {:?}",
            opts.stride, opts.offset
        )));
    }
    let r = &cam.rotation;
    let t = &cam.translation;
    if r.iter().flatten().chain(t).any(|v| !v.is_finite()) {
        return Err(GpuError::Input("non-finite camera pose".into()));
    }
    let (ow, oh) = opts.output_size(cam);
    let tile = tile_size(opts.stride, full_tile);
    Ok(RenderParams {
        background: [
            opts.background[0],
            opts.background[1],
            opts.background[2],
            0.0,
        ],
        fx: cam.fx,
        fy: cam.fy,
        cx: cam.cx,
        cy: cam.cy,
        width: cam.width,
        height: cam.height,
        near: cam.near,
        far: cam.far,
        stride: opts.stride,
        offset_x: opts.offset[1],
        offset_y: opts.offset[0],
        out_width: ow,
        out_height: oh,
        tiles_x: ow.div_ceil(tile),
        tiles_y: oh.div_ceil(tile),
        tile_size: tile,
        num_gaussians: g.len,
        sh_degree: g.sh_degree,
        feature_vec4s: g.feature_vec4s(),
        count_touched: opts.count_touched as u32,
        ..Default::default()
    })
}
