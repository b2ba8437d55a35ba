//! The forward pipeline: project → depth sort → emit tile intersections → tile sort → tile
//! ranges → rasterize. Buffers live on the GPU across renders and only grow.
//!
//! One small readback per render: the intersection count (4 bytes) after the first half, to
//! size the intersection buffers and the tile sort exactly. Everything per Gaussian stays on the
//! GPU. (A fully GPU-driven variant with indirect dispatch is the planned next step; see
//! docs/ARCHITECTURE.md.)

use crate::arena::UniformArena;
use crate::gpu::{GpuContext, GpuError};
use crate::kernels::emit_isects::{EmitBindings, EmitIsects};
use crate::kernels::prefix_sum::{PrefixSum, storage};
use crate::kernels::project::{Project, ProjectBindings};
use crate::kernels::project_backward::{ProjectBackward, ProjectBackwardBindings};
use crate::kernels::radix_sort::{RadixSort, SortScratch};
use crate::kernels::rasterize::{Rasterize, RasterizeBindings};
use crate::kernels::rasterize_backward::{
    Accumulation, RasterizeBackward, RasterizeBackwardBindings,
};
use crate::kernels::tile_ranges::TileRanges;
use crate::layout::{CameraPose, RenderParams, SortParams, Splat};
use crate::scene::{
    Camera, Gaussians, Gradients, OutputGrads, RenderOptions, RenderOutput, sh_coeffs,
};

/// Output tile side for a grid stride: 16 output pixels for a full render; smaller for grids,
/// so that a tile still covers a small image region and its Gaussian list stays short (a
/// 16×16-sample tile of stride 8 would span 128×128 pixels and serialise most of the work).
pub fn tile_size(stride: u32) -> u32 {
    match stride {
        0 | 1 => 16,
        2 => 8,
        _ => 4,
    }
}

/// Gaussians resident on the GPU, padded to vec4s where the kernels read vectors.
pub struct GpuGaussians {
    pub len: u32,
    pub sh_degree: u32,
    pub channels: u32,
    pub means: wgpu::Buffer,
    pub quats: wgpu::Buffer,
    pub log_scales: wgpu::Buffer,
    pub opacity_logits: wgpu::Buffer,
    pub sh: wgpu::Buffer,
    pub features: wgpu::Buffer,
}

fn upload(gpu: &GpuContext, label: &str, data: &[f32]) -> wgpu::Buffer {
    let buf = storage(gpu, label, (data.len() * 4) as u64);
    if !data.is_empty() {
        gpu.queue.write_buffer(&buf, 0, bytemuck::cast_slice(data));
    }
    buf
}

fn pad4<const N: usize>(v: &[[f32; N]]) -> Vec<f32> {
    v.iter()
        .flat_map(|a| (0..4).map(move |k| if k < N { a[k] } else { 0.0 }))
        .collect()
}

impl GpuGaussians {
    pub fn feature_vec4s(&self) -> u32 {
        self.channels.div_ceil(4)
    }

    pub fn upload(gpu: &GpuContext, g: &Gaussians) -> Result<GpuGaussians, GpuError> {
        g.validate().map_err(GpuError::Input)?;
        let n = u32::try_from(g.len()).map_err(|_| GpuError::Input("too many Gaussians".into()))?;
        let c = g.channels as usize;
        let fv = c.div_ceil(4) * 4;
        let mut features = vec![0.0f32; g.len() * fv];
        for i in 0..g.len() {
            features[i * fv..i * fv + c].copy_from_slice(&g.features[i * c..(i + 1) * c]);
        }
        let sh: Vec<f32> = g.sh.iter().flatten().copied().collect();
        Ok(GpuGaussians {
            len: n,
            sh_degree: g.sh_degree,
            channels: g.channels,
            means: upload(gpu, "means", &pad4(&g.means)),
            quats: upload(gpu, "quats", &pad4(&g.quats)),
            log_scales: upload(gpu, "log_scales", &pad4(&g.log_scales)),
            opacity_logits: upload(gpu, "opacity_logits", &g.opacity_logits),
            sh: upload(gpu, "sh", &sh),
            features: upload(gpu, "features", &features),
        })
    }

