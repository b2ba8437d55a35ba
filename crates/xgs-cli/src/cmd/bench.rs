//! `xgs bench raster`: GPU time of the forward render on gsplat-like random scenes, and the
//! grid-sampled mode as a ratio to the full render, measured in the same run.

use std::time::Instant;

use xgs_raster::random::{bench_camera, random_gaussians};
use xgs_raster::{GpuContext, GpuGaussians, RenderOptions, Renderer};

#[derive(clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: BenchWhat,
}

#[derive(clap::Subcommand)]
pub enum BenchWhat {
    /// Forward rasterizer timings.
    Raster(RasterArgs),
}

#[derive(clap::Args)]
pub struct RasterArgs {
    /// Gaussian counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [100_000usize, 300_000, 1_000_000])]
    pub sizes: Vec<usize>,
    /// Feature channel counts to time (0 = RGB only), comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [0u32, 64])]
    pub channels: Vec<u32>,
    /// Grid strides to time against stride 1.
    #[arg(long, value_delimiter = ',', default_values_t = [2u32, 4, 8])]
    pub strides: Vec<u32>,
    /// Mean log-scale of the random Gaussians (gsplat's benchmark: -4.5).
    #[arg(long, default_value_t = -4.5, allow_hyphen_values = true)]
    pub log_scale: f32,
    #[arg(long, default_value_t = 20)]
    pub reps: usize,
    #[arg(long, default_value_t = 3)]
    pub warmup: usize,
    /// Write the Gaussians of the first size (and FILE.json, the camera) for other renderers.
    #[arg(long)]
    pub save_scene: Option<std::path::PathBuf>,
}

/// Median GPU milliseconds (timestamp queries) and median wall milliseconds of `reps` renders.
fn time(
    r: &mut Renderer,
    g: &GpuGaussians,
    opts: &RenderOptions,
    warmup: usize,
    reps: usize,
) -> anyhow::Result<(Option<f64>, f64, u32)> {
    let cam = bench_camera();
    for _ in 0..warmup {
        r.render_gpu(g, &cam, opts)?;
    }
    r.gpu.wait();
    let mut gpu_ms = Vec::new();
    let mut wall_ms = Vec::new();
    let mut isects = 0;
    for _ in 0..reps {
        let t0 = Instant::now();
        isects = r.render_gpu(g, &cam, opts)?.intersections;
        r.gpu.wait();
        wall_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        if let Some(ms) = r.last_gpu_ms()? {
            gpu_ms.push(ms);
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len() / 2]
    };
    let gpu = if gpu_ms.is_empty() {
        None
    } else {
        Some(median(&mut gpu_ms))
    };
    Ok((gpu, median(&mut wall_ms), isects))
}

pub fn run(args: &BenchArgs, adapter: Option<&str>) -> anyhow::Result<()> {
    let BenchWhat::Raster(a) = &args.what;
    anyhow::ensure!(a.reps > 0, "--reps must be at least 1");
    let gpu = GpuContext::new(adapter)?;
    let cam = bench_camera();
    println!("xgs bench raster — adapter: {}", gpu.describe());
    println!(
        "image {}x{}, log-scale {}, median of {} renders after {} warm-ups",
        cam.width, cam.height, a.log_scale, a.reps, a.warmup
    );
    if !gpu.has_timestamps() {
        println!(
            "(no timestamp queries on this adapter: GPU column empty, wall time includes submission and sync)"
        );
    }
    let mut r = Renderer::new(&gpu);
    println!(
        "{:>9} {:>4} {:>10} {:>10} {:>8} {:>10}  {}",
        "N", "ch", "gpu ms", "wall ms", "FPS", "isects", "grid: speed-up vs s=1 (ideal s²)"
    );
    for (i, &n) in a.sizes.iter().enumerate() {
        for &ch in &a.channels {
            let host = random_gaussians(n, ch, a.log_scale, &cam, 7 + n as u64);
            if i == 0 && ch == a.channels[0] {
                if let Some(path) = &a.save_scene {
                    crate::cmd::save_scene(path, &host, &cam)?;
                    println!("saved scene: {} (+ .json camera)", path.display());
                }
            }
            let g = GpuGaussians::upload(&gpu, &host)?;
            let (gms, wms, isects) = time(&mut r, &g, &RenderOptions::default(), a.warmup, a.reps)?;
            let base = gms.unwrap_or(wms);
            let mut grid = String::new();
            for &s in &a.strides {
                let opts = RenderOptions::grid(s, s / 2, s / 3);
                let (sg, sw, _) = time(&mut r, &g, &opts, a.warmup, a.reps)?;
                let t = sg.unwrap_or(sw);
                grid.push_str(&format!(
                    " s={s}: {:.3} ms ×{:.1} ({:.0}%)",
                    t,
                    base / t,
                    100.0 * base / t / (s * s) as f64
                ));
            }
            println!(
                "{:>9} {:>4} {:>10} {:>10.3} {:>8.0} {:>10} {grid}",
                n,
                ch,
                gms.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into()),
                wms,
                1e3 / base,
                isects,
            );
        }
    }
    Ok(())
}
