//! The GPU context: adapter choice, the features and limits the kernels ask for, and the one
//! door every buffer, bind group and submission of xgs goes through (so they can be counted,
//! and bind groups and readback buffers reused instead of made per call).

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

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

/// How much host-side work the context has done since it was made: what the hot path must not
/// do per frame. Differences of two readings (`after - before`) count a span of work.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GpuCounters {
    /// Queue submissions (readbacks included: each is one).
    pub submissions: u64,
    /// Buffers created (readback staging buffers included).
    pub buffers_created: u64,
    /// Bind groups created (cache hits of [`GpuContext::bind_group`] are not creations).
    pub bind_groups_created: u64,
}

impl std::ops::Sub for GpuCounters {
    type Output = GpuCounters;
    fn sub(self, rhs: GpuCounters) -> GpuCounters {
        GpuCounters {
            submissions: self.submissions.saturating_sub(rhs.submissions),
            buffers_created: self.buffers_created.saturating_sub(rhs.buffers_created),
            bind_groups_created: self
                .bind_groups_created
                .saturating_sub(rhs.bind_groups_created),
        }
    }
}

/// A bind group's identity: its pipeline and, per binding, the buffer and range. Holding the
/// buffers (cheap handles) keeps their ids from being reused while the entry lives.
#[derive(Clone, PartialEq, Eq, Hash)]
struct BindKey {
    pipeline: wgpu::ComputePipeline,
    entries: Vec<(u32, wgpu::Buffer, u64, Option<u64>)>,
}

/// Bind groups of recent calls. Bounded: an entry keeps its buffers alive, so entries unused
/// for [`BIND_CACHE_WINDOW`] lookups are dropped (a reallocated buffer's old groups go then).
#[derive(Default)]
struct BindCache {
    map: HashMap<BindKey, (wgpu::BindGroup, u64)>,
    clock: u64,
    swept: u64,
}

/// Lookups an unused bind group survives: a few hundred renders' worth, so renders that
/// alternate between sizes (tracking grids, full-size checks, mapping) all stay cached.
const BIND_CACHE_WINDOW: u64 = 1 << 14;

/// Readback buffers kept for reuse (beyond this many, returned ones are dropped).
const STAGING_KEPT: usize = 16;

thread_local! {
    /// This thread's share of every context's counters: the tracker and the mapper share a
    /// context from two threads, and each needs its own numbers.
    static THREAD_COUNTERS: std::cell::Cell<GpuCounters> =
        const { std::cell::Cell::new(GpuCounters { submissions: 0, buffers_created: 0, bind_groups_created: 0 }) };
}

fn count_on_thread(f: impl FnOnce(&mut GpuCounters)) {
    THREAD_COUNTERS.with(|c| {
        let mut v = c.get();
        f(&mut v);
        c.set(v);
    });
}

#[derive(Default)]
struct Shared {
    submissions: AtomicU64,
    buffers_created: AtomicU64,
    bind_groups_created: AtomicU64,
    bind_cache: Mutex<BindCache>,
    /// Free `MAP_READ | COPY_DST` buffers, taken by a readback and given back after it.
    staging: Mutex<Vec<wgpu::Buffer>>,
    /// Each thread's latest submission, for [`GpuContext::wait_own`].
    latest: Mutex<HashMap<std::thread::ThreadId, wgpu::SubmissionIndex>>,
}

/// One device and queue, shared (cheaply cloned) by every kernel and thread.
///
/// Create buffers, bind groups and submissions through [`GpuContext::create_buffer`],
/// [`GpuContext::bind_group`] / [`GpuContext::create_bind_group`] and [`GpuContext::submit`]
/// rather than through `device` and `queue`: those count them ([`GpuContext::counters`]) and
/// the bind group cache lives there.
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
    shared: Arc<Shared>,
}