    /// A copy made on the GPU (no host round trip): how mapping hands tracking a frozen
    /// snapshot of the map it keeps optimising.
    pub fn duplicate(&self, gpu: &GpuContext) -> GpuGaussians {
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        let mut copy = |b: &wgpu::Buffer| {
            let out = storage(gpu, "gaussians snapshot", b.size());
            enc.copy_buffer_to_buffer(b, 0, &out, 0, b.size());
            out
        };
        let g = GpuGaussians {
            len: self.len,
            sh_degree: self.sh_degree,
            channels: self.channels,
            means: copy(&self.means),
            quats: copy(&self.quats),
            log_scales: copy(&self.log_scales),
            opacity_logits: copy(&self.opacity_logits),
            sh: copy(&self.sh),
            features: copy(&self.features),
        };
        gpu.queue.submit([enc.finish()]);
        g
    }

    /// Reads the Gaussians back (for saving maps and tests).
    pub fn download(&self, gpu: &GpuContext) -> Result<Gaussians, GpuError> {
        let n = self.len as usize;
        let v4 = |b: &wgpu::Buffer| gpu.read::<[f32; 4]>(b, n);
        let means = v4(&self.means)?
            .into_iter()
            .map(|a| [a[0], a[1], a[2]])
            .collect();
        let quats = v4(&self.quats)?;
        let log_scales = v4(&self.log_scales)?
            .into_iter()
            .map(|a| [a[0], a[1], a[2]])
            .collect();
        let opacity_logits = gpu.read::<f32>(&self.opacity_logits, n)?;
        let sh = gpu.read::<[f32; 3]>(&self.sh, n * sh_coeffs(self.sh_degree))?;
        let c = self.channels as usize;
        let fv = self.feature_vec4s() as usize * 4;
        let padded = gpu.read::<f32>(&self.features, n * fv)?;
        let features = (0..n)
            .flat_map(|i| padded[i * fv..i * fv + c].to_vec())
            .collect();
        Ok(Gaussians {
            means,
            quats,
            log_scales,
            opacity_logits,
            sh_degree: self.sh_degree,
            sh,
            channels: self.channels,
            features,
        })
    }
}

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
            self.buf = Some(storage(gpu, self.label, self.cap * self.elem));
        }
        self.buf.as_ref().expect("allocated above")
    }
    fn get(&self) -> &wgpu::Buffer {
        self.buf.as_ref().expect("ensured before use")
    }
}

pub(crate) struct PixelBuffers<'a> {
    pub rgbd: &'a wgpu::Buffer,
    pub t: &'a wgpu::Buffer,
    pub v_rgbd: &'a wgpu::Buffer,
    pub v_alpha: &'a wgpu::Buffer,
    pub v_features: &'a wgpu::Buffer,
}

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
    pub intersections: u32,
    pub out_width: u32,
    pub out_height: u32,
}

pub struct Renderer {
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
    last: RenderStats,
    /// Which buffer of each ping-pong pair holds the results of the last render.
    gaussian_from_sorted_idx: usize,
    isect_idx: usize,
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
        tiles_x: ow.div_ceil(tile_size(opts.stride)),
        tiles_y: oh.div_ceil(tile_size(opts.stride)),
        tile_size: tile_size(opts.stride),
        num_gaussians: g.len,
        sh_degree: g.sh_degree,
        feature_vec4s: g.feature_vec4s(),
        count_touched: opts.count_touched as u32,
        ..Default::default()
    })
}

impl Renderer {
    pub fn new(gpu: &GpuContext) -> Renderer {
        Self::with_accumulation(gpu, Accumulation::for_gpu(gpu))
    }

