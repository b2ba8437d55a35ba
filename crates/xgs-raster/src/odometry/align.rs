//! The odometry's kernels and buffers for one image size, and the alignment that records every
//! pyramid pass and Gauss–Newton step into one submission.

use super::config::{OdometryConfig, OdometryResult};
use super::levels::{Level, level_count};
use super::readback::{ReadbackLayout, STATE_BYTES, column_major, parse_readback, read_mapped};
use crate::arena::{Slot, UniformArena};
use crate::gpu::{GpuContext, GpuError};
use crate::kernels::buffers::storage;
use crate::kernels::layout::{OdometryParams, OdometryState};
use crate::kernels::odometry_pyramid::{
    OdometryPyramid, OdometryPyramidBindings, OdometryPyramidGroups,
};
use crate::kernels::odometry_solve::OdometrySolve;
use crate::kernels::odometry_system::{
    OdometrySystem, OdometrySystemBindings, partials_bytes, system_groups,
};
use crate::renderer::Renderer;
use crate::scene::Camera;

/// The odometry's kernels and buffers for one image size.
pub struct Odometry {
    gpu: GpuContext,
    pyramid: OdometryPyramid,
    system: OdometrySystem,
    solve: OdometrySolve,
    levels: Vec<Level>,
    arena: UniformArena,
    observed_rgbd_from_pixel: wgpu::Buffer,
    reference_from_pixel: wgpu::Buffer,
    observed_from_pixel: wgpu::Buffer,
    observed_gradient_from_pixel: wgpu::Buffer,
    system_partial_from_workgroup: wgpu::Buffer,
    state: wgpu::Buffer,
    readback: wgpu::Buffer,
    readback_size: u64,
}

impl Odometry {
    /// Kernels and buffers for frames of `width × height`, with up to `max_levels` levels.
    pub fn new(gpu: &GpuContext, width: u32, height: u32, max_levels: usize) -> Self {
        let n = level_count(width, height, max_levels.max(1));
        let mut levels = Vec::with_capacity(n);
        let (mut w, mut h, mut offset) = (width, height, 0);
        for _ in 0..n {
            levels.push(Level {
                width: w,
                height: h,
                offset,
            });
            offset += w * h;
            (w, h) = (w / 2, h / 2);
        }
        let total = u64::from(offset);
        let px = u64::from(width * height);
        Odometry {
            gpu: gpu.clone(),
            pyramid: OdometryPyramid::new(gpu),
            system: OdometrySystem::new(gpu),
            solve: OdometrySolve::new(gpu),
            levels,
            arena: UniformArena::new(gpu, 256),
            observed_rgbd_from_pixel: storage(gpu, "observed_rgbd_from_pixel", px * 16),
            reference_from_pixel: storage(gpu, "reference_from_pixel", total * 8),
            observed_from_pixel: storage(gpu, "observed_from_pixel", total * 8),
            observed_gradient_from_pixel: storage(gpu, "observed_gradient_from_pixel", total * 8),
            system_partial_from_workgroup: storage(
                gpu,
                "system_partial_from_workgroup",
                partials_bytes(),
            ),
            state: storage(gpu, "odometry_state", STATE_BYTES),
            readback: Self::readback_buffer(gpu, 0),
            readback_size: 0,
        }
    }

    fn readback_buffer(gpu: &GpuContext, size: u64) -> wgpu::Buffer {
        gpu.create_buffer(&wgpu::BufferDescriptor {
            label: Some("odometry readback"),
            size: size.max(16),
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        })
    }

    /// Pyramid levels in use.
    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    /// Level 0's size.
    pub fn size(&self) -> (u32, u32) {
        (self.levels[0].width, self.levels[0].height)
    }

    /// Writes the observed frame: exposure-corrected colour and depth (≤ 0: none) per pixel; a
    /// negative red channel marks a pixel without an observation (left out of every residual).
    pub fn write_observed(&self, rgbd: &[[f32; 4]]) -> Result<(), GpuError> {
        let (w, h) = self.size();
        if rgbd.len() != (w * h) as usize {
            return Err(GpuError::Input(format!(
                "odometry frame: {} pixels, the odometry was made for {w}×{h}",
                rgbd.len()
            )));
        }
        self.gpu.queue.write_buffer(
            &self.observed_rgbd_from_pixel,
            0,
            bytemuck::cast_slice(rgbd),
        );
        Ok(())
    }

