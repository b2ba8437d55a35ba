//! Host side of `shaders/relevance.wgsl`: contrastive prompt relevance of vec4-padded weight
//! rows (a map's Gaussians' logits, or a render's per-pixel splatted weights).
//!
//! The codebook and the prompt are folded once on the host, in f64, into [`tables`]; each
//! dispatch then costs O(L²) per row whatever the embedding dimension D.

use super::buffers::{check_len, storage, upload};
use super::layout::{RELEVANCE_WORKGROUP_SIZE, RelevanceParams};
use super::pipeline::{UniformKernel, shader_source};
use crate::gpu::{GpuContext, GpuError};

/// Most codewords a row may have (the kernel keeps a row in 32 private vec4s): the one bound
/// of every semantic kernel, [`crate::semantic::MAX_CODEWORDS`].
pub use super::layout::MAX_CODEWORDS;

/// `[s⁺ | s⁻₀ … s⁻_{K−1} | G₀ … G_{L−1}]`, each `⌈L/4⌉` vec4s: `s⁺ = E t⁺`, `s⁻ₙ = E t⁻ₙ`,
/// `G = E Eᵀ`, from the `L×D` codebook, the positive `D`-vector and `K×D` negatives (taken as
/// given: normalise them first). Computed in f64.
pub fn tables(
    codebook: &[f32],
    codewords: usize,
    dim: usize,
    positive: &[f32],
    negatives: &[f32],
) -> Result<Vec<[f32; 4]>, GpuError> {
    let (l, d) = (codewords, dim);
    if l == 0 || l > MAX_CODEWORDS {
        return Err(GpuError::Input(format!(
            "relevance: {l} codewords, need 1..={MAX_CODEWORDS}"
        )));
    }
    check_len("relevance codebook", codebook.len(), l * d)?;
    check_len("relevance positive", positive.len(), d)?;
    if d == 0 || negatives.is_empty() || !negatives.len().is_multiple_of(d) {
        return Err(GpuError::Input(format!(
            "relevance negatives: {} values, need K ≥ 1 rows of {d}",
            negatives.len()
        )));
    }
    let lv = l.div_ceil(4);
    let row = |k: usize| &codebook[k * d..(k + 1) * d];
    let dot = |a: &[f32], b: &[f32]| -> f64 {
        a.iter()
            .zip(b)
            .map(|(&x, &y)| f64::from(x) * f64::from(y))
            .sum()
    };
    let mut flat = Vec::new();
    let mut push = |values: Vec<f64>| {
        let mut padded: Vec<f32> = values.into_iter().map(|v| v as f32).collect();
        padded.resize(lv * 4, 0.0);
        flat.extend(padded);
    };
    push((0..l).map(|k| dot(row(k), positive)).collect());
    for t in negatives.chunks_exact(d) {
        push((0..l).map(|k| dot(row(k), t)).collect());
    }
    for j in 0..l {
        push((0..l).map(|k| dot(row(j), row(k))).collect());
    }
    Ok(flat
        .chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect())
}

/// The pipelines of `shaders/relevance.wgsl`.
pub struct Relevance {
    /// Its pipeline and the uniform of [`Relevance::encode`]'s one dispatch, re-filled each
    /// call.
    kernel: UniformKernel,
}

impl Relevance {
    /// Compiles the kernel's pipelines.
    pub fn new(gpu: &GpuContext) -> Self {
        Relevance {
            kernel: UniformKernel::new(gpu, "relevance", shader_source!("relevance")),
        }
    }

    /// Records one dispatch writing `relevance[0..count]` from `rows` (`count·⌈L/4⌉` vec4s)
    /// and `tables` (from [`tables`]), and queues its uniform. The uniform lives in this
    /// struct's one slot: submit `enc` before the next call.
    pub fn encode(
        &mut self,
        gpu: &GpuContext,
        enc: &mut wgpu::CommandEncoder,
        rows: &wgpu::Buffer,
        tables: &wgpu::Buffer,
        relevance: &wgpu::Buffer,
        params: RelevanceParams,
    ) -> Result<(), GpuError> {
        let l = params.codewords as u64;
        let lv = l.div_ceil(4);
        let k = params.negatives as u64;
        if l == 0 || l > MAX_CODEWORDS as u64 || k == 0 {
            return Err(GpuError::Input(format!(
                "relevance: {l} codewords (need 1..={MAX_CODEWORDS}), {k} negatives (need ≥ 1)"
            )));
        }
        if !(params.tau.is_finite() && params.eps >= 0.0 && params.min_mass.is_finite()) {
            return Err(GpuError::Input(
                "relevance: τ, ε, min_mass must be finite".into(),
            ));
        }
        let n = params.count as u64;
        let need = [
            (rows.size(), n * lv * 16, "rows"),
            (tables.size(), (1 + k + l) * lv * 16, "tables"),
            (relevance.size(), n * 4, "relevance"),
        ];
        for (got, want, what) in need {
            if got < want {
                return Err(GpuError::Input(format!(
                    "relevance: {what} buffer of {got} bytes, need {want}"
                )));
            }
        }
        if n == 0 {
            return Ok(());
        }
        self.kernel.encode(
            gpu,
            enc,
            &params,
            &[rows, tables, relevance],
            params.count.div_ceil(RELEVANCE_WORKGROUP_SIZE),
        );
        Ok(())
    }
}

/// Pads `rows × L` values to `⌈L/4⌉` vec4s per row (padding lanes hold `fill`).
pub fn pad_rows(values: &[f32], codewords: usize, fill: f32) -> Vec<[f32; 4]> {
    let lv = codewords.div_ceil(4);
    values
        .chunks_exact(codewords.max(1))
        .flat_map(|r| {
            (0..lv).map(move |v| std::array::from_fn(|c| r.get(v * 4 + c).copied().unwrap_or(fill)))
        })
        .collect()
}

/// Uploads rows, folds the tables, runs the kernel and reads the relevance back. For tests
/// and one-off use; `rows` is `N×L` unpadded (padding lanes are filled with NaN, so a kernel
/// that read them would show).
#[allow(clippy::too_many_arguments)]
pub fn relevance(
    gpu: &GpuContext,
    rows: &[f32],
    logits: bool,
    codebook: &[f32],
    codewords: usize,
    dim: usize,
    positive: &[f32],
    negatives: &[f32],
    tau: f32,
    eps: f32,
    min_mass: f32,
) -> Result<Vec<f32>, GpuError> {
    let t = tables(codebook, codewords, dim, positive, negatives)?;
    if !rows.len().is_multiple_of(codewords) {
        return Err(GpuError::Input(format!(
            "relevance rows: {} values is not a multiple of L = {codewords}",
            rows.len()
        )));
    }
    let n = rows.len() / codewords;
    let count = u32::try_from(n).map_err(|_| GpuError::Input(format!("{n} rows: too many")))?;
    let rows_buf = upload(gpu, "relevance rows", &pad_rows(rows, codewords, f32::NAN));
    let tables_buf = upload(gpu, "relevance tables", &t);
    let out = storage(gpu, "relevance", (n.max(1) * 4) as u64);
    let mut k = Relevance::new(gpu);
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    k.encode(
        gpu,
        &mut enc,
        &rows_buf,
        &tables_buf,
        &out,
        RelevanceParams {
            count,
            codewords: codewords as u32,
            negatives: (negatives.len() / dim) as u32,
            logits: logits as u32,
            tau,
            eps,
            min_mass,
            _pad0: 0,
        },
    )?;
    gpu.submit([enc.finish()]);
    gpu.read::<f32>(&out, n)
}