    /// A renderer whose backward accumulates gradients in a chosen way (tests of the paths an
    /// adapter without subgroups or float atomics takes).
    pub fn with_accumulation(gpu: &GpuContext, acc: Accumulation) -> Renderer {
        let timestamps = gpu.has_timestamps().then(|| {
            let qs = gpu.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("render timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count: 6,
            });
            let resolve = gpu.device.create_buffer(&wgpu::BufferDescriptor {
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
            raster: Rasterize::new(),
            raster_backward: RasterizeBackward::new(acc),
            project_backward: ProjectBackward::new(gpu),
            arena: UniformArena::new(gpu, 1024),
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
            count_readback: gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("isect count readback"),
                size: 4,
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            }),
            timestamps,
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

    /// The intersection count of the last render, read back (blocking). In GPU-driven mode a
    /// value above the capacity means intersections were dropped.
    pub fn read_isect_count(&self) -> Result<u32, GpuError> {
        match &self.isect_total {
            Some(b) => Ok(self.gpu.read::<u32>(b, 1)?[0]),
            None => Ok(0),
        }
    }

    /// Renders into the GPU output buffers without reading images back.
    pub fn render_gpu(
        &mut self,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
    ) -> Result<RenderStats, GpuError> {
        self.gpu
            .queue
            .write_buffer(&self.own_pose, 0, bytemuck::bytes_of(&camera_pose(cam)));
        let pose = self.own_pose.clone();
        self.render_gpu_posed(g, cam, opts, &pose)
    }

    /// As [`Renderer::render_gpu`], with the pose read from `pose` (a [`CameraPose`] buffer, e.g.
    /// updated on the GPU by tracking) instead of `cam`'s rotation and translation; `cam`
    /// still gives intrinsics, size and clip planes.
    pub fn render_gpu_posed(
        &mut self,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
        pose: &wgpu::Buffer,
    ) -> Result<RenderStats, GpuError> {
        self.render_gpu_sized(g, cam, opts, pose, self.gpu_driven)
    }

    /// As [`Renderer::render`], exactly sized for this call alone (one 4-byte count readback)
    /// whatever the GPU-driven capacity: e.g. a full-size render from an optimiser whose
    /// capacity fits its grid renders only.
    pub fn render_exact(
        &mut self,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
    ) -> Result<RenderOutput, GpuError> {
        self.gpu
            .queue
            .write_buffer(&self.own_pose, 0, bytemuck::bytes_of(&camera_pose(cam)));
        let pose = self.own_pose.clone();
        let stats = self.render_gpu_sized(g, cam, opts, &pose, None)?;
        self.read_output(g, opts.count_touched, stats)
    }

    /// One render; `capacity` as [`Renderer::set_gpu_driven`]'s, for this call only.
    fn render_gpu_sized(
        &mut self,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
        pose: &wgpu::Buffer,
        capacity: Option<u32>,
    ) -> Result<RenderStats, GpuError> {
        self.last_pose = Some(pose.clone());
        let mut params = render_params(cam, opts, g)?;
        params.isect_capacity = capacity.unwrap_or(u32::MAX);
        let gpu = self.gpu.clone();
        let n = g.len;
        let pixels = (params.out_width * params.out_height) as u64;
        let tiles = (params.tiles_x * params.tiles_y) as u64;
        let fv = g.feature_vec4s();

        // First half: project, sort by depth, count intersections.
        self.arena.reset();
        let params_slot = self.arena.push(&params);
        self.splats.ensure(&gpu, n as u64);
        self.rgb_from_gaussian.ensure(&gpu, n as u64);
        for k in 0..2 {
            self.depth_keys[k].ensure(&gpu, n as u64);
            self.gaussian_from_key[k].ensure(&gpu, n as u64);
        }
        self.isect_offset_from_sorted.ensure(&gpu, n as u64);
        self.touched_from_gaussian.ensure(&gpu, n as u64);
        let project_bg = self.project.bind(
            &gpu,
            ProjectBindings {
                params: self.arena.binding(params_slot),
                means: &g.means,
                quats: &g.quats,
                log_scales: &g.log_scales,
                opacity_logits: &g.opacity_logits,
                sh: &g.sh,
                features: &g.features,
                splats: self.splats.get(),
                rgb_from_gaussian: self.rgb_from_gaussian.get(),
                depth_key_from_gaussian: self.depth_keys[0].get(),
                gaussian_from_key: self.gaussian_from_key[0].get(),
                camera: pose,
            },
        );
        let depth_plan = self.sort.plan(
            &gpu,
            &mut self.arena,
            &self.prefix,
            &mut self.depth_sort,
            [self.depth_keys[0].get(), self.depth_keys[1].get()],
            [
                self.gaussian_from_key[0].get(),
                self.gaussian_from_key[1].get(),
            ],
            n,
            32,
            None,
        );
        let sorted = depth_plan.result;
        self.gaussian_from_sorted_idx = sorted;
        let scan_plan = self.prefix.plan(
            &gpu,
            &mut self.arena,
            &mut self.depth_sort.scan,
            self.isect_offset_from_sorted.get(),
            n,
        );
        let total = self.prefix.total(&self.depth_sort.scan, &scan_plan).clone();
        self.isect_total = Some(total.clone());

        let mut enc = gpu.device.create_command_encoder(&Default::default());
        self.write_timestamp(&mut enc, 0);
        // GPU-driven: buffers sized for capacity and the count stays on the GPU. Exact: one
        // 4-byte readback of the count between the halves.
        let first_size = capacity.unwrap_or(1) as u64;
        self.tile_from_isect[0].ensure(&gpu, first_size);
        self.gaussian_from_isect[0].ensure(&gpu, first_size);
        self.encode_first_half(
            &mut enc,
            &project_bg,
            &depth_plan,
            &scan_plan,
            params_slot,
            &total,
            n,
        );
        self.write_timestamp(&mut enc, 1);
        let m = match capacity {
            Some(capacity) => capacity,
            None => {
                enc.copy_buffer_to_buffer(&total, 0, &self.count_readback, 0, 4);
                self.arena.upload(&gpu);
                gpu.queue.submit([enc.finish()]);
                let m = self.read_count()?;
                enc = gpu.device.create_command_encoder(&Default::default());
                m
            }
        };
        self.write_timestamp(&mut enc, 2);
        let dynamic = capacity.is_some().then_some(&total);

        // Second half: emit intersections, sort them by tile, find each tile's run, blend.
        for k in 0..2 {
            self.tile_from_isect[k].ensure(&gpu, m as u64);
            self.gaussian_from_isect[k].ensure(&gpu, m as u64);
        }
        self.isect_range_from_tile.ensure(&gpu, tiles);
        self.rgbd_from_pixel.ensure(&gpu, pixels);
        self.t_from_pixel.ensure(&gpu, pixels);
        self.last_isect_from_pixel.ensure(&gpu, pixels);
        self.count_from_pixel.ensure(&gpu, pixels);
        self.features_from_pixel
            .ensure(&gpu, pixels * fv.max(1) as u64);
        self.v_rgbd_from_pixel.ensure(&gpu, pixels);
        self.v_alpha_from_pixel.ensure(&gpu, pixels);
        self.v_features_from_pixel
            .ensure(&gpu, pixels * fv.max(1) as u64);
        let (_, emit_bg) = self.emit.bind(
            &gpu,
            EmitBindings {
                params: self.arena.binding(params_slot),
                splats: self.splats.get(),
                gaussian_from_sorted: self.gaussian_from_key[sorted].get(),
                isect_offset_from_sorted: self.isect_offset_from_sorted.get(),
                tile_from_isect: self.tile_from_isect[0].get(),
                gaussian_from_isect: self.gaussian_from_isect[0].get(),
            },
        );
        let tile_bits = 32 - (tiles.max(1) as u32 - 1).leading_zeros();
        let tile_plan = self.sort.plan(
            &gpu,
            &mut self.arena,
            &self.prefix,
            &mut self.tile_sort,
            [self.tile_from_isect[0].get(), self.tile_from_isect[1].get()],
            [
                self.gaussian_from_isect[0].get(),
                self.gaussian_from_isect[1].get(),
            ],
            m,
            tile_bits,
            dynamic,
        );
        let isect = tile_plan.result;
        self.isect_idx = isect;
        let ranges_slot = self.arena.push(&SortParams {
            count: m,
            shift: 0,
            num_blocks: 0,
            dynamic: dynamic.is_some() as u32,
        });
        let ranges_bg = self.ranges.bind(
            &gpu,
            self.arena.binding(ranges_slot),
            self.tile_from_isect[isect].get(),
            self.isect_range_from_tile.get(),
            dynamic,
        );
        let raster_bg = self.raster.bind(
            &gpu,
            fv,
            params.tile_size,
            RasterizeBindings {
                params: self.arena.binding(params_slot),
                isect_range_from_tile: self.isect_range_from_tile.get(),
                gaussian_from_isect: self.gaussian_from_isect[isect].get(),
                splats: self.splats.get(),
                rgb_from_gaussian: self.rgb_from_gaussian.get(),
                features: &g.features,
                rgbd_from_pixel: self.rgbd_from_pixel.get(),
                t_from_pixel: self.t_from_pixel.get(),
                last_isect_from_pixel: self.last_isect_from_pixel.get(),
                count_from_pixel: self.count_from_pixel.get(),
                features_from_pixel: self.features_from_pixel.get(),
                touched_from_gaussian: self.touched_from_gaussian.get(),
            },
        );
        self.arena.upload(&gpu);

        enc.clear_buffer(self.isect_range_from_tile.get(), 0, Some(tiles * 8));
        if opts.count_touched {
            enc.clear_buffer(
                self.touched_from_gaussian.get(),
                0,
                Some((n as u64 * 4).max(4)),
            );
        }
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            if m > 0 {
                self.emit.dispatch_emit(&mut pass, &emit_bg, n);
                self.sort.dispatch(&mut pass, &self.prefix, &tile_plan);
                self.ranges.dispatch(&mut pass, &ranges_bg, m);
            }
            self.raster.dispatch(
                &gpu,
                &mut pass,
                fv,
                params.tile_size,
                &raster_bg,
                (params.tiles_x, params.tiles_y),
            );
        }
        self.write_timestamp(&mut enc, 3);
        if let Some((qs, resolve, host)) = &self.timestamps {
            enc.resolve_query_set(qs, 0..4, resolve, 0);
            enc.copy_buffer_to_buffer(resolve, 0, host, 0, 32);
        }
        gpu.queue.submit([enc.finish()]);
        self.last = RenderStats {
            intersections: m,
            out_width: params.out_width,
            out_height: params.out_height,
        };
        self.last_params = params;
        Ok(self.last)
    }

    #[allow(clippy::too_many_arguments)]
    fn encode_first_half(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        project_bg: &wgpu::BindGroup,
        depth_plan: &crate::kernels::radix_sort::SortPlan,
        scan_plan: &crate::kernels::prefix_sum::ScanPlan,
        params_slot: crate::arena::Slot,
        total: &wgpu::Buffer,
        n: u32,
    ) {
        let sorted = depth_plan.result;
        let (count_bg, _) = self.emit.bind(
            &self.gpu,
            EmitBindings {
                params: self.arena.binding(params_slot),
                splats: self.splats.get(),
                gaussian_from_sorted: self.gaussian_from_key[sorted].get(),
                isect_offset_from_sorted: self.isect_offset_from_sorted.get(),
                tile_from_isect: self.tile_from_isect[0].get(),
                gaussian_from_isect: self.gaussian_from_isect[0].get(),
            },
        );
        if n > 0 {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.project.dispatch(&mut pass, project_bg, n);
            self.sort.dispatch(&mut pass, &self.prefix, depth_plan);
            self.emit.dispatch_count(&mut pass, &count_bg, n);
            self.prefix.dispatch(&mut pass, scan_plan);
        } else {
            enc.clear_buffer(total, 0, None);
        }
    }

    fn read_count(&self) -> Result<u32, GpuError> {
        let slice = self.count_readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.gpu.wait();
        rx.recv()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let view = slice
            .get_mapped_range()
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let v = u32::from_le_bytes(view[..4].try_into().unwrap_or([0; 4]));
        drop(view);
        self.count_readback.unmap();
        Ok(v)
    }

    /// GPU times of the last render and of the last backward in milliseconds (the render's
    /// two halves, not the readback gap between them), with one readback, when the adapter
    /// has timestamp queries.
    pub fn last_gpu_times(&self) -> Result<Option<(f64, f64)>, GpuError> {
        let Some((_, _, host)) = &self.timestamps else {
            return Ok(None);
        };
        let t = self.gpu.read::<u64>(host, 6)?;
        let ms = self.gpu.queue.get_timestamp_period() as f64 * 1e-6;
        let fwd = (t[1].wrapping_sub(t[0]) + t[3].wrapping_sub(t[2])) as f64 * ms;
        Ok(Some((fwd, t[5].wrapping_sub(t[4]) as f64 * ms)))
    }

    /// GPU time of the last render in milliseconds (see [`Renderer::last_gpu_times`]).
    pub fn last_gpu_ms(&self) -> Result<Option<f64>, GpuError> {
        Ok(self.last_gpu_times()?.map(|t| t.0))
    }

    /// GPU time of the last backward in milliseconds (see [`Renderer::last_gpu_times`]).
    pub fn last_backward_gpu_ms(&self) -> Result<Option<f64>, GpuError> {
        Ok(self.last_gpu_times()?.map(|t| t.1))
    }

    /// Renders and reads every output back.
    pub fn render(
        &mut self,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
    ) -> Result<RenderOutput, GpuError> {
        let stats = self.render_gpu(g, cam, opts)?;
        self.read_output(g, opts.count_touched, stats)
    }

    fn read_output(
        &self,
        g: &GpuGaussians,
        touched: bool,
        s: RenderStats,
    ) -> Result<RenderOutput, GpuError> {
        let gpu = &self.gpu;
        let px = (s.out_width * s.out_height) as usize;
        let rgbd = gpu.read::<[f32; 4]>(self.rgbd_from_pixel.get(), px)?;
        let final_t = gpu.read::<f32>(self.t_from_pixel.get(), px)?;
        let n_contrib = gpu.read::<u32>(self.count_from_pixel.get(), px)?;
        let c = g.channels as usize;
        let fv = g.feature_vec4s() as usize * 4;
        let padded = if c > 0 {
            gpu.read::<f32>(self.features_from_pixel.get(), px * fv)?
        } else {
            Vec::new()
        };
        let features = (0..px)
            .flat_map(|p| padded[p * fv..p * fv + c].to_vec())
            .collect();
        Ok(RenderOutput {
            width: s.out_width,
            height: s.out_height,
            rgb: rgbd.iter().map(|v| [v[0], v[1], v[2]]).collect(),
            depth: rgbd.iter().map(|v| v[3]).collect(),
            alpha: final_t.iter().map(|t| 1.0 - t).collect(),
            features,
            final_t,
            n_contrib,
            touched: if touched {
                gpu.read::<u32>(self.touched_from_gaussian.get(), g.len as usize)?
            } else {
                Vec::new()
            },
        })
    }

    pub fn last_stats(&self) -> RenderStats {
        self.last
    }

    /// The last render's per-pixel feature channels (vec4-padded) on the GPU, for kernels
    /// that read them in place (the Thinker's pixel relevance).
    pub fn features_buffer(&self) -> &wgpu::Buffer {
        self.features_from_pixel.get()
    }

    /// Colour and alpha of the last render's first `px` pixels.
    pub fn read_rgb_alpha(&self, px: u32) -> Result<(Vec<[f32; 3]>, Vec<f32>), GpuError> {
        let rgbd = self
            .gpu
            .read::<[f32; 4]>(self.rgbd_from_pixel.get(), px as usize)?;
        let t = self.gpu.read::<f32>(self.t_from_pixel.get(), px as usize)?;
        Ok((
            rgbd.iter().map(|v| [v[0], v[1], v[2]]).collect(),
            t.iter().map(|t| 1.0 - t).collect(),
        ))
    }

    /// What a frozen-geometry pass reuses of the last render (`semantic::FrozenView`): splats,
    /// tile ranges, the tile-sorted Gaussian list, per-pixel last contributors, its uniform.
    pub(crate) fn frozen_parts(&self) -> FrozenParts<'_> {
        FrozenParts {
            splats: self.splats.get(),
            isect_range_from_tile: self.isect_range_from_tile.get(),
            gaussian_from_isect: self.gaussian_from_isect[self.isect_idx].get(),
            last_isect_from_pixel: self.last_isect_from_pixel.get(),
            params: self.last_params,
            stats: self.last,
        }
    }