    fn params(&self, cam: &Camera, level: usize, cfg: &OdometryConfig) -> OdometryParams {
        let l = self.levels[level];
        let s = f32::from(1u16 << level);
        let src = self.levels[level.saturating_sub(1)];
        let groups = system_groups(l.width * l.height);
        OdometryParams {
            fx: cam.fx / s,
            fy: cam.fy / s,
            cx: cam.cx / s,
            cy: cam.cy / s,
            width: l.width,
            height: l.height,
            offset: l.offset,
            src_offset: src.offset,
            src_width: src.width,
            src_height: src.height,
            step: 0,
            groups,
            alpha_threshold: cfg.alpha_threshold,
            photometric_sigma: cfg.photometric_sigma,
            geometric_sigma: cfg.geometric_sigma,
            photometric_weight: cfg.photometric_weight,
            geometric_weight: cfg.geometric_weight,
            huber_k: cfg.huber_k,
            max_point_distance: cfg.max_point_distance,
            min_depth: cfg.min_depth,
            convergence: cfg.convergence,
            lambda_init: cfg.lambda_init,
            depth_merge: cfg.depth_merge,
            partials: groups,
        }
    }

    /// The per-level steps of `cfg` for the levels in use, finest last.
    fn schedule(&self, cfg: &OdometryConfig) -> Vec<u32> {
        let n = self.levels.len();
        let it = &cfg.iterations;
        // Drop levels from the coarse end when the image has fewer.
        it[it.len().saturating_sub(n)..].to_vec()
    }

    /// Aligns the observed frame ([`Odometry::write_observed`]) to `renderer`'s last render,
    /// a full-size render through `cam` (whose pose is the reference). `init` is the first
    /// guess of `T_cr` (row-major; identity when the render is at the predicted pose).
    /// `extra` buffers are copied back in the same readback (e.g. the render's touched counts
    /// and intersection count: `(buffer, bytes)` each).
    pub fn align(
        &mut self,
        renderer: &Renderer,
        cam: &Camera,
        init: &[[f64; 4]; 4],
        cfg: &OdometryConfig,
        extra: &[(&wgpu::Buffer, u64)],
    ) -> Result<OdometryResult, GpuError> {
        self.check_align(renderer, cam, cfg)?;
        let slots = self.push_uniforms(cam, cfg);
        let bind_groups = self.bind_groups(renderer, &slots);
        let layout = self.readback_layout(extra);

        let init_gpu = column_major(init);
        let state = OdometryState {
            pose: init_gpu,
            accepted: init_gpu,
            ..Default::default()
        };
        let gpu = &self.gpu;
        gpu.queue
            .write_buffer(&self.state, 0, bytemuck::bytes_of(&state));
        self.arena.upload(gpu);
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        self.encode_steps(&mut enc, &bind_groups, &slots);
        self.encode_readback(&mut enc, &layout, extra);
        let index = gpu.submit([enc.finish()]);
        let bytes = read_mapped(gpu, &self.readback, layout.size, index)?;
        Ok(parse_readback(&bytes, &layout, extra))
    }

    fn check_align(
        &self,
        renderer: &Renderer,
        cam: &Camera,
        cfg: &OdometryConfig,
    ) -> Result<(), GpuError> {
        let (w, h) = self.size();
        let stats = renderer.last_stats();
        if (cam.width, cam.height) != (w, h) || (stats.out_width, stats.out_height) != (w, h) {
            return Err(GpuError::Input(format!(
                "odometry at {w}×{h}: the camera is {}×{} and the last render {}×{}",
                cam.width, cam.height, stats.out_width, stats.out_height
            )));
        }
        if cfg.iterations.is_empty() || cfg.iterations.iter().all(|&i| i == 0) {
            return Err(GpuError::Input("odometry: no iterations".into()));
        }
        Ok(())
    }

    /// Uniform slots in a fixed order, so the bind groups `GpuContext::bind_group` cached on
    /// the first call match again (nothing is created per frame).
    fn push_uniforms(&mut self, cam: &Camera, cfg: &OdometryConfig) -> AlignSlots {
        let schedule = self.schedule(cfg);
        self.arena.reset();
        let levels: Vec<_> = (0..self.levels.len())
            .map(|l| self.arena.push(&self.params(cam, l, cfg)))
            .collect();
        let mut steps = Vec::new();
        for (l, &level_steps) in schedule
            .iter()
            .enumerate()
            .map(|(i, s)| (schedule.len() - 1 - i, s))
        {
            for step in 0..level_steps {
                let p = OdometryParams {
                    step,
                    ..self.params(cam, l, cfg)
                };
                steps.push((l, self.arena.push(&p)));
            }
        }
        AlignSlots { levels, steps }
    }

