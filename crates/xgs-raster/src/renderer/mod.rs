//! The forward pipeline: project → depth sort → emit tile intersections → tile sort → tile
//! ranges → rasterize; and its backward: rasterize backward → project backward → pose reduce.
//! Buffers live on the GPU across renders and only grow.
//!
//! Exact mode (the default) reads back one value per render: the intersection count (4 bytes)
//! after the first half, to size the intersection buffers and the tile sort exactly. GPU-driven
//! mode ([`Renderer::set_gpu_driven`]) skips even that: buffers are sized for a capacity and
//! the kernels read the count on the GPU. Everything per Gaussian stays on the GPU.
//!
//! The files: `forward`, `backward`, `readback` (what the last render left). What is uploaded
//! and its gradients (`kernels::gaussians`) and the camera and options as the kernels' uniforms
//! (`kernels::params`) sit below, beside the kernels that read them, so that `kernels` never
//! reaches up into the renderer.

mod backward;
mod forward;
mod readback;

use crate::arena::UniformArena;
use crate::gpu::GpuContext;
use crate::kernels::buffers::storage;
use crate::kernels::emit_isects::EmitIsects;
use crate::kernels::layout::{CameraPose, RenderParams, Splat};
use crate::kernels::params::full_tile_size;
use crate::kernels::prefix_sum::PrefixSum;
use crate::kernels::project::Project;
use crate::kernels::project_backward::ProjectBackward;
use crate::kernels::radix_sort::{RadixSort, SortScratch};
use crate::kernels::rasterize::{Rasterize, Staging};
use crate::kernels::rasterize_backward::{Accumulation, RasterizeBackward};
use crate::kernels::tile_ranges::TileRanges;

/// A grow-only storage buffer.
struct Grow {
    label: &'static str,
    elem: u64,
    cap: u64,
    buf: Option<wgpu::Buffer>,
}

impl Grow {
    const fn new(label: &'static str, elem: u64) -> Self {
        Grow {
            label,
            elem,
            cap: 0,
            buf: None,
        }
    }
    fn ensure(&mut self, gpu: &GpuContext, count: u64) -> &wgpu::Buffer {
        if self.buf.is_none() || self.cap < count {
            // Grow with headroom so a slowly growing map does not reallocate every frame.
            self.cap = (count + count / 2).max(256);
            if let Some(old) = &self.buf {
                gpu.forget_bind_groups(&[old]);
            }
            self.buf = Some(storage(gpu, self.label, self.cap * self.elem));
        }
        self.buf.as_ref().expect("allocated above")
    }
    fn get(&self) -> &wgpu::Buffer {
        self.buf.as_ref().expect("ensured before use")
    }
}

/// Both halves of a sort's ping-pong pair, as `RadixSort::plan` takes them.
fn ping_pong(pair: &[Grow; 2]) -> [&wgpu::Buffer; 2] {
    [pair[0].get(), pair[1].get()]
}

/// The last render's per-pixel outputs and pixel gradients, for loss kernels that read and
/// write them in place.
pub(crate) struct PixelBuffers<'a> {
    pub rgbd: &'a wgpu::Buffer,
    pub t: &'a wgpu::Buffer,
    pub v_rgbd: &'a wgpu::Buffer,
    pub v_alpha: &'a wgpu::Buffer,
    pub v_features: &'a wgpu::Buffer,
}

/// What a frozen-geometry pass reuses of the last render.
pub(crate) struct FrozenParts<'a> {
    pub splats: &'a wgpu::Buffer,
    pub isect_range_from_tile: &'a wgpu::Buffer,
    pub gaussian_from_isect: &'a wgpu::Buffer,
    pub last_isect_from_pixel: &'a wgpu::Buffer,
    pub params: RenderParams,
    pub stats: RenderStats,
}

/// Statistics of the last render.
#[derive(Clone, Copy, Debug, Default)]
pub struct RenderStats {
    /// (Gaussian, tile) pairs blended: the work of the second half.
    pub intersections: u32,
    /// Output width (compact grid width for a strided render).
    pub out_width: u32,
    /// Output height.
    pub out_height: u32,
}