/// Whether adapters of this type run on the CPU (lavapipe / llvmpipe, SwiftShader, WARP).
pub fn is_cpu_device(t: wgpu::DeviceType) -> bool {
    t == wgpu::DeviceType::Cpu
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
            shared: Arc::default(),
        })
    }

    /// What this context (and every clone of it) has created and submitted so far.
    pub fn counters(&self) -> GpuCounters {
        let s = &self.shared;
        GpuCounters {
            submissions: s.submissions.load(Ordering::Relaxed),
            buffers_created: s.buffers_created.load(Ordering::Relaxed),
            bind_groups_created: s.bind_groups_created.load(Ordering::Relaxed),
        }
    }

    /// What the calling thread has created and submitted so far, on any context: the
    /// tracking thread's own work while a mapping thread shares the context.
    pub fn thread_counters(&self) -> GpuCounters {
        THREAD_COUNTERS.with(|c| c.get())
    }

    /// Creates a buffer (counted).
    pub fn create_buffer(&self, desc: &wgpu::BufferDescriptor) -> wgpu::Buffer {
        self.shared.buffers_created.fetch_add(1, Ordering::Relaxed);
        count_on_thread(|c| c.buffers_created += 1);
        self.device.create_buffer(desc)
    }

    /// Creates a bind group (counted, not cached: for layouts [`GpuContext::bind_group`]
    /// cannot key, e.g. textures).
    pub fn create_bind_group(&self, desc: &wgpu::BindGroupDescriptor) -> wgpu::BindGroup {
        self.shared
            .bind_groups_created
            .fetch_add(1, Ordering::Relaxed);
        count_on_thread(|c| c.bind_groups_created += 1);
        self.device.create_bind_group(desc)
    }

    /// The bind group of `pipeline`'s group 0 with these entries, made once and then reused
    /// for as long as the same buffers and ranges are bound. Entries that are not buffers are
    /// not cached (a new group each call).
    pub fn bind_group(
        &self,
        pipeline: &wgpu::ComputePipeline,
        entries: &[wgpu::BindGroupEntry],
    ) -> wgpu::BindGroup {
        let mut key = BindKey {
            pipeline: pipeline.clone(),
            entries: Vec::with_capacity(entries.len()),
        };
        for e in entries {
            match &e.resource {
                wgpu::BindingResource::Buffer(b) => key.entries.push((
                    e.binding,
                    b.buffer.clone(),
                    b.offset,
                    b.size.map(|s| s.get()),
                )),
                _ => return self.make_bind_group(pipeline, entries),
            }
        }
        let mut cache = self
            .shared
            .bind_cache
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        cache.clock += 1;
        let now = cache.clock;
        if let Some((bg, used)) = cache.map.get_mut(&key) {
            *used = now;
            return bg.clone();
        }
        let bg = self.make_bind_group(pipeline, entries);
        if now - cache.swept >= BIND_CACHE_WINDOW {
            cache
                .map
                .retain(|_, (_, used)| now - *used < BIND_CACHE_WINDOW);
            cache.swept = now;
        }
        cache.map.insert(key, (bg.clone(), now));
        bg
    }

    /// Drops the cached bind groups that bind any of `buffers`, so that buffers their owner
    /// is replacing (a grown scratch buffer, the gradients of a resized map) are freed now
    /// rather than when their groups age out of the cache.
    pub fn forget_bind_groups(&self, buffers: &[&wgpu::Buffer]) {
        if buffers.is_empty() {
            return;
        }
        let mut cache = self
            .shared
            .bind_cache
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        cache
            .map
            .retain(|k, _| !k.entries.iter().any(|(_, b, _, _)| buffers.contains(&b)));
    }

    fn make_bind_group(
        &self,
        pipeline: &wgpu::ComputePipeline,
        entries: &[wgpu::BindGroupEntry],
    ) -> wgpu::BindGroup {
        self.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &pipeline.get_bind_group_layout(0),
            entries,
        })
    }

    /// Submits command buffers (counted).
    pub fn submit<I: IntoIterator<Item = wgpu::CommandBuffer>>(
        &self,
        buffers: I,
    ) -> wgpu::SubmissionIndex {
        self.shared.submissions.fetch_add(1, Ordering::Relaxed);
        count_on_thread(|c| c.submissions += 1);
        let index = self.queue.submit(buffers);
        self.shared
            .latest
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .insert(std::thread::current().id(), index.clone());
        index
    }

    /// A `MAP_READ` buffer of at least `size` bytes: a free one of the pool, else a new one
    /// (rounded up to a power of two, so later reads of similar sizes reuse it).
    fn take_staging(&self, size: u64) -> wgpu::Buffer {
        let mut pool = self
            .shared
            .staging
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        let best = pool
            .iter()
            .enumerate()
            .filter(|(_, b)| b.size() >= size)
            .min_by_key(|(_, b)| b.size())
            .map(|(i, _)| i);
        match best {
            Some(i) => pool.swap_remove(i),
            None => {
                drop(pool);
                self.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("readback"),
                    size: size.next_power_of_two().max(256),
                    usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                    mapped_at_creation: false,
                })
            }
        }
    }

    fn give_staging(&self, buffer: wgpu::Buffer) {
        let mut pool = self
            .shared
            .staging
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        if pool.len() < STAGING_KEPT {
            pool.push(buffer);
        } else if let Some(smallest) = pool
            .iter()
            .enumerate()
            .min_by_key(|(_, b)| b.size())
            .filter(|(_, b)| b.size() < buffer.size())
            .map(|(i, _)| i)
        {
            pool[smallest] = buffer;
        }
    }

    /// Whether float atomics are there (the backward's fast accumulation path).
    pub fn has_f32_atomics(&self) -> bool {
        self.features
            .contains(wgpu::Features::SHADER_FLOAT32_ATOMIC)
    }

    /// Whether the adapter runs on the CPU (lavapipe / llvmpipe, SwiftShader, WARP), where the
    /// renderer picks smaller tiles.
    pub fn is_cpu(&self) -> bool {
        is_cpu_device(self.info.device_type)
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

    /// Blocks until the calling thread's submissions are done, not those other threads made
    /// since: tracking and mapping share the device, and a wait for everything would make
    /// each wait for the other's work.
    pub fn wait_own(&self) {
        let own = self
            .shared
            .latest
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .get(&std::thread::current().id())
            .cloned();
        self.wait_for(own);
    }

    /// Blocks until submission `index` is done (`None`: everything submitted so far).
    pub fn wait_for(&self, index: Option<wgpu::SubmissionIndex>) {
        let _ = self.device.poll(wgpu::PollType::Wait {
            submission_index: index,
            timeout: None,
        });
    }

    /// Copies `buffer[..size]` back to the host (blocking).
    pub fn read_buffer(&self, buffer: &wgpu::Buffer, size: u64) -> Result<Vec<u8>, GpuError> {
        Ok(self
            .read_buffers(&[(buffer, size)])?
            .pop()
            .unwrap_or_default())
    }

    /// The first `size` bytes of each buffer, copied in one submission and mapped once (one
    /// wait for the GPU, where one [`GpuContext::read_buffer`] each would wait every time).
    /// Sizes must be multiples of 4.
    pub fn read_buffers(&self, parts: &[(&wgpu::Buffer, u64)]) -> Result<Vec<Vec<u8>>, GpuError> {
        // Copy offsets must be multiples of 4; 8 keeps any mapped sub-range valid too.
        let mut offsets = Vec::with_capacity(parts.len());
        let mut total = 0u64;
        for (_, size) in parts {
            offsets.push(total);
            total += size.next_multiple_of(8);
        }
        if total == 0 {
            return Ok(parts.iter().map(|_| Vec::new()).collect());
        }
        let staging = self.take_staging(total);
        let mut enc = self.device.create_command_encoder(&Default::default());
        for ((buffer, size), &at) in parts.iter().zip(&offsets) {
            if *size > 0 {
                enc.copy_buffer_to_buffer(buffer, 0, &staging, at, *size);
            }
        }
        let index = self.submit([enc.finish()]);
        let slice = staging.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.wait_for(Some(index));
        let mapped = rx
            .recv()
            .map_err(|e| GpuError::Readback(e.to_string()))
            .and_then(|r| r.map_err(|e| GpuError::Readback(e.to_string())));
        // On failure the buffer is not given back to the pool: its map state is unknown.
        mapped?;
        let data = slice
            .get_mapped_range()
            .map_err(|e| GpuError::Readback(e.to_string()))
            .map(|v| {
                parts
                    .iter()
                    .zip(&offsets)
                    .map(|((_, size), &at)| v[at as usize..(at + size) as usize].to_vec())
                    .collect()
            });
        staging.unmap();
        self.give_staging(staging);
        data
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
