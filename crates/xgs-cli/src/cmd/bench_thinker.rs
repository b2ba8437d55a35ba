//! `xgs bench thinker`: the Thinker's speed targets. Relevance over N Gaussians (against a
//! copy of the same logits, the memory-bandwidth floor) and the relevance heatmap's frame rate
//! (render of the L codebook weights + per-pixel relevance, against a colour-only render of
//! the same scene), each measured in the same run on random maps.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use xgs_core::map::{MapData, Semantic};
use xgs_core::thinker::{Prompt, Thinker};
use xgs_raster::random::random_gaussians;
use xgs_raster::{Camera, GpuContext, GpuGaussians, RenderOptions, Renderer, wgpu};

#[derive(clap::Args)]
pub struct ThinkerArgs {
    #[command(flatten)]
    pub gpu: crate::cmd::GpuArgs,
    /// Gaussian counts for the per-Gaussian relevance, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [100_000usize, 1_000_000])]
    pub sizes: Vec<usize>,
    /// Codewords L.
    #[arg(long, default_value_t = 64, value_parser = crate::cmd::values::at_least_1::<u32>)]
    pub codewords: u32,
    /// Embedding dimension D.
    #[arg(long, default_value_t = 512, value_parser = crate::cmd::values::at_least_1::<usize>)]
    pub dim: usize,
    /// Gaussians of the heatmap scene.
    #[arg(long, default_value_t = 300_000)]
    pub scene: usize,
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    #[arg(long, default_value_t = 480)]
    pub height: u32,
    /// Mean log-scale of the random Gaussians (gsplat's benchmark: -4.5).
    #[arg(long, default_value_t = -4.5, allow_hyphen_values = true)]
    pub log_scale: f32,
    #[arg(long, default_value_t = 20, value_parser = crate::cmd::values::at_least_1::<usize>)]
    pub reps: usize,
    #[arg(long, default_value_t = 3)]
    pub warmup: usize,
}

fn random_map(n: usize, l: u32, d: usize, log_scale: f32, cam: &Camera) -> MapData {
    let mut g = random_gaussians(n, l, log_scale, cam, 5 + n as u64);
    let mut rng = rand::rngs::StdRng::seed_from_u64(17);
    // Logits spread like a trained map's: a few codewords dominate each Gaussian.
    for z in g.features.iter_mut() {
        *z = 6.0 * (*z - 0.5);
    }
    let codebook = (0..l as usize * d)
        .map(|_| rng.random_range(-1.0f32..1.0))
        .collect();
    MapData {
        gaussians: g,
        semantic: Some(Semantic {
            dim: d,
            encoder: "random".into(),
            codebook,
            ..Default::default()
        }),
    }
}

fn random_prompt(d: usize) -> anyhow::Result<Prompt> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(23);
    let v: Vec<f32> = (0..5 * d).map(|_| rng.random_range(-1.0f32..1.0)).collect();
    Ok(Prompt::new(&v[..d], &v[d..])?)
}

/// Wall ms per repetition: `reps` runs of `record` (each recording into its own encoder and
/// submitting), then one wait; `warmup` runs first. Includes submission, as an application
/// sees it.
fn per_rep(
    gpu: &GpuContext,
    warmup: usize,
    reps: usize,
    mut record: impl FnMut(&mut wgpu::CommandEncoder) -> anyhow::Result<()>,
) -> anyhow::Result<f64> {
    let mut go = |n: usize| -> anyhow::Result<f64> {
        let t0 = Instant::now();
        for _ in 0..n {
            let mut enc = gpu.device.create_command_encoder(&Default::default());
            record(&mut enc)?;
            gpu.submit([enc.finish()]);
        }
        gpu.wait();
        Ok(t0.elapsed().as_secs_f64() * 1e3 / n.max(1) as f64)
    };
    go(warmup)?;
    go(reps)
}

pub fn run(a: &ThinkerArgs, adapter: Option<&str>) -> anyhow::Result<()> {
    let gpu = GpuContext::new(adapter)?;
    let cam = Camera::identity(
        a.width,
        a.height,
        0.84 * a.width as f32,
        0.84 * a.width as f32,
        a.width as f32 / 2.0,
        a.height as f32 / 2.0,
    );
    let (l, d) = (a.codewords, a.dim);
    println!("xgs bench thinker — adapter: {}", gpu.describe());
    println!(
        "L = {l} codewords, D = {d}, K = 4 negatives, τ = 10; wall ms per repetition (submit to idle), {} reps after {} warm-ups",
        a.reps, a.warmup
    );
    let prompt = random_prompt(d)?;
    println!(
        "{:>9} {:>12} {:>14} {:>14} {:>9}",
        "N", "tables (ms)", "relevance (ms)", "logit copy (ms)", "ratio"
    );
    for &n in &a.sizes {
        let map = random_map(n, l, d, a.log_scale, &cam);
        let mut t = Thinker::new(&gpu, &map)?;
        let out = t.relevance_buffer();
        // The first call folds the codebook and prompt (host, f64) and uploads the tables.
        let t0 = Instant::now();
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        t.encode_relevance(&mut enc, &prompt, &out)?;
        gpu.submit([enc.finish()]);
        gpu.wait();
        let fold = t0.elapsed().as_secs_f64() * 1e3;
        let rel = per_rep(&gpu, a.warmup, a.reps, |enc| {
            t.encode_relevance(enc, &prompt, &out)?;
            Ok(())
        })?;
        let bytes = n as u64 * u64::from(l.div_ceil(4)) * 16;
        let src = gpu.create_buffer(&wgpu::BufferDescriptor {
            label: Some("copy src"),
            size: bytes,
            usage: wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let dst = gpu.create_buffer(&wgpu::BufferDescriptor {
            label: Some("copy dst"),
            size: bytes,
            usage: wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let copy = per_rep(&gpu, a.warmup, a.reps, |enc| {
            enc.copy_buffer_to_buffer(&src, 0, &dst, 0, bytes);
            Ok(())
        })?;
        println!(
            "{n:>9} {fold:>12.3} {rel:>14.3} {copy:>14.3} {:>9.2}",
            rel / copy
        );
    }
    let map = random_map(a.scene, l, d, a.log_scale, &cam);
    let mut t = Thinker::new(&gpu, &map)?;
    let px = u64::from(a.width) * u64::from(a.height);
    let out = gpu.create_buffer(&wgpu::BufferDescriptor {
        label: Some("heatmap"),
        size: px * 4,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let isects = t.make_gpu_driven(&cam)?;
    let heat = per_rep(&gpu, a.warmup, a.reps, |enc| {
        t.encode_relevance_image(enc, &prompt, &cam, &out)?;
        Ok(())
    })?;
    let mut colour = map.gaussians.clone();
    colour.channels = 0;
    colour.features.clear();
    let cg = GpuGaussians::upload(&gpu, &colour)?;
    let mut r = Renderer::new(&gpu);
    let ci = r
        .render_gpu(&cg, &cam, &RenderOptions::default())?
        .intersections;
    r.set_gpu_driven(Some(ci + ci / 4 + 1024));
    let base = per_rep(&gpu, a.warmup, a.reps, |_| {
        r.render_gpu(&cg, &cam, &RenderOptions::default())?;
        Ok(())
    })?;
    println!(
        "heatmap {}x{} over {} Gaussians ({isects} intersections): {heat:.3} ms = {:.0} FPS; colour-only render {base:.3} ms = {:.0} FPS; ratio {:.2}",
        a.width,
        a.height,
        a.scene,
        1e3 / heat,
        1e3 / base,
        heat / base
    );
    Ok(())
}