/// The rasterizer: its kernels' pipelines and the grow-only buffers of the last render, reused
/// from call to call. Renders take `&mut self`: make one per concurrent user and keep it.
///
/// [`crate::render`] is the safe way in. The methods here are the GPU-resident ones an
/// optimisation loop needs (`render_gpu`, then `upload_output_grads` or a loss kernel, then
/// `backward_gpu`); their order is the caller's to keep, and a backward reads whatever render ran
/// last.
pub struct Renderer {
    /// The device the renderer's buffers live on.
    pub gpu: GpuContext,
    project: Project,
    sort: RadixSort,
    prefix: PrefixSum,
    emit: EmitIsects,
    ranges: TileRanges,
    raster: Rasterize,
    raster_backward: RasterizeBackward,
    project_backward: ProjectBackward,
    arena: UniformArena,
    /// Where the last render's uniform slots end (its backward's follow).
    forward_mark: usize,
    depth_sort: SortScratch,
    tile_sort: SortScratch,
    splats: Grow,
    rgb_from_gaussian: Grow,
    depth_keys: [Grow; 2],
    gaussian_from_key: [Grow; 2],
    isect_offset_from_sorted: Grow,
    touched_from_gaussian: Grow,
    tile_from_isect: [Grow; 2],
    gaussian_from_isect: [Grow; 2],
    isect_range_from_tile: Grow,
    rgbd_from_pixel: Grow,
    t_from_pixel: Grow,
    last_isect_from_pixel: Grow,
    count_from_pixel: Grow,
    features_from_pixel: Grow,
    v_rgbd_from_pixel: Grow,
    v_alpha_from_pixel: Grow,
    v_features_from_pixel: Grow,
    v_splat_from_gaussian: Grow,
    v_rgb_from_gaussian: Grow,
    v_pose_from_workgroup: Grow,
    count_readback: wgpu::Buffer,
    /// The uniform of the last render, reused by its backward.
    last_params: RenderParams,
    /// GPU-driven mode: the intersection capacity (no count readback).
    gpu_driven: Option<u32>,
    isect_total: Option<wgpu::Buffer>,
    /// The pose of renders given a `Camera` (written per render).
    own_pose: wgpu::Buffer,
    /// The pose buffer the last render read (its backward reads the same).
    last_pose: Option<wgpu::Buffer>,
    timestamps: Option<(wgpu::QuerySet, wgpu::Buffer, wgpu::Buffer)>,
    /// Tile side of full renders (grids derive theirs from it): [`full_tile_size`].
    full_tile: u32,
    last: RenderStats,
    /// Which buffer of each ping-pong pair holds the results of the last render.
    gaussian_from_sorted_idx: usize,
    isect_idx: usize,
}

impl Renderer {
    /// A renderer whose backward accumulates gradients the fastest way `gpu` allows.
    pub fn new(gpu: &GpuContext) -> Renderer {
        Self::with_accumulation(gpu, Accumulation::for_gpu(gpu))
    }

    /// A renderer whose backward accumulates gradients in a chosen way (tests of the paths an
    /// adapter without subgroups or float atomics takes).
    pub fn with_accumulation(gpu: &GpuContext, acc: Accumulation) -> Renderer {
        Self::with_paths(gpu, acc, Staging::for_gpu(gpu))
    }