    /// The projection kernel's outputs of the last render, per Gaussian: the splat and its
    /// colour. For tests against the reference and for debugging.
    pub fn read_projection(
        &self,
        g: &GpuGaussians,
    ) -> Result<(Vec<Splat>, Vec<[f32; 4]>), GpuError> {
        let n = g.len as usize;
        Ok((
            self.gpu.read::<Splat>(self.splats.get(), n)?,
            self.gpu.read::<[f32; 4]>(self.rgb_from_gaussian.get(), n)?,
        ))
    }

    /// Each output tile's Gaussians in blending order, as the rasterizer of the last render saw
    /// them (intersections sorted by tile, cut at the tile ranges).
    pub fn read_tile_lists(&self, tiles: usize) -> Result<Vec<Vec<u32>>, GpuError> {
        let m = self.last.intersections as usize;
        let gaussians = self
            .gpu
            .read::<u32>(self.gaussian_from_isect[self.isect_idx].get(), m)?;
        let ranges = self
            .gpu
            .read::<[u32; 2]>(self.isect_range_from_tile.get(), tiles)?;
        Ok(ranges
            .iter()
            .map(|&[a, b]| {
                gaussians
                    .get(a as usize..b as usize)
                    .unwrap_or(&[])
                    .to_vec()
            })
            .collect())
    }
}

