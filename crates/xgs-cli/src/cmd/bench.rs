//! `xgs bench raster`: GPU time of the forward render on gsplat-like random scenes, and the
//! grid-sampled mode as a ratio to the full render, measured in the same run.

use std::time::Instant;

use xgs_raster::random::{bench_camera, random_gaussians};
use xgs_raster::{GpuContext, GpuGaussians, GpuGradients, OutputGrads, RenderOptions, Renderer};

#[derive(clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: BenchWhat,
}

#[derive(clap::Subcommand)]
pub enum BenchWhat {
    /// Rasterizer timings: forward, forward + backward, pose-only backward, the grid-sampled
    /// forward against the full one, and whole tracking and mapping optimiser iterations (render,
    /// loss, backward, Adam step).
    Raster(RasterArgs),
    /// Thinker timings: relevance per Gaussian, relevance heatmaps.
    Thinker(crate::cmd::bench_thinker::ThinkerArgs),
    /// Semantic phase timings per grid stride (VQ, targets, forward, backward, render FPS).
    Semantic(super::bench_semantic::SemanticBenchArgs),
    /// Where each tracker's minimum sits against the ground truth: every frame tracked from
    /// its true pose (or a known offset) against a map built at the true first pose.
    Tracker(super::bench_tracker::TrackerArgs),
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
    /// Timed repetitions per measurement (the median is printed).
    #[arg(long, default_value_t = 20, value_parser = super::values::at_least_1::<usize>)]
    pub reps: usize,
    /// Untimed repetitions before timing (pipeline compilation, caches).
    #[arg(long, default_value_t = 3)]
    pub warmup: usize,
    /// Image size WxH (the TUM camera's intrinsics, scaled).
    #[arg(long, default_value = "640x480", value_parser = parse_image)]
    pub image: (u32, u32),
    /// Full-render tile sides to time against the adapter's own (forward + backward, wall).
    #[arg(long, value_delimiter = ',', default_values_t = [16u32, 8, 4])]
    pub tiles: Vec<u32>,
    /// Write the Gaussians of the first size (and FILE.json, the camera) for other renderers.
    #[arg(long, value_name = "FILE")]
    pub save_scene: Option<std::path::PathBuf>,
    #[command(flatten)]
    pub gpu: super::GpuArgs,
}

/// Median GPU milliseconds (timestamp queries) and median wall milliseconds of `reps` runs of
/// `f`, which returns the GPU time of one run when the adapter can measure it.
fn time(
    gpu: &GpuContext,
    warmup: usize,
    reps: usize,
    mut f: impl FnMut() -> anyhow::Result<Option<f64>>,
) -> anyhow::Result<(Option<f64>, f64)> {
    for _ in 0..warmup {
        f()?;
    }
    gpu.wait();
    let mut gpu_ms = Vec::new();
    let mut wall_ms = Vec::new();
    for _ in 0..reps {
        let t0 = Instant::now();
        let g = f()?;
        gpu.wait();
        wall_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        gpu_ms.extend(g);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len() / 2]
    };
    let g = if gpu_ms.len() == reps {
        Some(median(&mut gpu_ms))
    } else {
        None
    };
    Ok((g, median(&mut wall_ms)))
}

fn parse_image(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("image size {s:?}: want WxH, e.g. 96x72");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (w.parse().map_err(|_| bad())?, h.parse().map_err(|_| bad())?);
    if w == 0 || h == 0 || w > 16384 || h > 16384 {
        return Err(bad());
    }
    Ok((w, h))
}

/// The benchmark camera (TUM fr1's intrinsics at 640×480) scaled to `w`×`h`.
fn camera_at(w: u32, h: u32) -> xgs_raster::Camera {
    let c = bench_camera();
    let (sx, sy) = (w as f32 / c.width as f32, h as f32 / c.height as f32);
    xgs_raster::Camera::identity(w, h, c.fx * sx, c.fy * sy, c.cx * sx, c.cy * sy)
}

fn fmt(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into())
}

pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    let a = match &args.what {
        BenchWhat::Raster(a) => a,
        BenchWhat::Thinker(t) => return crate::cmd::bench_thinker::run(t, t.gpu.adapter()),
        BenchWhat::Semantic(s) => return super::bench_semantic::run(s, s.gpu.adapter()),
        BenchWhat::Tracker(t) => return super::bench_tracker::run(t),
    };
    let adapter = a.gpu.adapter();
    let gpu = GpuContext::new(adapter)?;
    let cam = camera_at(a.image.0, a.image.1);
    print_header(&gpu, &cam, a)?;
    let mut r = Renderer::new(&gpu);
    let mut iterations: Vec<(usize, (f64, f64))> = Vec::new();
    for (i, &n) in a.sizes.iter().enumerate() {
        for &ch in &a.channels {
            let host = random_gaussians(n, ch, a.log_scale, &cam, 7 + n as u64);
            if i == 0
                && ch == a.channels[0]
                && let Some(path) = &a.save_scene
            {
                crate::cmd::save_scene(path, &host, &cam)?;
                crate::outln!("saved scene: {} (+ .json camera)", path.display())?;
            }
            let g = GpuGaussians::upload(&gpu, &host)?;
            let grads = time_scene(&gpu, &mut r, &g, &cam, a, n, ch)?;
            if ch == 0 {
                iterations.push((n, optimiser_iterations(&gpu, &g, &cam, a)?));
            }
            if ch == a.channels[0] && !a.tiles.is_empty() {
                tile_sides(&gpu, &g, &cam, a, &grads)?;
            }
        }
    }
    crate::outln!("optimiser iterations (wall ms, no readback inside; RGB-D loss, channels 0):")?;
    for (n, (track, map)) in iterations {
        crate::outln!(
            "{n:>9}  tracking iteration {track:.3} ms   mapping iteration (all groups) {map:.3} ms"
        )?;
    }
    Ok(())
}

