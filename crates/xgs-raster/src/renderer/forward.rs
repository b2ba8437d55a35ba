//! The forward pass: two halves around the intersection count, then the blend.

use super::{RenderStats, Renderer, ping_pong};
use crate::arena::Slot;
use crate::gpu::GpuError;
use crate::kernels::emit_isects::EmitBindings;
use crate::kernels::gaussians::GpuGaussians;
use crate::kernels::layout::{RenderParams, SortParams};
use crate::kernels::params::{camera_pose, render_params};
use crate::kernels::prefix_sum::ScanPlan;
use crate::kernels::project::ProjectBindings;
use crate::kernels::radix_sort::SortPlan;
use crate::kernels::rasterize::RasterizeBindings;
use crate::scene::{Camera, RenderOptions, RenderOutput};

/// The first half's bind groups and plans: project, sort by depth, count intersections.
struct FirstHalf {
    project_bg: wgpu::BindGroup,
    depth_plan: SortPlan,
    scan_plan: ScanPlan,
    /// Where the scan leaves the intersection count.
    total: wgpu::Buffer,
}

/// The second half's: emit intersections, sort them by tile, find each tile's run, blend.
struct SecondHalf {
    emit_bg: wgpu::BindGroup,
    tile_plan: SortPlan,
    ranges_bg: wgpu::BindGroup,
    raster_bg: wgpu::BindGroup,
}

impl Renderer {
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

