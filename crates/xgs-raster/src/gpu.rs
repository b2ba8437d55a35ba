//! The GPU context: adapter choice, the features and limits the kernels ask for.

use std::sync::Arc;

/// Environment variable that picks an adapter by (case-insensitive) name substring, or by
/// index as `#N` (see [`GpuContext::new`]).
pub const ADAPTER_ENV: &str = "XGS_ADAPTER";

/// `#N`: the N-th (from 0) of the most capable adapters (the best device type on the best
/// backend, as [`GpuContext::new`] ranks them), in PCI bus order where wgpu reports it: the
/// index a scheduler's GPU id (Ray, Slurm, `CUDA_VISIBLE_DEVICES`) names on a host of
/// identical GPUs, where names cannot tell them apart. `None` when `wanted` is not `#N`.
fn pick_by_index(all: &[wgpu::AdapterInfo], wanted: &str) -> Option<Result<usize, String>> {
    let n: usize = match wanted.strip_prefix('#')?.trim().parse() {
        Ok(n) => n,
        Err(_) => return Some(Err(format!("{wanted:?} is not #N with N an index from 0"))),
    };
    let best = all.iter().min_by_key(|i| (rank(i), i.backend as u32))?;
    let mut same: Vec<usize> = (0..all.len())
        .filter(|&i| all[i].device_type == best.device_type && all[i].backend == best.backend)
        .collect();
    // Stable: without bus ids (empty strings) the enumeration order stands.
    same.sort_by(|&a, &b| all[a].device_pci_bus_id.cmp(&all[b].device_pci_bus_id));
    Some(same.get(n).copied().ok_or_else(|| {
        format!(
            "{wanted}: there are {} {:?} adapters on {:?}",
            same.len(),
            best.device_type,
            best.backend
        )
    }))
}

/// What can go wrong on the GPU side: no adapter, no device, a failed readback, bad input.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error(
        "no GPU adapter found (wgpu saw none; on a machine without a GPU install Mesa's lavapipe: apt-get install mesa-vulkan-drivers)"
    )]
    /// wgpu found no adapter at all.
    NoAdapter,
    #[error("no adapter matches {wanted:?}; available: {available}")]
    /// No adapter's name contains the one asked for (see [`ADAPTER_ENV`]).
    NoMatch {
        /// The name asked for.
        wanted: String,
        /// The adapters there are.
        available: String,
    },
    #[error("device request failed on {adapter}: {source}")]
    /// The adapter refused a device with the features and limits xgs asks for.
    Device {
        /// The adapter.
        adapter: String,
        /// wgpu's reason.
        #[source]
        source: wgpu::RequestDeviceError,
    },
    #[error("GPU readback failed: {0}")]
    /// Mapping a buffer for reading failed.
    Readback(String),
    #[error("invalid input: {0}")]
    /// The caller's input is inconsistent or out of range; nothing was dispatched.
    Input(String),
}

/// One device and queue, shared (cheaply cloned) by every kernel and thread.
#[derive(Clone)]
pub struct GpuContext {
    /// The device every buffer and pipeline of this context lives on.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The adapter it came from.
    pub info: Arc<wgpu::AdapterInfo>,
    /// The optional features that were granted (the kernels pick paths by them).
    pub features: wgpu::Features,
    /// The limits that were requested: the adapter's own where buffers may grow large.
    pub limits: wgpu::Limits,
}

/// A short description of one adapter, for `xgs info` and error messages.
pub fn describe(info: &wgpu::AdapterInfo) -> String {
    format!(
        "{} ({:?}, {:?}, driver {} {})",
        info.name, info.backend, info.device_type, info.driver, info.driver_info
    )
}

fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

/// Every adapter wgpu can see.
pub fn adapters() -> Vec<wgpu::Adapter> {
    pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()))
}

/// Features the kernels use when the adapter has them.
fn wanted_features() -> wgpu::Features {
    wgpu::Features::SHADER_FLOAT32_ATOMIC
        | wgpu::Features::SUBGROUP
        | wgpu::Features::TIMESTAMP_QUERY
        | wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS
}

