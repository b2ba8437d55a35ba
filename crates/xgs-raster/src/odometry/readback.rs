//! The one readback of an alignment in host terms: where it holds what, how it is mapped and
//! parsed, and the pose matrices' layouts between the host (row-major f64) and WGSL.

use super::config::OdometryResult;
use super::levels::Level;
use crate::gpu::{GpuContext, GpuError};
use crate::kernels::layout::{
    ODOMETRY_CANDIDATES, ODOMETRY_COUNT, ODOMETRY_EXPOSURE, ODOMETRY_INLIERS, ODOMETRY_SYSTEM_LEN,
    ODOMETRY_SYSTEM_VEC4S, OdometryState,
};

pub(super) const STATE_BYTES: u64 = std::mem::size_of::<OdometryState>() as u64;

/// The readback: the final state, then the coarsest reference level, then each extra buffer
/// at its 4-byte-aligned offset.
pub(super) struct ReadbackLayout {
    pub(super) coarse: Level,
    pub(super) coarse_bytes: u64,
    pub(super) extra_at: Vec<u64>,
    pub(super) size: u64,
}

/// [`Odometry::align`](super::Odometry::align)'s result from its readback.
pub(super) fn parse_readback(
    bytes: &[u8],
    layout: &ReadbackLayout,
    extra: &[(&wgpu::Buffer, u64)],
) -> OdometryResult {
    let coarse = layout.coarse;
    let state: OdometryState = bytemuck::pod_read_unaligned(&bytes[..STATE_BYTES as usize]);
    let coarse_reference = bytemuck::pod_collect_to_vec(
        &bytes[STATE_BYTES as usize..(STATE_BYTES + layout.coarse_bytes) as usize],
    );
    let extra = extra
        .iter()
        .zip(&layout.extra_at)
        .map(|((_, b), &at)| bytes[at as usize..(at + b) as usize].to_vec())
        .collect();
    let sys = flatten(&state.accepted_system);
    let last = flatten(&state.system);
    let e = ODOMETRY_EXPOSURE as usize;
    OdometryResult {
        current_from_reference: row_major(&state.accepted),
        mean_cost: state.lm[1],
        residuals: sys[ODOMETRY_COUNT as usize] as u32,
        candidates: sys[ODOMETRY_CANDIDATES as usize] as u32,
        inlier_ratio: if sys[ODOMETRY_CANDIDATES as usize] > 0.0 {
            sys[ODOMETRY_INLIERS as usize] / sys[ODOMETRY_CANDIDATES as usize]
        } else {
            0.0
        },
        steps: state.counters[0],
        rejected: state.counters[2],
        failed: state.counters[3],
        converged: state.counters[1] != 0,
        exposure_sums: [0, 1, 2, 3, 4].map(|k| f64::from(last[e + k])),
        coarse_reference,
        coarse_size: (coarse.width, coarse.height),
        extra,
    }
}

fn flatten(v: &[[f32; 4]; ODOMETRY_SYSTEM_VEC4S]) -> [f32; ODOMETRY_SYSTEM_LEN as usize] {
    let mut out = [0.0; ODOMETRY_SYSTEM_LEN as usize];
    for (i, x) in v.iter().flatten().enumerate() {
        out[i] = *x;
    }
    out
}

/// A row-major f64 4×4 as WGSL's column-major `mat4x4<f32>`.
pub fn column_major(m: &[[f64; 4]; 4]) -> [[f32; 4]; 4] {
    let mut c = [[0.0f32; 4]; 4];
    for (i, row) in m.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            c[j][i] = *v as f32;
        }
    }
    c
}

/// WGSL's column-major `mat4x4<f32>` as a row-major f64 4×4.
pub fn row_major(c: &[[f32; 4]; 4]) -> [[f64; 4]; 4] {
    let mut m = [[0.0f64; 4]; 4];
    for (j, col) in c.iter().enumerate() {
        for (i, v) in col.iter().enumerate() {
            m[i][j] = f64::from(*v);
        }
    }
    m
}

/// Maps `buffer[..size]` after submission `index` and copies it out (no staging buffer: the
/// caller's buffer is `MAP_READ`). Waits for that submission only, not for later ones of other
/// threads.
pub(super) fn read_mapped(
    gpu: &GpuContext,
    buffer: &wgpu::Buffer,
    size: u64,
    index: wgpu::SubmissionIndex,
) -> Result<Vec<u8>, GpuError> {
    let slice = buffer.slice(..size);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    gpu.device
        .poll(wgpu::PollType::Wait {
            submission_index: Some(index),
            timeout: None,
        })
        .map_err(|e| GpuError::Readback(e.to_string()))?;
    rx.recv()
        .map_err(|e| GpuError::Readback(e.to_string()))?
        .map_err(|e| GpuError::Readback(e.to_string()))?;
    let data = slice
        .get_mapped_range()
        .map_err(|e| GpuError::Readback(e.to_string()))?
        .to_vec();
    buffer.unmap();
    Ok(data)
}