/// The adapter, the settings, what the columns measure and the table's header.
fn print_header(gpu: &GpuContext, cam: &xgs_raster::Camera, a: &RasterArgs) -> anyhow::Result<()> {
    crate::outln!("xgs bench raster — adapter: {}", gpu.describe())?;
    crate::outln!(
        "image {}x{}, log-scale {}, median of {} renders after {} warm-ups",
        cam.width,
        cam.height,
        a.log_scale,
        a.reps,
        a.warmup
    )?;
    if !gpu.has_timestamps() {
        crate::outln!(
            "(no timestamp queries on this adapter: GPU column empty, wall time includes submission and sync)"
        )?;
    }
    crate::outln!(
        "Renders are GPU-driven (no readback; capacity = 1.25 × the intersections of a first exact render)."
    )?;
    crate::outln!(
        "gpu = timestamp queries around the kernels; wall = submit to idle, as an application sees it."
    )?;
    crate::outln!(
        "{:>9} {:>3} {:>9} {:>9} {:>10} {:>10} {:>10} {:>9}  grid fwd (gpu ms, speed-up vs s=1, % of s²)",
        "N",
        "ch",
        "fwd gpu",
        "fwd wall",
        "fwd+bwd g",
        "fwd+bwd w",
        "pose bwd g",
        "isects"
    )?;
    Ok(())
}

/// Times the scene `g` of `n` Gaussians with `ch` channels (forward, forward + backward,
/// pose-only backward, the grid-sampled forward) and prints its row; returns the output
/// gradients its backward used.
fn time_scene(
    gpu: &GpuContext,
    r: &mut Renderer,
    g: &GpuGaussians,
    cam: &xgs_raster::Camera,
    a: &RasterArgs,
    n: usize,
    ch: u32,
) -> anyhow::Result<OutputGrads> {
    r.set_gpu_driven(None);
    let isects = r
        .render_gpu(g, cam, &RenderOptions::default())?
        .intersections;
    r.set_gpu_driven(Some(isects + isects / 4 + 1024));
    let full = RenderOptions::default();
    let (fg, fw) = time(gpu, a.warmup, a.reps, || {
        r.render_gpu(g, cam, &full)?;
        Ok(r.last_gpu_ms()?)
    })?;
    // Backward: random dL/d(outputs), uploaded once.
    r.render_gpu(g, cam, &full)?;
    let px = (cam.width * cam.height) as usize;
    let grads = random_output_grads(px, ch as usize);
    r.upload_output_grads(g, &grads)?;
    let out = GpuGradients::new(gpu, g);
    let (bg, bw) = time(gpu, a.warmup, a.reps, || {
        r.render_gpu(g, cam, &full)?;
        r.backward_gpu(g, &out, false)?;
        Ok(r.last_gpu_ms()?
            .zip(r.last_backward_gpu_ms()?)
            .map(|(f, b)| f + b))
    })?;
    let (pg, _) = time(gpu, a.warmup, a.reps, || {
        r.render_gpu(g, cam, &full)?;
        r.backward_gpu(g, &out, true)?;
        Ok(r.last_backward_gpu_ms()?)
    })?;
    let grid = grid_strides(gpu, r, g, cam, a, fg.unwrap_or(fw))?;
    crate::outln!(
        "{:>9} {:>3} {:>9} {:>9.3} {:>10} {:>10.3} {:>10} {:>9} {grid}",
        n,
        ch,
        fmt(fg),
        fw,
        fmt(bg),
        bw,
        fmt(pg),
        isects
    )?;
    Ok(grads)
}

/// The grid-sampled forward at each of `a.strides` against the full render's `base` ms: the
/// row's last column.
fn grid_strides(
    gpu: &GpuContext,
    r: &mut Renderer,
    g: &GpuGaussians,
    cam: &xgs_raster::Camera,
    a: &RasterArgs,
    base: f64,
) -> anyhow::Result<String> {
    let mut grid = String::new();
    for &s in &a.strides {
        let opts = RenderOptions::grid(s, s / 2, s / 3);
        let (sg, sw) = time(gpu, a.warmup, a.reps, || {
            r.render_gpu(g, cam, &opts)?;
            Ok(r.last_gpu_ms()?)
        })?;
        let t = sg.unwrap_or(sw);
        grid.push_str(&format!(
            " s={s}: {t:.3} ×{:.1} ({:.0}%)",
            base / t,
            100.0 * base / t / (s * s) as f64
        ));
    }
    Ok(grid)
}