fn rank(info: &wgpu::AdapterInfo) -> u32 {
    match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    }
}

impl GpuContext {
    /// Opens the adapter named by `wanted` (substring, or `#N` for the N-th of the most
    /// capable adapters in PCI bus order), else by `$XGS_ADAPTER`, else the most capable one
    /// (discrete before integrated before CPU).
    pub fn new(wanted: Option<&str>) -> Result<GpuContext, GpuError> {
        let env = std::env::var(ADAPTER_ENV).ok().filter(|s| !s.is_empty());
        let wanted = wanted.map(str::to_owned).or(env);
        let mut all = adapters();
        if all.is_empty() {
            return Err(GpuError::NoAdapter);
        }
        all.sort_by_key(|a| rank(&a.get_info()));
        let infos: Vec<wgpu::AdapterInfo> = all.iter().map(|a| a.get_info()).collect();
        let adapter = match &wanted {
            Some(w) if w.starts_with('#') => match pick_by_index(&infos, w) {
                Some(Ok(i)) => all.swap_remove(i),
                Some(Err(why)) => {
                    return Err(GpuError::NoMatch {
                        wanted: w.clone(),
                        available: why,
                    });
                }
                None => return Err(GpuError::NoAdapter),
            },
            Some(w) => {
                let lw = w.to_lowercase();
                let pos = all
                    .iter()
                    .position(|a| a.get_info().name.to_lowercase().contains(&lw));
                match pos {
                    Some(p) => all.swap_remove(p),
                    None => {
                        let available = all
                            .iter()
                            .map(|a| a.get_info().name)
                            .collect::<Vec<_>>()
                            .join(", ");
                        return Err(GpuError::NoMatch {
                            wanted: w.clone(),
                            available,
                        });
                    }
                }
            }
            None => all.swap_remove(0),
        };
        let info = adapter.get_info();
        let features = adapter.features() & wanted_features();
        let al = adapter.limits();
        let limits = wgpu::Limits {
            max_storage_buffers_per_shader_stage: al.max_storage_buffers_per_shader_stage.min(16),
            max_storage_buffer_binding_size: al.max_storage_buffer_binding_size,
            max_buffer_size: al.max_buffer_size,
            max_compute_workgroup_storage_size: al.max_compute_workgroup_storage_size,
            max_compute_workgroups_per_dimension: al.max_compute_workgroups_per_dimension,
            ..wgpu::Limits::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("xgs"),
            required_features: features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|source| GpuError::Device {
            adapter: describe(&info),
            source,
        })?;
        Ok(GpuContext {
            device,
            queue,
            info: Arc::new(info),
            features,
            limits,
        })
    }

    /// Whether float atomics are there (the backward's fast accumulation path).
    pub fn has_f32_atomics(&self) -> bool {
        self.features
            .contains(wgpu::Features::SHADER_FLOAT32_ATOMIC)
    }

    /// Whether GPU timestamps are there (for [`crate::Renderer::last_gpu_times`]).
    pub fn has_timestamps(&self) -> bool {
        self.features.contains(
            wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS,
        )
    }

    /// One line naming the adapter, for logs and benchmark headers.
    pub fn describe(&self) -> String {
        describe(&self.info)
    }

    /// Blocks until all submitted work is done.
    pub fn wait(&self) {
        let _ = self.device.poll(wgpu::PollType::wait_indefinitely());
    }

    /// Copies `buffer[..size]` back to the host (blocking).
    pub fn read_buffer(&self, buffer: &wgpu::Buffer, size: u64) -> Result<Vec<u8>, GpuError> {
        if size == 0 {
            return Ok(Vec::new());
        }
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(buffer, 0, &staging, 0, size);
        self.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.wait();
        rx.recv()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let data = slice
            .get_mapped_range()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .to_vec();
        staging.unmap();
        Ok(data)
    }

    /// Reads a buffer of plain values.
    pub fn read<T: bytemuck::Pod>(
        &self,
        buffer: &wgpu::Buffer,
        len: usize,
    ) -> Result<Vec<T>, GpuError> {
        let bytes = self.read_buffer(buffer, (len * std::mem::size_of::<T>()) as u64)?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    }
}
