//! The optimiser both kinds of step run on: the renderer, gradients, loss kernels, Adam moments
//! and loss history it keeps on the GPU, sized for a map and resized with it.

use super::inputs::Target;
use crate::arena::UniformArena;
use crate::gpu::{GpuContext, GpuError};
use crate::kernels::adam::AdamConfig;
use crate::kernels::adam::{Adam, AdamState};
use crate::kernels::buffers::storage;
use crate::kernels::densify_stats::DensifyStats;
use crate::kernels::gaussians::{GpuGaussians, GpuGradients};
use crate::kernels::isotropic::Isotropic;
use crate::kernels::loss_rgbd::LossRgbdConfig;
use crate::kernels::loss_rgbd::{LossRgbd, LossRgbdBindings, loss_params};
use crate::kernels::params::camera_pose;
use crate::kernels::pose_update::PoseUpdate;
use crate::kernels::reduce_sum::{LossHistory, ReduceSum, partial_count, reduce_params};
use crate::renderer::Renderer;
use crate::scene::{Camera, RenderOptions, sh_coeffs};

/// Adam over the Gaussians or the pose, with the renderer, gradients, loss and moments it needs
/// kept on the GPU between steps.
pub struct Optimizer {
    /// The renderer it steps through (GPU-driven; see the module docs).
    pub renderer: Renderer,
    pub(super) grads: GpuGradients,
    /// Adam moments of means, quats, log_scales, opacity_logits, sh, features.
    pub(super) states: [AdamState; 6],
    pub(super) pose_state: AdamState,
    /// The pose moments are to be cleared by the next pose step's submission.
    pub(super) pose_reset_pending: bool,
    /// The buffer [`Optimizer::pose_buffer`] hands out, made on first use.
    pub(super) pose: Option<wgpu::Buffer>,
    pub(super) tau: wgpu::Buffer,
    loss: LossRgbd,
    reduce: ReduceSum,
    pub(super) adam: Adam,
    pub(super) isotropic: Isotropic,
    pub(super) isotropic_weight: f32,
    pub(super) densify: DensifyStats,
    /// Mapping steps accumulate densification statistics (off: nothing dispatched).
    pub(super) collect_densify_stats: bool,
    /// `(Σ‖dL/d xy_ndc‖, views)` per Gaussian over the mapping steps since the last resize
    /// (or [`Optimizer::reset_densify_stats`]).
    pub(super) densify_stats_from_gaussian: wgpu::Buffer,
    pub(super) pose_update: PoseUpdate,
    history: LossHistory,
    partials: wgpu::Buffer,
    arena: UniformArena,
    pub(super) adam_cfg: AdamConfig,
    pub(super) gaussian_steps: u32,
    pub(super) pose_steps: u32,
    pub(super) iteration: u64,
}

impl Optimizer {
    /// An optimiser for `g` seen by `cam` with `opts` (the render used to size buffers).
    pub fn new(
        gpu: &GpuContext,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
    ) -> Result<Optimizer, GpuError> {
        let mut renderer = Renderer::new(gpu);
        let isects = renderer.render_gpu(g, cam, opts)?.intersections;
        renderer.set_gpu_driven(Some(isects * 2 + 4096));
        let (w, h) = opts.output_size(cam);
        let n = g.len;
        let fv = g.feature_vec4s();
        Ok(Optimizer {
            grads: GpuGradients::new(gpu, g),
            states: [
                AdamState::new(gpu, n * 4),
                AdamState::new(gpu, n * 4),
                AdamState::new(gpu, n * 4),
                AdamState::new(gpu, n),
                AdamState::new(gpu, n * sh_coeffs(g.sh_degree) as u32 * 3),
                AdamState::new(gpu, n * fv * 4),
            ],
            pose_state: AdamState::new(gpu, 6),
            pose_reset_pending: false,
            pose: None,
            tau: storage(gpu, "tau", 32),
            loss: LossRgbd::new(gpu),
            reduce: ReduceSum::new(gpu),
            adam: Adam::new(gpu),
            isotropic: Isotropic::new(gpu),
            isotropic_weight: 0.0,
            densify: DensifyStats::new(gpu),
            collect_densify_stats: false,
            densify_stats_from_gaussian: storage(
                gpu,
                "densify_stats_from_gaussian",
                u64::from(n.max(1)) * 8,
            ),
            pose_update: PoseUpdate::new(gpu),
            history: LossHistory::new(gpu),
            partials: storage(
                gpu,
                "loss_partial_from_workgroup",
                partial_count(w * h) as u64 * 4,
            ),
            arena: UniformArena::new(gpu, 16),
            adam_cfg: AdamConfig::default(),
            gaussian_steps: 0,
            pose_steps: 0,
            iteration: 0,
            renderer,
        })
    }