/// Gradients resident on the GPU, laid out as [`GpuGaussians`] (vec4-padded where it is).
pub struct GpuGradients {
    pub len: u32,
    pub sh_degree: u32,
    pub channels: u32,
    pub means: wgpu::Buffer,
    pub quats: wgpu::Buffer,
    pub log_scales: wgpu::Buffer,
    pub opacity_logits: wgpu::Buffer,
    pub sh: wgpu::Buffer,
    /// Accumulated with atomics by the rasterizer backward: cleared by each backward.
    pub features: wgpu::Buffer,
    /// dL/dτ, τ = (ρ, θ) (6 floats of 8).
    pub pose: wgpu::Buffer,
}

impl GpuGradients {
    pub fn new(gpu: &GpuContext, g: &GpuGaussians) -> GpuGradients {
        let n = g.len as u64;
        GpuGradients {
            len: g.len,
            sh_degree: g.sh_degree,
            channels: g.channels,
            means: storage(gpu, "v_means", n * 16),
            quats: storage(gpu, "v_quats", n * 16),
            log_scales: storage(gpu, "v_log_scales", n * 16),
            opacity_logits: storage(gpu, "v_opacity_logits", n * 4),
            sh: storage(gpu, "v_sh", n * sh_coeffs(g.sh_degree) as u64 * 12),
            features: storage(gpu, "v_features", n * g.feature_vec4s() as u64 * 16),
            pose: storage(gpu, "v_pose", 32),
        }
    }

