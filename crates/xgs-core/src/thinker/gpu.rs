//! The Thinker on the GPU: one map uploaded once (logits for per-Gaussian queries, codebook
//! weights for renders), then relevance per Gaussian, relevance images and entropy tokens.

use xgs_raster::kernels::entropy::{Entropy, EntropyBuffers};
use xgs_raster::kernels::layout::RelevanceParams;
use xgs_raster::kernels::relevance::{MAX_CODEWORDS, Relevance, pad_rows, tables};
use xgs_raster::{Camera, GpuContext, GpuGaussians, RenderOptions, Renderer, wgpu};

use super::calibrate::{FLOOR, Threshold, calibrated_threshold, live_codewords};
use super::decode::decode_weights;
use super::prompt::Prompt;
use super::render::upload_weights;
use super::{DEFAULT_TAU, NORM_EPS};
use crate::map::MapData;
use crate::{Error, Result};

/// Pixels whose splatted weights sum below this (mostly empty) get relevance 0.
pub const PIXEL_MIN_MASS: f32 = 0.5;

/// The supervision count (keyframe phases that moved a Gaussian's logits, the map's
/// `supervision.npy`) a Gaussian needs to be ranked by its entropy; the rest come after every
/// supervised Gaussian.
pub const MIN_SUPERVISION: f32 = 1.0;

fn storage(gpu: &GpuContext, label: &str, size: u64) -> wgpu::Buffer {
    gpu.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(16),
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

fn upload<T: bytemuck::Pod>(gpu: &GpuContext, label: &str, data: &[T]) -> wgpu::Buffer {
    let b = storage(gpu, label, std::mem::size_of_val(data) as u64);
    if !data.is_empty() {
        gpu.queue.write_buffer(&b, 0, bytemuck::cast_slice(data));
    }
    b
}

/// A relevance image and the render it came from, row-major `height × width`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RelevanceImage {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Per-pixel relevance to the prompt.
    pub relevance: Vec<f32>,
    /// The colour render.
    pub rgb: Vec<[f32; 3]>,
    /// Accumulated opacity.
    pub alpha: Vec<f32>,
}

/// The `M` most ambiguous Gaussians as a VLM token sequence, by descending entropy.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tokens {
    /// Gaussian index of each token.
    pub indices: Vec<u32>,
    /// Entropy (nats) of each token's codebook distribution.
    pub entropy: Vec<f32>,
    /// Each token's Gaussian centre (world, metres).
    pub positions: Vec<[f32; 3]>,
    /// `M × D` decoded features `Eᵀ softmax(z)`.
    pub features: Vec<f32>,
    /// Feature dimension D.
    pub dim: usize,
}

/// A semantic map on the GPU, ready for prompt relevance, renders and entropy tokens.
pub struct Thinker {
    /// The device the map lives on.
    pub gpu: GpuContext,
    /// The renderer of its views.
    pub renderer: Renderer,
    relevance: Relevance,
    entropy: Entropy,
    /// The Gaussians with `softmax(z)` as features (renders).
    weights: GpuGaussians,
    /// `N × ⌈L/4⌉` vec4s of raw logits (per-Gaussian relevance, entropy).
    logits: wgpu::Buffer,
    n: u32,
    l: usize,
    dim: usize,
    codebook: Vec<f32>,
    means: Vec<[f32; 3]>,
    host_logits: Vec<f32>,
    /// Per-Gaussian supervision counts, when the map has them.
    supervision: Option<wgpu::Buffer>,
    /// The last prompt's tables, and the prompt they are for.
    tables: Option<(Prompt, wgpu::Buffer)>,
    /// Which codewords are some Gaussian's largest weight (calibrated thresholds), once asked.
    live: Option<Vec<bool>>,
}

