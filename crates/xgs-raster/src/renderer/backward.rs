//! The backward pass: pixel gradients in, Gaussian and pose gradients out.

use super::Renderer;
use crate::arena::Slot;
use crate::gpu::GpuError;
use crate::kernels::gaussians::{GpuGaussians, GpuGradients};
use crate::kernels::layout::{RenderParams, SortParams};
use crate::kernels::project_backward::{ProjectBackward, ProjectBackwardBindings};
use crate::kernels::rasterize_backward::RasterizeBackwardBindings;
use crate::scene::{Camera, Gradients, OutputGrads, RenderOptions};

/// The backward's bind groups: rasterize backward, project backward and its pose reduction.
struct BackwardBindGroups {
    raster: wgpu::BindGroup,
    project: wgpu::BindGroup,
    reduce: wgpu::BindGroup,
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

    /// The last render's splats and the last backward's splat gradients (8 floats per
    /// Gaussian), for kernels that follow the backward in the same submission.
    pub(crate) fn splat_gradient_buffers(&self) -> (&wgpu::Buffer, &wgpu::Buffer) {
        (self.splats.get(), self.v_splat_from_gaussian.get())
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
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        self.encode_backward(&mut enc, g, grads, pose_only)?;
        self.arena.upload(&gpu);
        gpu.submit([enc.finish()]);
        Ok(())
    }

    /// Records [`Renderer::backward_gpu`]'s work into `enc` (after the render and loss of the
    /// same submission, or after a submitted render) without submitting; the caller runs
    /// [`Renderer::upload_uniforms`] before submitting `enc`.
    pub(crate) fn encode_backward(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        g: &GpuGaussians,
        grads: &GpuGradients,
        pose_only: bool,
    ) -> Result<(), GpuError> {
        if g.len != self.last_params.num_gaussians || grads.len != g.len {
            return Err(GpuError::Input(
                "backward: Gaussians differ from the last render".into(),
            ));
        }
        let partials = self.ensure_backward_buffers(g);
        // After the forward's slots: the render may still be unsubmitted in the same encoder.
        self.arena.truncate(self.forward_mark);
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
        let bind_groups = self.bind_backward(g, grads, &params, params_slot, reduce_slot);
        self.write_timestamp(enc, 4);
        self.encode_backward_passes(enc, &bind_groups, g, grads, &params);
        self.write_timestamp(enc, 5);
        if let Some((qs, resolve, host)) = &self.timestamps {
            enc.resolve_query_set(qs, 4..6, resolve, 256);
            enc.copy_buffer_to_buffer(resolve, 256, host, 32, 16);
        }
        Ok(())
    }

    /// Grows the pixel and Gaussian gradient buffers to the last render's sizes; returns the
    /// number of per-workgroup pose partials the project backward writes.
    fn ensure_backward_buffers(&mut self, g: &GpuGaussians) -> u32 {
        let gpu = &self.gpu;
        let n = g.len;
        let px = (self.last.out_width * self.last.out_height) as u64;
        self.v_rgbd_from_pixel.ensure(gpu, px);
        self.v_alpha_from_pixel.ensure(gpu, px);
        self.v_features_from_pixel
            .ensure(gpu, px * g.feature_vec4s().max(1) as u64);
        self.v_splat_from_gaussian.ensure(gpu, n as u64);
        self.v_rgb_from_gaussian.ensure(gpu, n as u64);
        let (gx, gy) = crate::kernels::pipeline::grid(ProjectBackward::workgroups(n));
        let partials = gx * gy;
        self.v_pose_from_workgroup.ensure(gpu, partials as u64);
        partials
    }

    fn bind_backward(
        &mut self,
        g: &GpuGaussians,
        grads: &GpuGradients,
        params: &RenderParams,
        params_slot: Slot,
        reduce_slot: Slot,
    ) -> BackwardBindGroups {
        let gpu = &self.gpu;
        let pose = self.last_pose.as_ref().unwrap_or(&self.own_pose);
        let raster = self.raster_backward.bind(
            gpu,
            g.feature_vec4s(),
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
        let project = self.project_backward.bind(
            gpu,
            ProjectBackwardBindings {
                params: self.arena.binding(params_slot),
                means: &g.means,
                quats: &g.quats,
                log_scales: &g.log_scales,
                camera: pose,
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
        let reduce = self.project_backward.bind_reduce(
            gpu,
            self.arena.binding(reduce_slot),
            self.v_pose_from_workgroup.get(),
            &grads.pose,
        );
        BackwardBindGroups {
            raster,
            project,
            reduce,
        }
    }

    fn encode_backward_passes(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        bind_groups: &BackwardBindGroups,
        g: &GpuGaussians,
        grads: &GpuGradients,
        params: &RenderParams,
    ) {
        let n = g.len;
        enc.clear_buffer(self.v_splat_from_gaussian.get(), 0, Some(n as u64 * 32));
        enc.clear_buffer(self.v_rgb_from_gaussian.get(), 0, Some(n as u64 * 16));
        enc.clear_buffer(&grads.features, 0, None);
        let mut pass = enc.begin_compute_pass(&Default::default());
        self.raster_backward.dispatch(
            &self.gpu,
            &mut pass,
            g.feature_vec4s(),
            params.tile_size,
            &bind_groups.raster,
            (params.tiles_x, params.tiles_y),
        );
        self.project_backward
            .dispatch(&mut pass, &bind_groups.project, &bind_groups.reduce, n);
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