    pub fn download(&self, gpu: &GpuContext) -> Result<Gradients, GpuError> {
        let n = self.len as usize;
        let v4 = |b: &wgpu::Buffer| gpu.read::<[f32; 4]>(b, n);
        let c = self.channels as usize;
        let fv = self.channels.div_ceil(4) as usize * 4;
        let padded = gpu.read::<f32>(&self.features, n * fv)?;
        let pose = gpu.read::<f32>(&self.pose, 6)?;
        Ok(Gradients {
            means: v4(&self.means)?
                .into_iter()
                .map(|a| [a[0], a[1], a[2]])
                .collect(),
            quats: v4(&self.quats)?,
            log_scales: v4(&self.log_scales)?
                .into_iter()
                .map(|a| [a[0], a[1], a[2]])
                .collect(),
            opacity_logits: gpu.read::<f32>(&self.opacity_logits, n)?,
            sh: gpu.read::<[f32; 3]>(&self.sh, n * sh_coeffs(self.sh_degree))?,
            features: (0..n)
                .flat_map(|i| padded[i * fv..i * fv + c].to_vec())
                .collect(),
            pose: [pose[0], pose[1], pose[2], pose[3], pose[4], pose[5]],
        })
    }
}

impl Renderer {
    /// Uploads dL/d(outputs) of the last render's grid into the pixel-gradient buffers.
    pub fn upload_output_grads(
        &mut self,
        g: &GpuGaussians,
        grads: &OutputGrads,
    ) -> Result<(), GpuError> {
        let gpu = self.gpu.clone();
        let px = (self.last.out_width * self.last.out_height) as usize;
        let fv = g.feature_vec4s() as usize * 4;
        let c = g.channels as usize;
        let check = |name: &str, len: usize, want: usize| {
            if len == 0 || len == want {
                Ok(())
            } else {
                Err(GpuError::Input(format!(
                    "output gradient {name}: {len} entries, expected {want}"
                )))
            }
        };
        check("rgb", grads.rgb.len(), px)?;
        check("depth", grads.depth.len(), px)?;
        check("alpha", grads.alpha.len(), px)?;
        check("features", grads.features.len(), px * c)?;
        let rgbd: Vec<[f32; 4]> = (0..px)
            .map(|p| {
                let rgb = grads.rgb.get(p).copied().unwrap_or([0.0; 3]);
                [
                    rgb[0],
                    rgb[1],
                    rgb[2],
                    grads.depth.get(p).copied().unwrap_or(0.0),
                ]
            })
            .collect();
        let alpha: Vec<f32> = (0..px)
            .map(|p| grads.alpha.get(p).copied().unwrap_or(0.0))
            .collect();
        let mut feats = vec![0.0f32; px * fv.max(4)];
        if !grads.features.is_empty() {
            for p in 0..px {
                feats[p * fv..p * fv + c].copy_from_slice(&grads.features[p * c..(p + 1) * c]);
            }
        }
        gpu.queue.write_buffer(
            self.v_rgbd_from_pixel.ensure(&gpu, px as u64),
            0,
            bytemuck::cast_slice(&rgbd),
        );
        gpu.queue.write_buffer(
            self.v_alpha_from_pixel.ensure(&gpu, px as u64),
            0,
            bytemuck::cast_slice(&alpha),
        );
        gpu.queue.write_buffer(
            self.v_features_from_pixel
                .ensure(&gpu, (px * fv.max(4) / 4) as u64),
            0,
            bytemuck::cast_slice(&feats),
        );
        Ok(())
    }

