//! What every kernel host is built from: a kernel's WGSL composed behind the shared preamble,
//! its compiled pipelines (one, or one per variant), bind groups and dispatch grids.

use std::collections::HashMap;
use std::hash::Hash;

use super::layout::wgsl_preamble;
use crate::arena::UniformArena;
use crate::gpu::GpuContext;

/// Source of one shader file in `shaders/` (`build.rs` says where that folder is, inside the
/// packaged crate or the workspace).
macro_rules! shader_source {
    ($name:literal) => {
        include_str!(concat!(env!("XGS_SHADER_DIR"), "/", $name, ".wgsl"))
    };
}
pub(crate) use shader_source;

/// The full WGSL of a kernel: its `enable` directives (WGSL wants them first), the generated
/// preamble (shared structs and constants), the shared helpers of `shaders/prelude.wgsl`, then
/// the kernel's own code.
pub fn compose(source: &str) -> String {
    let (directives, body): (Vec<&str>, Vec<&str>) = source
        .lines()
        .partition(|l| l.trim_start().starts_with("enable "));
    format!(
        "{}\n{}\n{}\n{}",
        directives.join("\n"),
        wgsl_preamble(),
        shader_source!("prelude"),
        body.join("\n")
    )
}

/// Compiles `source` behind the shared struct preamble.
pub(crate) fn shader(gpu: &GpuContext, name: &str, source: &str) -> wgpu::ShaderModule {
    let full = compose(source);
    gpu.device
        .create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(name),
            source: wgpu::ShaderSource::Wgsl(full.into()),
        })
}

pub(crate) fn pipeline(
    gpu: &GpuContext,
    module: &wgpu::ShaderModule,
    entry: &str,
) -> wgpu::ComputePipeline {
    gpu.device
        .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: None,
            module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        })
}

/// A bind group whose entries are bindings 0, 1, 2, … in order (cached by the context: the
/// same pipeline and buffers give the same group without a new creation).
pub(crate) fn bind(
    gpu: &GpuContext,
    pipeline: &wgpu::ComputePipeline,
    resources: &[wgpu::BindingResource],
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry> = resources
        .iter()
        .enumerate()
        .map(|(i, r)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource: r.clone(),
        })
        .collect();
    gpu.bind_group(pipeline, &entries)
}

/// A bind group with explicit binding numbers (for entry points that use a subset).
pub(crate) fn bind_numbered(
    gpu: &GpuContext,
    pipeline: &wgpu::ComputePipeline,
    resources: &[(u32, wgpu::BindingResource)],
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry> = resources
        .iter()
        .map(|(i, r)| wgpu::BindGroupEntry {
            binding: *i,
            resource: r.clone(),
        })
        .collect();
    gpu.bind_group(pipeline, &entries)
}

/// Workgroup grid for `groups` workgroups: 2D once past the per-dimension limit. Kernels
/// linearise it as `x + y·num_workgroups.x`.
pub(crate) fn grid(groups: u32) -> (u32, u32) {
    const MAX_X: u32 = 32768;
    if groups <= MAX_X {
        (groups.max(1), 1)
    } else {
        (MAX_X, groups.div_ceil(MAX_X))
    }
}

/// Records `pipeline` with bind group `bg` over `groups` workgroups, laid out by [`grid`].
pub(crate) fn dispatch(
    pass: &mut wgpu::ComputePass,
    pipeline: &wgpu::ComputePipeline,
    bg: &wgpu::BindGroup,
    groups: u32,
) {
    dispatch_xy(pass, pipeline, bg, grid(groups));
}

/// Records `pipeline` with bind group `bg` over an `(x, y)` grid of workgroups the kernel reads
/// as 2D (output tiles, sample tiles).
pub(crate) fn dispatch_xy(
    pass: &mut wgpu::ComputePass,
    pipeline: &wgpu::ComputePipeline,
    bg: &wgpu::BindGroup,
    (x, y): (u32, u32),
) {
    pass.set_pipeline(pipeline);
    pass.set_bind_group(0, bg, &[]);
    pass.dispatch_workgroups(x, y, 1);
}

/// A bind group of `pipeline` whose binding 0 is `params`, alone in the refilled `arena` (the
/// kernel's own uniform; later pushes may follow it), ahead of `buffers` (bindings 1, 2, …).
pub(crate) fn bind_with_uniform<T: bytemuck::Pod>(
    gpu: &GpuContext,
    pipeline: &wgpu::ComputePipeline,
    arena: &mut UniformArena,
    params: &T,
    buffers: &[&wgpu::Buffer],
) -> wgpu::BindGroup {
    arena.reset();
    let slot = arena.push(params);
    let resources: Vec<wgpu::BindingResource> = std::iter::once(arena.binding(slot))
        .chain(buffers.iter().map(|b| b.as_entire_binding()))
        .collect();
    bind(gpu, pipeline, &resources)
}

/// A kernel that is one `main` dispatch with its own uniform (densify_stats, isotropic,
/// relevance): its pipeline and the one-slot arena the uniform lives in.
pub(crate) struct UniformKernel {
    pipeline: wgpu::ComputePipeline,
    arena: UniformArena,
}

impl UniformKernel {
    /// Compiles `source`'s `main`; `name` is the kernel's (the shader module's label).
    pub(crate) fn new(gpu: &GpuContext, name: &str, source: &str) -> Self {
        UniformKernel {
            pipeline: pipeline(gpu, &shader(gpu, name, source), "main"),
            arena: UniformArena::new(gpu, 1),
        }
    }

    /// The kernel's pipeline (for hosts that also bind it to a caller's uniform).
    pub(crate) fn pipeline(&self) -> &wgpu::ComputePipeline {
        &self.pipeline
    }

    /// [`bind_with_uniform`], queues the uniform and records `groups` workgroups in a new pass
    /// of `enc`. The next call refills the same slot, so `enc` must be submitted first.
    pub(crate) fn encode<T: bytemuck::Pod>(
        &mut self,
        gpu: &GpuContext,
        enc: &mut wgpu::CommandEncoder,
        params: &T,
        buffers: &[&wgpu::Buffer],
        groups: u32,
    ) {
        let bg = bind_with_uniform(gpu, &self.pipeline, &mut self.arena, params, buffers);
        self.arena.upload(gpu);
        let mut pass = enc.begin_compute_pass(&Default::default());
        dispatch(&mut pass, &self.pipeline, &bg, groups);
    }
}

/// The pipelines of one kernel's variants (a host-substituted width, tile side, strategy), each
/// compiled on first use.
pub(crate) struct Variants<K> {
    name: &'static str,
    pipelines: HashMap<K, wgpu::ComputePipeline>,
}

impl<K: Eq + Hash> Variants<K> {
    /// None compiled yet; `name` is the kernel's (the shader module's label).
    pub(crate) fn new(name: &'static str) -> Self {
        Variants {
            name,
            pipelines: HashMap::new(),
        }
    }

    /// The `main` pipeline of variant `key`, compiling `source()` the first time.
    pub(crate) fn get(
        &mut self,
        gpu: &GpuContext,
        key: K,
        source: impl FnOnce() -> String,
    ) -> &wgpu::ComputePipeline {
        let name = self.name;
        self.pipelines
            .entry(key)
            .or_insert_with(|| pipeline(gpu, &shader(gpu, name, &source()), "main"))
    }
}
