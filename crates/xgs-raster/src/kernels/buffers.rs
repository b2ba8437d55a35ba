//! The storage buffers kernel hosts make, and the checks of host data before it is uploaded.

use crate::gpu::{GpuContext, GpuError};

pub(crate) fn storage(gpu: &GpuContext, label: &str, size: u64) -> wgpu::Buffer {
    gpu.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(16),
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

pub(crate) fn upload<T: bytemuck::Pod>(gpu: &GpuContext, label: &str, data: &[T]) -> wgpu::Buffer {
    let buf = storage(gpu, label, std::mem::size_of_val(data) as u64);
    if !data.is_empty() {
        gpu.queue.write_buffer(&buf, 0, bytemuck::cast_slice(data));
    }
    buf
}

pub(crate) fn pixel_count(n: usize) -> Result<u32, GpuError> {
    u32::try_from(n).map_err(|_| GpuError::Input(format!("{n} pixels: too many")))
}

pub(crate) fn check_len(what: &str, got: usize, want: usize) -> Result<(), GpuError> {
    if got == want {
        Ok(())
    } else {
        Err(GpuError::Input(format!(
            "{what}: {got} entries, expected {want}"
        )))
    }
}