impl Thinker {
    /// Uploads a semantic map (`L ≤ 128` codewords).
    pub fn new(gpu: &GpuContext, map: &MapData) -> Result<Thinker> {
        let s = map
            .semantic
            .as_ref()
            .ok_or_else(|| Error::Config("the map has no semantics (no codebook)".into()))?;
        let l = map.gaussians.channels as usize;
        if l > MAX_CODEWORDS {
            return Err(Error::Config(format!(
                "the map has {l} codewords; the Thinker's kernels take at most {MAX_CODEWORDS}"
            )));
        }
        let n = u32::try_from(map.gaussians.len())
            .map_err(|_| Error::Config("too many Gaussians".into()))?;
        let weights = upload_weights(gpu, map)?;
        let logits = upload(
            gpu,
            "thinker logits",
            &pad_rows(&map.gaussians.features, l, 0.0),
        );
        Ok(Thinker {
            gpu: gpu.clone(),
            renderer: Renderer::new(gpu),
            relevance: Relevance::new(gpu),
            entropy: Entropy::new(gpu),
            weights,
            logits,
            n,
            l,
            dim: s.dim,
            codebook: s.codebook.clone(),
            means: map.gaussians.means.clone(),
            host_logits: map.gaussians.features.clone(),
            supervision: s
                .supervision
                .as_ref()
                .filter(|v| v.len() == n as usize)
                .map(|v| upload(gpu, "thinker supervision", v)),
            tables: None,
            live: None,
        })
    }

    /// The relevance threshold of `prompt` under `threshold`: the fixed δ, or the prompt's
    /// calibrated δ(p) over this map's live codewords ([`super::calibrate`]).
    pub fn threshold(&mut self, prompt: &Prompt, threshold: Threshold) -> Result<f32> {
        prompt.check_dim(self.dim)?;
        Ok(match threshold {
            Threshold::Fixed(v) => v,
            Threshold::Calibrated => {
                let l = self.l;
                let logits = &self.host_logits;
                let live = self.live.get_or_insert_with(|| live_codewords(logits, l));
                calibrated_threshold(&self.codebook, self.dim, live, prompt, DEFAULT_TAU, FLOOR)
            }
        })
    }

    /// Gaussians in the map.
    pub fn len(&self) -> usize {
        self.n as usize
    }

    /// Switches renders to GPU-driven mode (no per-frame readback), sized from an exact
    /// render of `camera` plus 25 % headroom; returns that render's intersections.
    pub fn make_gpu_driven(&mut self, camera: &Camera) -> Result<u32> {
        self.renderer.set_gpu_driven(None);
        let isects = self
            .renderer
            .render_gpu(&self.weights, camera, &RenderOptions::default())?
            .intersections;
        self.renderer
            .set_gpu_driven(Some(isects + isects / 4 + 1024));
        Ok(isects)
    }