    /// A renderer with a chosen accumulation and staging strategy (tests of the paths other
    /// adapters take).
    pub fn with_paths(gpu: &GpuContext, acc: Accumulation, staging: Staging) -> Renderer {
        let timestamps = gpu.has_timestamps().then(|| {
            let qs = gpu.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("render timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count: 6,
            });
            let resolve = gpu.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamp resolve"),
                // Forward at 0, backward at 256 (resolve offsets must be 256-aligned).
                size: 512,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            let host = storage(gpu, "timestamp copy", 48);
            (qs, resolve, host)
        });
        Renderer {
            gpu: gpu.clone(),
            project: Project::new(gpu),
            sort: RadixSort::new(gpu),
            prefix: PrefixSum::new(gpu),
            emit: EmitIsects::new(gpu),
            ranges: TileRanges::new(gpu),
            raster: Rasterize::new(staging),
            raster_backward: RasterizeBackward::new(acc, staging),
            project_backward: ProjectBackward::new(gpu),
            arena: UniformArena::new(gpu, 1024),
            forward_mark: 0,
            depth_sort: SortScratch::default(),
            tile_sort: SortScratch::default(),
            splats: Grow::new("splats", std::mem::size_of::<Splat>() as u64),
            rgb_from_gaussian: Grow::new("rgb_from_gaussian", 16),
            depth_keys: [Grow::new("depth_keys_0", 4), Grow::new("depth_keys_1", 4)],
            gaussian_from_key: [
                Grow::new("gaussian_from_key_0", 4),
                Grow::new("gaussian_from_key_1", 4),
            ],
            isect_offset_from_sorted: Grow::new("isect_offset_from_sorted", 4),
            touched_from_gaussian: Grow::new("touched_from_gaussian", 4),
            tile_from_isect: [
                Grow::new("tile_from_isect_0", 4),
                Grow::new("tile_from_isect_1", 4),
            ],
            gaussian_from_isect: [
                Grow::new("gaussian_from_isect_0", 4),
                Grow::new("gaussian_from_isect_1", 4),
            ],
            isect_range_from_tile: Grow::new("isect_range_from_tile", 8),
            rgbd_from_pixel: Grow::new("rgbd_from_pixel", 16),
            t_from_pixel: Grow::new("t_from_pixel", 4),
            last_isect_from_pixel: Grow::new("last_isect_from_pixel", 4),
            count_from_pixel: Grow::new("count_from_pixel", 4),
            features_from_pixel: Grow::new("features_from_pixel", 16),
            v_rgbd_from_pixel: Grow::new("v_rgbd_from_pixel", 16),
            v_alpha_from_pixel: Grow::new("v_alpha_from_pixel", 4),
            v_features_from_pixel: Grow::new("v_features_from_pixel", 16),
            v_splat_from_gaussian: Grow::new("v_splat_from_gaussian", 32),
            v_rgb_from_gaussian: Grow::new("v_rgb_from_gaussian", 16),
            v_pose_from_workgroup: Grow::new("v_pose_from_workgroup", 32),
            last_params: RenderParams::default(),
            gpu_driven: None,
            isect_total: None,
            own_pose: storage(gpu, "camera pose", std::mem::size_of::<CameraPose>() as u64),
            last_pose: None,
            count_readback: gpu.create_buffer(&wgpu::BufferDescriptor {
                label: Some("isect count readback"),
                size: 4,
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            }),
            timestamps,
            full_tile: full_tile_size(gpu),
            last: RenderStats::default(),
            gaussian_from_sorted_idx: 0,
            isect_idx: 0,
        }
    }

    fn write_timestamp(&self, enc: &mut wgpu::CommandEncoder, index: u32) {
        if let Some((qs, _, _)) = &self.timestamps {
            enc.write_timestamp(qs, index);
        }
    }

    /// Sets the tile side of full renders (4, 8 or 16; the adapter's [`full_tile_size`] by
    /// default). Every side renders the same image; only the speed differs.
    pub fn set_full_tile(&mut self, side: u32) -> Result<(), crate::GpuError> {
        if ![4, 8, 16].contains(&side) {
            return Err(crate::GpuError::Input(format!(
                "tile side {side}: one of 4, 8, 16"
            )));
        }
        self.full_tile = side;
        Ok(())
    }

    /// The tile side of full renders.
    pub fn full_tile(&self) -> u32 {
        self.full_tile
    }

    /// Makes renders GPU-driven: intersection buffers hold `capacity` entries and no count is
    /// read back (one submission per render; kernels read the count on the GPU). Intersections
    /// past capacity are dropped — check [`Renderer::read_isect_count`] now and then and grow.
    /// `None` returns to exact sizing with one 4-byte readback per render.
    pub fn set_gpu_driven(&mut self, capacity: Option<u32>) {
        self.gpu_driven = capacity;
    }

    /// The capacity of GPU-driven renders, if they are.
    pub fn gpu_driven_capacity(&self) -> Option<u32> {
        self.gpu_driven
    }

    /// The pose buffer of renders given a `Camera`.
    pub(crate) fn own_pose(&self) -> &wgpu::Buffer {
        &self.own_pose
    }

    /// Queues the uniforms of the passes recorded by `encode_render` / `encode_backward`;
    /// call before submitting their encoder.
    pub(crate) fn upload_uniforms(&self) {
        self.arena.upload(&self.gpu);
    }

    /// The per-pixel buffers of the last render and its pixel gradients (for loss kernels).
    pub(crate) fn pixel_buffers(&self) -> PixelBuffers<'_> {
        PixelBuffers {
            rgbd: self.rgbd_from_pixel.get(),
            t: self.t_from_pixel.get(),
            v_rgbd: self.v_rgbd_from_pixel.get(),
            v_alpha: self.v_alpha_from_pixel.get(),
            v_features: self.v_features_from_pixel.get(),
        }
    }
}