    /// Back-propagates the pixel gradients (see [`Renderer::upload_output_grads`]) through the
    /// last render into `grads`. Must follow `render_gpu` of the same Gaussians and camera.
    /// `pose_only` computes just dL/dτ (tracking): Gaussian gradients are left stale.
    pub fn backward_gpu(
        &mut self,
        g: &GpuGaussians,
        grads: &GpuGradients,
        pose_only: bool,
    ) -> Result<(), GpuError> {
        let gpu = self.gpu.clone();
        if g.len != self.last_params.num_gaussians || grads.len != g.len {
            return Err(GpuError::Input(
                "backward: Gaussians differ from the last render".into(),
            ));
        }
        let n = g.len;
        let px = (self.last.out_width * self.last.out_height) as u64;
        let fv = g.feature_vec4s();
        let pose = self
            .last_pose
            .clone()
            .unwrap_or_else(|| self.own_pose.clone());
        self.v_rgbd_from_pixel.ensure(&gpu, px);
        self.v_alpha_from_pixel.ensure(&gpu, px);
        self.v_features_from_pixel
            .ensure(&gpu, px * fv.max(1) as u64);
        self.v_splat_from_gaussian.ensure(&gpu, n as u64);
        self.v_rgb_from_gaussian.ensure(&gpu, n as u64);
        let (gx, gy) = crate::kernels::grid(ProjectBackward::workgroups(n));
        let partials = gx * gy;
        self.v_pose_from_workgroup.ensure(&gpu, partials as u64);
        self.arena.reset();
        let params = RenderParams {
            pose_only: pose_only as u32,
            ..self.last_params
        };
        let params_slot = self.arena.push(&params);
        let reduce_slot = self.arena.push(&SortParams {
            count: partials,
            shift: 0,
            num_blocks: 0,
            dynamic: 0,
        });
        let raster_bg = self.raster_backward.bind(
            &gpu,
            fv,
            params.tile_size,
            RasterizeBackwardBindings {
                params: self.arena.binding(params_slot),
                isect_range_from_tile: self.isect_range_from_tile.get(),
                gaussian_from_isect: self.gaussian_from_isect[self.isect_idx].get(),
                splats: self.splats.get(),
                rgb_from_gaussian: self.rgb_from_gaussian.get(),
                features: &g.features,
                t_from_pixel: self.t_from_pixel.get(),
                last_isect_from_pixel: self.last_isect_from_pixel.get(),
                v_rgbd_from_pixel: self.v_rgbd_from_pixel.get(),
                v_alpha_from_pixel: self.v_alpha_from_pixel.get(),
                v_features_from_pixel: self.v_features_from_pixel.get(),
                v_splat_from_gaussian: self.v_splat_from_gaussian.get(),
                v_rgb_from_gaussian: self.v_rgb_from_gaussian.get(),
                v_features_from_gaussian: &grads.features,
            },
        );
        let project_bg = self.project_backward.bind(
            &gpu,
            ProjectBackwardBindings {
                params: self.arena.binding(params_slot),
                means: &g.means,
                quats: &g.quats,
                log_scales: &g.log_scales,
                camera: &pose,
                sh: &g.sh,
                splats: self.splats.get(),
                v_splat_from_gaussian: self.v_splat_from_gaussian.get(),
                v_rgb_from_gaussian: self.v_rgb_from_gaussian.get(),
                v_means: &grads.means,
                v_quats: &grads.quats,
                v_log_scales: &grads.log_scales,
                v_opacity_logits: &grads.opacity_logits,
                v_sh: &grads.sh,
                v_pose_from_workgroup: self.v_pose_from_workgroup.get(),
            },
        );
        let reduce_bg = self.project_backward.bind_reduce(
            &gpu,
            self.arena.binding(reduce_slot),
            self.v_pose_from_workgroup.get(),
            &grads.pose,
        );
        self.arena.upload(&gpu);
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        self.write_timestamp(&mut enc, 4);
        enc.clear_buffer(self.v_splat_from_gaussian.get(), 0, Some(n as u64 * 32));
        enc.clear_buffer(self.v_rgb_from_gaussian.get(), 0, Some(n as u64 * 16));
        enc.clear_buffer(&grads.features, 0, None);
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.raster_backward.dispatch(
                &gpu,
                &mut pass,
                fv,
                params.tile_size,
                &raster_bg,
                (params.tiles_x, params.tiles_y),
            );
            self.project_backward
                .dispatch(&mut pass, &project_bg, &reduce_bg, n);
        }
        self.write_timestamp(&mut enc, 5);
        if let Some((qs, resolve, host)) = &self.timestamps {
            enc.resolve_query_set(qs, 4..6, resolve, 256);
            enc.copy_buffer_to_buffer(resolve, 256, host, 32, 16);
        }
        gpu.queue.submit([enc.finish()]);
        Ok(())
    }

    /// Renders, back-propagates `grads` and reads every gradient back (tests, one-off use).
    pub fn backward(
        &mut self,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
        grads: &OutputGrads,
    ) -> Result<Gradients, GpuError> {
        self.render_gpu(g, cam, opts)?;
        self.upload_output_grads(g, grads)?;
        let out = GpuGradients::new(&self.gpu, g);
        self.backward_gpu(g, &out, false)?;
        out.download(&self.gpu)
    }
}