    /// As [`Renderer::render_gpu`], with the pose read from `pose` (a [`CameraPose`](crate::kernels::layout::CameraPose) buffer, e.g.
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
        let gpu = self.gpu.clone();
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        let stats = self.encode_render(&mut enc, g, cam, opts, pose, capacity)?;
        self.arena.upload(&gpu);
        gpu.submit([enc.finish()]);
        Ok(stats)
    }

    /// Records one render into `enc` without submitting it, so that a loss, the backward and
    /// an optimiser step can follow in the same submission. Its uniforms are queued only by
    /// the caller's [`Renderer::upload_uniforms`] (call it before submitting `enc`). With a
    /// `capacity` (GPU-driven) nothing is submitted here; without one, the first half is
    /// submitted from `enc` (which is replaced by a fresh encoder) to read the count back.
    pub(crate) fn encode_render(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
        pose: &wgpu::Buffer,
        capacity: Option<u32>,
    ) -> Result<RenderStats, GpuError> {
        self.last_pose = Some(pose.clone());
        let mut params = render_params(cam, opts, g, self.full_tile)?;
        params.isect_capacity = capacity.unwrap_or(u32::MAX);
        self.check_output_fits(&params, g)?;

        self.arena.reset();
        let params_slot = self.arena.push(&params);
        let first = self.plan_first_half(g, pose, params_slot);
        self.write_timestamp(enc, 0);
        // GPU-driven: buffers sized for capacity and the count stays on the GPU. Exact: one
        // 4-byte readback of the count between the halves.
        let first_size = capacity.unwrap_or(1) as u64;
        self.tile_from_isect[0].ensure(&self.gpu, first_size);
        self.gaussian_from_isect[0].ensure(&self.gpu, first_size);
        self.encode_first_half(enc, &first, params_slot, g.len);
        self.write_timestamp(enc, 1);
        let m = match capacity {
            Some(capacity) => capacity,
            None => self.submit_first_half(enc, &first.total)?,
        };
        self.write_timestamp(enc, 2);

        let dynamic = capacity.is_some().then_some(&first.total);
        let second = self.plan_second_half(g, &params, params_slot, m, dynamic);
        self.forward_mark = self.arena.mark();
        self.encode_second_half(enc, &second, g, &params, opts.count_touched, m);
        self.write_timestamp(enc, 3);
        if let Some((qs, resolve, host)) = &self.timestamps {
            enc.resolve_query_set(qs, 0..4, resolve, 0);
            enc.copy_buffer_to_buffer(resolve, 0, host, 0, 32);
        }
        self.last = RenderStats {
            intersections: m,
            out_width: params.out_width,
            out_height: params.out_height,
        };
        self.last_params = params;
        Ok(self.last)
    }

    /// Past the device's buffer limits wgpu would panic while allocating; and pixel counts
    /// are u32 everywhere downstream.
    fn check_output_fits(&self, params: &RenderParams, g: &GpuGaussians) -> Result<(), GpuError> {
        let max_binding = self.gpu.limits.max_storage_buffer_binding_size;
        let out_px = u64::from(params.out_width) * u64::from(params.out_height);
        let px_bytes = out_px * 16 * u64::from(g.feature_vec4s().max(1));
        if out_px > u64::from(u32::MAX) || px_bytes > max_binding {
            return Err(GpuError::Input(format!(
                "a {}×{} output needs {px_bytes} bytes per pixel buffer, the device binds at most {}",
                params.out_width, params.out_height, max_binding
            )));
        }
        Ok(())
    }

    /// Sizes the first half's buffers and makes its bind groups and plans: project, sort by
    /// depth, count intersections and scan the counts into offsets.
    fn plan_first_half(
        &mut self,
        g: &GpuGaussians,
        pose: &wgpu::Buffer,
        params_slot: Slot,
    ) -> FirstHalf {
        let gpu = &self.gpu;
        let n = g.len;
        self.splats.ensure(gpu, n as u64);
        self.rgb_from_gaussian.ensure(gpu, n as u64);
        for k in 0..2 {
            self.depth_keys[k].ensure(gpu, n as u64);
            self.gaussian_from_key[k].ensure(gpu, n as u64);
        }
        self.isect_offset_from_sorted.ensure(gpu, n as u64);
        self.touched_from_gaussian.ensure(gpu, n as u64);
        let project_bg = self.project.bind(
            gpu,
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
            gpu,
            &mut self.arena,
            &self.prefix,
            &mut self.depth_sort,
            ping_pong(&self.depth_keys),
            ping_pong(&self.gaussian_from_key),
            n,
            32,
            None,
        );
        self.gaussian_from_sorted_idx = depth_plan.result;
        let scan_plan = self.prefix.plan(
            gpu,
            &mut self.arena,
            &mut self.depth_sort.scan,
            self.isect_offset_from_sorted.get(),
            n,
        );
        let total = self.prefix.total(&self.depth_sort.scan, &scan_plan).clone();
        self.isect_total = Some(total.clone());
        FirstHalf {
            project_bg,
            depth_plan,
            scan_plan,
            total,
        }
    }

    fn encode_first_half(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        first: &FirstHalf,
        params_slot: Slot,
        n: u32,
    ) {
        let sorted = first.depth_plan.result;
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
            self.project.dispatch(&mut pass, &first.project_bg, n);
            self.sort
                .dispatch(&mut pass, &self.prefix, &first.depth_plan);
            self.emit.dispatch_count(&mut pass, &count_bg, n);
            self.prefix.dispatch(&mut pass, &first.scan_plan);
        } else {
            enc.clear_buffer(&first.total, 0, None);
        }
    }

    /// Exact mode: submits the first half recorded in `enc` (replacing it with a fresh
    /// encoder) and reads back the intersection count the scan left in `total`.
    fn submit_first_half(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        total: &wgpu::Buffer,
    ) -> Result<u32, GpuError> {
        enc.copy_buffer_to_buffer(total, 0, &self.count_readback, 0, 4);
        self.arena.upload(&self.gpu);
        let fresh = self.gpu.device.create_command_encoder(&Default::default());
        self.gpu.submit([std::mem::replace(enc, fresh).finish()]);
        self.read_count()
    }

    /// Sizes the second half's buffers for `m` intersections and makes its bind groups and
    /// plans: emit intersections, sort them by tile, find each tile's run, blend.
    fn plan_second_half(
        &mut self,
        g: &GpuGaussians,
        params: &RenderParams,
        params_slot: Slot,
        m: u32,
        dynamic: Option<&wgpu::Buffer>,
    ) -> SecondHalf {
        let tiles = (params.tiles_x * params.tiles_y) as u64;
        self.ensure_second_half_buffers(g, params, m);
        let gpu = &self.gpu;
        let sorted = self.gaussian_from_sorted_idx;
        let (_, emit_bg) = self.emit.bind(
            gpu,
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
            gpu,
            &mut self.arena,
            &self.prefix,
            &mut self.tile_sort,
            ping_pong(&self.tile_from_isect),
            ping_pong(&self.gaussian_from_isect),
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
            gpu,
            self.arena.binding(ranges_slot),
            self.tile_from_isect[isect].get(),
            self.isect_range_from_tile.get(),
            dynamic,
        );
        let raster_bg = self.raster.bind(
            gpu,
            g.feature_vec4s(),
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
        SecondHalf {
            emit_bg,
            tile_plan,
            ranges_bg,
            raster_bg,
        }
    }

    /// Grows the intersection, tile and per-pixel buffers (the pixel gradients too, which a
    /// loss kernel or the backward writes next) to this render's sizes.
    fn ensure_second_half_buffers(&mut self, g: &GpuGaussians, params: &RenderParams, m: u32) {
        let gpu = &self.gpu;
        let pixels = (params.out_width * params.out_height) as u64;
        let tiles = (params.tiles_x * params.tiles_y) as u64;
        let fv = g.feature_vec4s();
        for k in 0..2 {
            self.tile_from_isect[k].ensure(gpu, m as u64);
            self.gaussian_from_isect[k].ensure(gpu, m as u64);
        }
        self.isect_range_from_tile.ensure(gpu, tiles);
        self.rgbd_from_pixel.ensure(gpu, pixels);
        self.t_from_pixel.ensure(gpu, pixels);
        self.last_isect_from_pixel.ensure(gpu, pixels);
        self.count_from_pixel.ensure(gpu, pixels);
        self.features_from_pixel
            .ensure(gpu, pixels * fv.max(1) as u64);
        self.v_rgbd_from_pixel.ensure(gpu, pixels);
        self.v_alpha_from_pixel.ensure(gpu, pixels);
        self.v_features_from_pixel
            .ensure(gpu, pixels * fv.max(1) as u64);
    }

    fn encode_second_half(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        second: &SecondHalf,
        g: &GpuGaussians,
        params: &RenderParams,
        count_touched: bool,
        m: u32,
    ) {
        let n = g.len;
        let tiles = (params.tiles_x * params.tiles_y) as u64;
        enc.clear_buffer(self.isect_range_from_tile.get(), 0, Some(tiles * 8));
        if count_touched {
            enc.clear_buffer(
                self.touched_from_gaussian.get(),
                0,
                Some((n as u64 * 4).max(4)),
            );
        }
        let mut pass = enc.begin_compute_pass(&Default::default());
        if m > 0 {
            self.emit.dispatch_emit(&mut pass, &second.emit_bg, n);
            self.sort
                .dispatch(&mut pass, &self.prefix, &second.tile_plan);
            self.ranges.dispatch(&mut pass, &second.ranges_bg, m);
        }
        self.raster.dispatch(
            &self.gpu,
            &mut pass,
            g.feature_vec4s(),
            params.tile_size,
            &second.raster_bg,
            (params.tiles_x, params.tiles_y),
        );
    }

    fn read_count(&self) -> Result<u32, GpuError> {
        let slice = self.count_readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.gpu.wait_own();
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
}