/// Forward + backward wall time at each of `a.tiles`, as a ratio to the adapter's own side.
fn tile_sides(
    gpu: &GpuContext,
    g: &GpuGaussians,
    cam: &xgs_raster::Camera,
    a: &RasterArgs,
    grads: &OutputGrads,
) -> anyhow::Result<()> {
    let own = xgs_raster::kernels::full_tile_size(gpu);
    let mut sides = a.tiles.clone();
    if !sides.contains(&own) {
        sides.insert(0, own);
    }
    use xgs_raster::kernels::rasterize::Staging;
    use xgs_raster::kernels::rasterize_backward::Accumulation;
    let own_staging = Staging::for_gpu(gpu);
    let other = match own_staging {
        Staging::SharedMemory => Staging::SubgroupShuffle,
        Staging::SubgroupShuffle => Staging::SharedMemory,
    };
    let mut rows = Vec::new();
    // The adapter's own staging at every side, then the other staging at its own side (subgroup
    // shuffles need the SUBGROUP feature).
    let mut runs: Vec<(u32, Staging)> = sides.iter().map(|&s| (s, own_staging)).collect();
    if other == Staging::SharedMemory || gpu.features.contains(xgs_raster::wgpu::Features::SUBGROUP)
    {
        runs.push((own, other));
    }
    for &(side, staging) in &runs {
        let mut r = Renderer::with_paths(gpu, Accumulation::for_gpu(gpu), staging);
        r.set_full_tile(side)?;
        let full = RenderOptions::default();
        r.render_gpu(g, cam, &full)?;
        r.upload_output_grads(g, grads)?;
        let out = GpuGradients::new(gpu, g);
        let (_, w) = time(gpu, a.warmup, a.reps, || {
            r.render_gpu(g, cam, &full)?;
            r.backward_gpu(g, &out, false)?;
            Ok(None)
        })?;
        rows.push((side, staging, w, r.last_stats().intersections));
    }
    let base = rows
        .iter()
        .find(|r| r.0 == own && r.1 == own_staging)
        .map(|r| r.2)
        .unwrap_or(1.0);
    let cells: Vec<String> = rows
        .iter()
        .map(|(side, staging, w, isects)| {
            let tag = if *staging == own_staging {
                String::new()
            } else {
                format!(" {staging:?}")
            };
            format!(
                "{side}×{side}{tag}: {w:.3} ms ×{:.2} ({isects} isects)",
                base / w
            )
        })
        .collect();
    crate::outln!(
        "{:>13} fwd+bwd wall per tile side (speed-up vs this adapter's {own}×{own}, {own_staging:?} staging): {}",
        "",
        cells.join("   ")
    )?;
    Ok(())
}

/// Wall ms of one tracking iteration (render + loss + pose-only backward + Adam on τ + pose
/// update) and one mapping iteration (render + loss + full backward + Adam on every group).
fn optimiser_iterations(
    gpu: &GpuContext,
    g: &GpuGaussians,
    cam: &xgs_raster::Camera,
    a: &RasterArgs,
) -> anyhow::Result<(f64, f64)> {
    use xgs_raster::kernels::loss_rgbd::LossRgbdConfig;
    use xgs_raster::optim::{LearningRates, Optimizer, Target};
    let opts = RenderOptions::default();
    let mut opt = Optimizer::new(gpu, g, cam, &opts)?;
    let px = (cam.width * cam.height) as usize;
    let target = Target::upload(
        gpu,
        cam.width,
        cam.height,
        &vec![[0.5; 3]; px],
        &vec![3.0; px],
    )?;
    let loss = LossRgbdConfig::default();
    let pose = opt.pose_buffer(cam);
    let (_, track) = time(gpu, a.warmup, a.reps, || {
        opt.step_pose(g, cam, &opts, &pose, &target, &loss, 1e-4)?;
        Ok(None)
    })?;
    // Mapping steps change the Gaussians: work on a copy.
    let copy = GpuGaussians::upload(gpu, &g.download(gpu)?)?;
    let lr = LearningRates::default();
    let (_, map) = time(gpu, a.warmup, a.reps, || {
        opt.step_gaussians(&copy, cam, &opts, &target, &loss, &lr)?;
        Ok(None)
    })?;
    Ok((track, map))
}

fn random_output_grads(px: usize, channels: usize) -> OutputGrads {
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let mut v = || rng.random_range(-1e-3f32..1e-3);
    OutputGrads {
        rgb: (0..px).map(|_| [v(), v(), v()]).collect(),
        depth: (0..px).map(|_| v()).collect(),
        alpha: (0..px).map(|_| v()).collect(),
        features: (0..px * channels).map(|_| v()).collect(),
    }
}
