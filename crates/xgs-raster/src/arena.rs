//! Per-submission uniform slots: every dispatch of a render gets its own 256-byte slot of one
//! buffer, all written with a single `write_buffer` before the submit. One buffer re-written
//! per dispatch would not work: queued writes all land before the submission runs.

use crate::gpu::GpuContext;

const SLOT: u64 = 256;

/// A uniform buffer of `slots` 256-byte slots (256: the strictest uniform offset alignment).
pub struct UniformArena {
    buffer: wgpu::Buffer,
    staging: Vec<u8>,
    slots: u64,
}

/// Where one pushed uniform lives in the arena.
#[derive(Clone, Copy, Debug)]
pub struct Slot {
    offset: u64,
    size: u64,
}

impl UniformArena {
    /// An arena of `slots` slots.
    pub fn new(gpu: &GpuContext, slots: u64) -> Self {
        let buffer = gpu.create_buffer(&wgpu::BufferDescriptor {
            label: Some("uniform arena"),
            size: slots * SLOT,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        UniformArena {
            buffer,
            staging: Vec::new(),
            slots,
        }
    }

    /// Starts a new submission's worth of slots.
    pub fn reset(&mut self) {
        self.staging.clear();
    }

    /// How far the arena is filled, for [`UniformArena::truncate`].
    pub fn mark(&self) -> usize {
        self.staging.len()
    }

    /// Drops the slots pushed after `mark`: a pass that follows another in the same
    /// submission keeps the first pass's slots and reuses its own (the same offsets each
    /// time, so bind groups over them stay cached).
    pub fn truncate(&mut self, mark: usize) {
        self.staging.truncate(mark);
    }

    /// Reserves a slot holding `value`.
    pub fn push<T: bytemuck::Pod>(&mut self, value: &T) -> Slot {
        let offset = self.staging.len() as u64;
        assert!(
            offset / SLOT < self.slots,
            "uniform arena full ({} slots)",
            self.slots
        );
        let bytes = bytemuck::bytes_of(value);
        self.staging.extend_from_slice(bytes);
        self.staging.resize((offset + SLOT) as usize, 0);
        Slot {
            offset,
            size: bytes.len() as u64,
        }
    }

    /// The binding of one slot, for a bind group.
    pub fn binding(&self, slot: Slot) -> wgpu::BindingResource<'_> {
        wgpu::BindingResource::Buffer(wgpu::BufferBinding {
            buffer: &self.buffer,
            offset: slot.offset,
            size: wgpu::BufferSize::new(slot.size),
        })
    }

    /// Queues the slots' contents; call before submitting the commands that use them.
    pub fn upload(&self, gpu: &GpuContext) {
        if !self.staging.is_empty() {
            gpu.queue.write_buffer(&self.buffer, 0, &self.staging);
        }
    }
}