    /// Re-sizes the optimiser for a map whose Gaussians changed (insertion, pruning): new
    /// gradient buffers and Adam moments (zeroed — indices no longer mean the same Gaussians,
    /// and MonoGS too restarts the moments of a densified map), and the intersection capacity
    /// re-measured with one exact render from `cam`.
    pub fn resize(
        &mut self,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
    ) -> Result<(), GpuError> {
        let gpu = self.renderer.gpu.clone();
        let n = g.len;
        self.renderer.set_gpu_driven(None);
        let isects = self.renderer.render_gpu(g, cam, opts)?.intersections;
        self.renderer.set_gpu_driven(Some(isects * 2 + 4096));
        // The old gradients and moments go now, not when their cached bind groups age out.
        let gr = &self.grads;
        let mut old = vec![
            &gr.means,
            &gr.quats,
            &gr.log_scales,
            &gr.opacity_logits,
            &gr.sh,
            &gr.features,
            &gr.pose,
        ];
        old.extend(self.states.iter().flat_map(|s| [&s.m, &s.v]));
        old.push(&self.densify_stats_from_gaussian);
        gpu.forget_bind_groups(&old);
        self.densify_stats_from_gaussian =
            storage(&gpu, "densify_stats_from_gaussian", u64::from(n.max(1)) * 8);
        self.grads = GpuGradients::new(&gpu, g);
        let fv = g.feature_vec4s();
        self.states = [
            AdamState::new(&gpu, n * 4),
            AdamState::new(&gpu, n * 4),
            AdamState::new(&gpu, n * 4),
            AdamState::new(&gpu, n),
            AdamState::new(&gpu, n * sh_coeffs(g.sh_degree) as u32 * 3),
            AdamState::new(&gpu, n * fv * 4),
        ];
        self.gaussian_steps = 0;
        Ok(())
    }

    /// Whether mapping steps that move the means accumulate densification statistics
    /// (default off).
    pub fn set_collect_densify_stats(&mut self, on: bool) {
        self.collect_densify_stats = on;
    }

    /// The densification statistics `(Σ‖dL/d xy_ndc‖, views)` per Gaussian, accumulated by
    /// every mapping step that moved the means since the last resize or reset while
    /// collection is on (a blocking readback of 8 bytes per Gaussian).
    pub fn read_densify_stats(&self) -> Result<Vec<[f32; 2]>, GpuError> {
        self.renderer
            .gpu
            .read::<[f32; 2]>(&self.densify_stats_from_gaussian, self.grads.len as usize)
    }