    /// The map has no Gaussian.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    fn tables_for(&mut self, prompt: &Prompt) -> Result<()> {
        prompt.check_dim(self.dim)?;
        if self.tables.as_ref().is_none_or(|(p, _)| p != prompt) {
            let t = tables(
                &self.codebook,
                self.l,
                self.dim,
                &prompt.positive,
                &prompt.negatives,
            )?;
            let b = upload(&self.gpu, "relevance tables", &t);
            self.tables = Some((prompt.clone(), b));
        }
        Ok(())
    }

    fn params(&self, prompt: &Prompt, count: u32, logits: bool, min_mass: f32) -> RelevanceParams {
        RelevanceParams {
            count,
            codewords: self.l as u32,
            negatives: prompt.num_negatives() as u32,
            logits: logits as u32,
            tau: DEFAULT_TAU,
            eps: NORM_EPS,
            min_mass,
            _pad0: 0,
        }
    }

    /// Records the per-Gaussian relevance into `out` (`N` floats) without reading it back
    /// (benchmarks); submit `enc` before the next call.
    pub fn encode_relevance(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        prompt: &Prompt,
        out: &wgpu::Buffer,
    ) -> Result<()> {
        self.tables_for(prompt)?;
        let params = self.params(prompt, self.n, true, 0.0);
        let (_, t) = self.tables.as_ref().ok_or_else(|| {
            Error::Invariant("relevance tables used before tables_for built them".into())
        })?;
        self.relevance
            .encode(&self.gpu, enc, &self.logits, t, out, params)?;
        Ok(())
    }

    /// A buffer for [`Thinker::encode_relevance`].
    pub fn relevance_buffer(&self) -> wgpu::Buffer {
        storage(&self.gpu, "relevance", u64::from(self.n) * 4)
    }

    /// Relevance of every Gaussian to `prompt`, in [0, 1].
    pub fn relevance(&mut self, prompt: &Prompt) -> Result<Vec<f32>> {
        let out = self.relevance_buffer();
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        self.encode_relevance(&mut enc, prompt, &out)?;
        self.gpu.submit([enc.finish()]);
        Ok(self.gpu.read::<f32>(&out, self.len())?)
    }

    /// Renders the codebook weights seen by `camera` and records the pixel relevance into
    /// `out` (`W·H` floats), without reading back; submit `enc` before the next call.
    pub fn encode_relevance_image(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        prompt: &Prompt,
        camera: &Camera,
        out: &wgpu::Buffer,
    ) -> Result<(u32, u32)> {
        self.tables_for(prompt)?;
        let stats = self
            .renderer
            .render_gpu(&self.weights, camera, &RenderOptions::default())?;
        let px = stats.out_width * stats.out_height;
        let params = self.params(prompt, px, false, PIXEL_MIN_MASS);
        let (_, t) = self.tables.as_ref().ok_or_else(|| {
            Error::Invariant("relevance tables used before tables_for built them".into())
        })?;
        self.relevance.encode(
            &self.gpu,
            enc,
            self.renderer.features_buffer(),
            t,
            out,
            params,
        )?;
        Ok((stats.out_width, stats.out_height))
    }

    /// The pixel relevance map R(x) of `prompt` seen by `camera` (0 where the splatted
    /// weights sum below [`PIXEL_MIN_MASS`]), with the render's colour and alpha.
    pub fn relevance_image(&mut self, prompt: &Prompt, camera: &Camera) -> Result<RelevanceImage> {
        let px = camera.width as u64 * camera.height as u64;
        let out = storage(&self.gpu, "relevance image", px * 4);
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        let (w, h) = self.encode_relevance_image(&mut enc, prompt, camera, &out)?;
        self.gpu.submit([enc.finish()]);
        let relevance = self.gpu.read::<f32>(&out, (w * h) as usize)?;
        let rgbd = self.renderer.read_rgb_alpha(w * h)?;
        Ok(RelevanceImage {
            width: w,
            height: h,
            relevance,
            rgb: rgbd.0,
            alpha: rgbd.1,
        })
    }

    /// The `m` Gaussians of highest codebook entropy (ties: lower index first), their
    /// positions and decoded features: the token sequence for a generative VLM. With the map's
    /// supervision counts, Gaussians below [`MIN_SUPERVISION`] (never trained: their zero
    /// logits have the maximum entropy ln L but say nothing) come after every supervised one.
    pub fn entropy_tokens(&mut self, m: usize) -> Result<Tokens> {
        if m == 0 || m > self.len() {
            return Err(Error::Config(format!(
                "entropy tokens: M = {m}, need 1..={} (the map's Gaussians)",
                self.len()
            )));
        }
        let mut bufs = EntropyBuffers::new(&self.gpu, self.n);
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        self.entropy.encode(
            &self.gpu,
            &mut enc,
            &self.logits,
            self.l as u32,
            self.supervision.as_ref().map(|b| (b, MIN_SUPERVISION)),
            &mut bufs,
        )?;
        self.gpu.submit([enc.finish()]);
        let indices = self.gpu.read::<u32>(bufs.order(), m)?;
        let all = self.gpu.read::<f32>(&bufs.entropy, self.len())?;
        let mut w = Vec::with_capacity(m * self.l);
        for &i in &indices {
            let z = &self.host_logits[i as usize * self.l..(i as usize + 1) * self.l];
            w.extend(super::decode::softmax_f64(z).into_iter().map(|p| p as f32));
        }
        Ok(Tokens {
            entropy: indices.iter().map(|&i| all[i as usize]).collect(),
            positions: indices.iter().map(|&i| self.means[i as usize]).collect(),
            features: decode_weights(&w, self.l, &self.codebook, self.dim),
            indices,
            dim: self.dim,
        })
    }
}