    /// The bind groups of every level's pyramid passes and every step's system and solve.
    fn bind_groups(&self, renderer: &Renderer, slots: &AlignSlots) -> AlignBindGroups {
        let gpu = &self.gpu;
        let (rgbd, t) = renderer.output_buffers();
        let pyramid: Vec<OdometryPyramidGroups> = slots
            .levels
            .iter()
            .map(|&s| {
                self.pyramid.bind(
                    gpu,
                    self.arena.binding(s),
                    &OdometryPyramidBindings {
                        rgbd_from_pixel: rgbd,
                        t_from_pixel: t,
                        observed_rgbd_from_pixel: &self.observed_rgbd_from_pixel,
                        reference_from_pixel: &self.reference_from_pixel,
                        observed_from_pixel: &self.observed_from_pixel,
                        observed_gradient_from_pixel: &self.observed_gradient_from_pixel,
                    },
                )
            })
            .collect();
        let system: Vec<wgpu::BindGroup> = slots
            .steps
            .iter()
            .map(|&(_, s)| {
                self.system.bind(
                    gpu,
                    OdometrySystemBindings {
                        params: self.arena.binding(s),
                        reference_from_pixel: &self.reference_from_pixel,
                        observed_from_pixel: &self.observed_from_pixel,
                        observed_gradient_from_pixel: &self.observed_gradient_from_pixel,
                        state: &self.state,
                        system_partial_from_workgroup: &self.system_partial_from_workgroup,
                    },
                )
            })
            .collect();
        let solve: Vec<wgpu::BindGroup> = slots
            .steps
            .iter()
            .map(|&(_, s)| {
                self.solve.bind(
                    gpu,
                    self.arena.binding(s),
                    &self.system_partial_from_workgroup,
                    &self.state,
                )
            })
            .collect();
        AlignBindGroups {
            pyramid,
            system,
            solve,
        }
    }

    /// Where the readback holds what [`Odometry::align`] returns; grows the readback buffer
    /// to hold it.
    fn readback_layout(&mut self, extra: &[(&wgpu::Buffer, u64)]) -> ReadbackLayout {
        let coarse = *self.levels.last().expect("at least one level");
        let coarse_bytes = u64::from(coarse.width * coarse.height) * 8;
        let extra_at: Vec<u64> = extra
            .iter()
            .scan(STATE_BYTES + coarse_bytes, |at, (_, b)| {
                let here = *at;
                *at += b.next_multiple_of(4);
                Some(here)
            })
            .collect();
        let extra_bytes: u64 = extra.iter().map(|(_, b)| b.next_multiple_of(4)).sum();
        let size = STATE_BYTES + coarse_bytes + extra_bytes;
        if self.readback_size < size {
            self.readback = Self::readback_buffer(&self.gpu, size);
            self.readback_size = size;
        }
        ReadbackLayout {
            coarse,
            coarse_bytes,
            extra_at,
            size,
        }
    }

    /// The pyramids, then every level's Gauss–Newton / LM steps, coarsest first: one pass.
    fn encode_steps(
        &self,
        enc: &mut wgpu::CommandEncoder,
        bind_groups: &AlignBindGroups,
        slots: &AlignSlots,
    ) {
        let AlignBindGroups {
            pyramid,
            system,
            solve,
        } = bind_groups;
        let mut pass = enc.begin_compute_pass(&Default::default());
        let px = |l: usize| self.levels[l].width * self.levels[l].height;
        self.pyramid.dispatch_base(&mut pass, &pyramid[0], px(0));
        self.pyramid
            .dispatch_gradients(&mut pass, &pyramid[0], px(0));
        for (l, groups) in pyramid.iter().enumerate().skip(1) {
            self.pyramid.dispatch_downsample(&mut pass, groups, px(l));
            self.pyramid.dispatch_gradients(&mut pass, groups, px(l));
        }
        for (i, &(l, _)) in slots.steps.iter().enumerate() {
            self.system
                .dispatch(&mut pass, &system[i], system_groups(px(l)));
            self.solve.dispatch(&mut pass, &solve[i]);
        }
    }

    /// Copies the state, the coarsest reference level and the `extra` buffers into the
    /// readback, where `layout` says.
    fn encode_readback(
        &self,
        enc: &mut wgpu::CommandEncoder,
        layout: &ReadbackLayout,
        extra: &[(&wgpu::Buffer, u64)],
    ) {
        enc.copy_buffer_to_buffer(&self.state, 0, &self.readback, 0, STATE_BYTES);
        enc.copy_buffer_to_buffer(
            &self.reference_from_pixel,
            u64::from(layout.coarse.offset) * 8,
            &self.readback,
            STATE_BYTES,
            layout.coarse_bytes,
        );
        for ((buf, bytes), &at) in extra.iter().zip(&layout.extra_at) {
            if *bytes > 0 {
                enc.copy_buffer_to_buffer(buf, 0, &self.readback, at, *bytes);
            }
        }
    }
}

/// The uniform slots of one alignment: one per pyramid level, then one per step with the
/// level it runs at.
struct AlignSlots {
    levels: Vec<Slot>,
    steps: Vec<(usize, Slot)>,
}

/// The bind groups of one alignment, in [`AlignSlots`]' order.
struct AlignBindGroups {
    pyramid: Vec<OdometryPyramidGroups>,
    system: Vec<wgpu::BindGroup>,
    solve: Vec<wgpu::BindGroup>,
}