    /// Zeroes the densification statistics.
    pub fn reset_densify_stats(&self) {
        let gpu = &self.renderer.gpu;
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&self.densify_stats_from_gaussian, 0, None);
        gpu.submit([enc.finish()]);
    }

    /// Weight of the isotropic scale regulariser mapping steps add (MonoGS: 10; default 0).
    pub fn set_isotropic_weight(&mut self, weight: f32) {
        self.isotropic_weight = weight;
    }

    /// Gaussians the optimiser is sized for.
    pub fn len(&self) -> u32 {
        self.grads.len
    }

    /// Whether it is sized for no Gaussians.
    pub fn is_empty(&self) -> bool {
        self.grads.len == 0
    }

    /// Loss → loss value into the history → (backward follows), recorded into `enc`; its
    /// uniforms are queued here.
    fn encode_loss(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        target: &Target,
        cfg: &LossRgbdConfig,
    ) -> Result<(), GpuError> {
        let gpu = self.renderer.gpu.clone();
        let stats = self.renderer.last_stats();
        if (stats.out_width, stats.out_height) != (target.width, target.height) {
            return Err(GpuError::Input(format!(
                "target is {}×{}, render is {}×{}",
                target.width, target.height, stats.out_width, stats.out_height
            )));
        }
        let px = target.width * target.height;
        self.arena.reset();
        let lp = self
            .arena
            .push(&loss_params(cfg, px, target.weight.is_some()));
        let rp = self
            .arena
            .push(&reduce_params(partial_count(px), self.iteration, false));
        let bufs = self.renderer.pixel_buffers();
        let loss_bg = self.loss.bind(
            &gpu,
            LossRgbdBindings {
                params: self.arena.binding(lp),
                rgbd_from_pixel: bufs.rgbd,
                t_from_pixel: bufs.t,
                target_rgbd_from_pixel: &target.rgbd,
                weight_from_pixel: target.weight.as_ref(),
                v_rgbd_from_pixel: bufs.v_rgbd,
                v_alpha_from_pixel: bufs.v_alpha,
                loss_partial_from_workgroup: &self.partials,
            },
        );
        let reduce_bg =
            self.reduce
                .bind(&gpu, self.arena.binding(rp), &self.partials, &self.history);
        self.arena.upload(&gpu);
        // An RGB-D loss leaves the feature channels untouched: their gradient is zero.
        enc.clear_buffer(bufs.v_features, 0, None);
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.loss.dispatch(&mut pass, &loss_bg, px);
            self.reduce.dispatch(&mut pass, &reduce_bg);
        }
        Ok(())
    }

    /// Render → loss → backward of one step, recorded into `enc` (the optimiser step follows
    /// in the same encoder: one submission per iteration).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn encode_render_loss_backward(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        g: &GpuGaussians,
        cam: &Camera,
        opts: &RenderOptions,
        pose: Option<&wgpu::Buffer>,
        target: &Target,
        loss: &LossRgbdConfig,
        pose_only: bool,
    ) -> Result<(), GpuError> {
        let gpu = self.renderer.gpu.clone();
        let pose = match pose {
            Some(p) => p.clone(),
            None => {
                let own = self.renderer.own_pose().clone();
                gpu.queue
                    .write_buffer(&own, 0, bytemuck::bytes_of(&camera_pose(cam)));
                own
            }
        };
        let capacity = self.renderer.gpu_driven_capacity();
        self.renderer
            .encode_render(enc, g, cam, opts, &pose, capacity)?;
        self.encode_loss(enc, target, loss)?;
        self.renderer
            .encode_backward(enc, g, &self.grads, pose_only)?;
        Ok(())
    }

    /// Iterations run so far (the loss of iteration `i` is in history slot `i % 64`).
    pub fn iterations(&self) -> u64 {
        self.iteration
    }

    /// Reads the loss history back: the losses of the last `min(iterations, 64)` iterations,
    /// oldest first. Also grows the intersection capacity if a render overflowed it.
    pub fn sync(&mut self) -> Result<Vec<f32>, GpuError> {
        let gpu = self.renderer.gpu.clone();
        let ring = self.history.read(&gpu)?;
        let count = self.renderer.read_isect_count()?;
        let cap = self.renderer.gpu_driven_capacity().unwrap_or(u32::MAX);
        if count > cap {
            self.renderer.set_gpu_driven(Some(count * 2));
        }
        let n = self.iteration.min(LossHistory::SLOTS as u64);
        Ok((self.iteration - n..self.iteration)
            .map(|i| ring[LossHistory::slot(i) as usize])
            .collect())
    }
}
