//! `xgs bench semantic`: the semantic phase's per-component GPU times on one view at several
//! grid strides, measured in one run against stride 1: VQ update (one keyframe's dense
//! features), target construction (host, per offset), semantic forward (softmax + frozen-view
//! blend + decode/loss) and backward (frozen-view logit backward + softmax backward), the
//! frozen view's one-off capture, the semantic render rate (L weights + decode to D at full
//! resolution) and, as its yardstick, an ordinary 64-channel feature render of the same map and
//! view with the ratio of the two (the target: ≤ 3). The VQ line gives its GPU time per
//! kernel where the adapter has timestamps. `scripts/bench-semantic.sh NEW BASE` runs two
//! builds alternately and prints every figure with the ratio.

use std::time::Instant;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use xgs_core::camera::Intrinsics;
use xgs_core::perceiver::semantic::phase::TargetSource;
use xgs_raster::random::{bench_camera, random_gaussians};
use xgs_raster::semantic::SampleGrid;
use xgs_raster::semantic::{FrozenView, SemanticField, SemanticLoss, SemanticStep, TargetTable};
use xgs_raster::vq::{GpuVq, VqConfig};
use xgs_raster::{GpuContext, GpuGaussians, Renderer};

#[derive(clap::Args)]
pub struct SemanticBenchArgs {
    #[command(flatten)]
    pub gpu: crate::cmd::GpuArgs,
    /// A map PLY (e.g. an `xgs run` output's map/map.ply); random Gaussians without it.
    #[arg(long)]
    pub ply: Option<std::path::PathBuf>,
    /// keyframes.txt of the run that made the map: the view is its first keyframe's pose
    /// (without it: the identity pose, right for random scenes).
    #[arg(long)]
    pub keyframes: Option<std::path::PathBuf>,
    /// Random Gaussians when no --ply is given.
    #[arg(long, default_value_t = 250_000)]
    pub gaussians: usize,
    #[arg(long, default_value_t = 64)]
    pub codewords: u32,
    #[arg(long, default_value_t = 512)]
    pub dim: u32,
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    #[arg(long, default_value_t = 480)]
    pub height: u32,
    /// Dense feature map size of the target (and the VQ batch), W_f×H_f.
    #[arg(long, default_value = "80x60")]
    pub cells: String,
    #[arg(long, value_delimiter = ',', default_values_t = [1u32, 2, 4, 8])]
    pub strides: Vec<u32>,
    #[arg(long, default_value_t = 20)]
    pub reps: usize,
    #[arg(long, default_value_t = 3)]
    pub warmup: usize,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub fn run(a: &SemanticBenchArgs, adapter: Option<&str>) -> anyhow::Result<()> {
    let (wf, hf) = check_args(a)?;
    let gpu = GpuContext::new(adapter)?;
    let cam = bench_view(a)?;
    let host = map_geometry(a, &cam)?;
    let g = GpuGaussians::upload(&gpu, &host)?;
    print_header(a, &gpu, &g, wf, hf);
    let timestamps = gpu.has_timestamps();
    if !timestamps {
        println!("(no timestamp queries: times are wall clock, submit to idle)");
    }
    let view = capture_frozen_view(&gpu, &g, &cam, a)?;
    let mut rng = StdRng::seed_from_u64(3);
    let cells = (wf * hf) as usize;
    let vq = time_vq_update(&gpu, a, cells, &mut rng)?;
    let mut scene = SemanticScene::new(&gpu, a, view, vq, &g, (wf, hf), &mut rng)?;
    scene.time_strides(&gpu, a, timestamps, &mut rng)?;
    let sem = scene.time_render(a, timestamps)?;
    compare_with_feature_render(&gpu, &host, &cam, a, sem)
}

/// The dense target size W_f×H_f, once the other arguments are checked.
fn check_args(a: &SemanticBenchArgs) -> anyhow::Result<(u32, u32)> {
    anyhow::ensure!(a.reps > 0, "--reps must be at least 1");
    anyhow::ensure!(
        a.strides.iter().all(|&s| (1..=64).contains(&s)),
        "--strides must be in 1..=64"
    );
    a.cells
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)))
        .filter(|&(w, h)| w > 0 && h > 0)
        .ok_or_else(|| anyhow::anyhow!("--cells must look like 80x60"))
}

/// The bench camera scaled to --width×--height, at the first keyframe's pose of --keyframes.
fn bench_view(a: &SemanticBenchArgs) -> anyhow::Result<xgs_raster::Camera> {
    let base = bench_camera();
    let k = Intrinsics {
        fx: base.fx as f64 * a.width as f64 / 640.0,
        fy: base.fy as f64 * a.height as f64 / 480.0,
        cx: base.cx as f64 * a.width as f64 / 640.0,
        cy: base.cy as f64 * a.height as f64 / 480.0,
        width: a.width,
        height: a.height,
        distortion: None,
    };
    let pose = match &a.keyframes {
        Some(p) => xgs_core::perceiver::files::outputs::read_keyframes(p)?
            .first()
            .map(|r| r.pose)
            .ok_or_else(|| anyhow::anyhow!("{}: no keyframes", p.display()))?,
        None => xgs_core::se3::Pose::identity(),
    };
    Ok(xgs_core::perceiver::mapping::snapshot::gpu_camera(
        &pose, &k,
    ))
}

/// The Gaussians of --ply, or random ones in front of `cam`, without features.
fn map_geometry(
    a: &SemanticBenchArgs,
    cam: &xgs_raster::Camera,
) -> anyhow::Result<xgs_raster::Gaussians> {
    let mut host = match &a.ply {
        Some(p) => xgs_core::map::read_ply(p)?.gaussians,
        None => random_gaussians(a.gaussians, 0, -4.5, cam, 7),
    };
    // Geometry only: the logits live in the semantic field.
    host.channels = 0;
    host.features.clear();
    Ok(host)
}

fn print_header(a: &SemanticBenchArgs, gpu: &GpuContext, g: &GpuGaussians, wf: u32, hf: u32) {
    let (l, d) = (a.codewords, a.dim);
    println!("xgs bench semantic — adapter: {}", gpu.describe());
    println!(
        "{} Gaussians ({}), {}×{}, L = {l}, D = {d}, dense targets {wf}×{hf}, median of {} after {} warm-ups",
        g.len,
        a.ply
            .as_ref()
            .map_or("random".to_string(), |p| p.display().to_string()),
        a.width,
        a.height,
        a.reps,
        a.warmup
    );
}

/// Frozen view: one ordinary render + copies, once per view and keyframe.
fn capture_frozen_view(
    gpu: &GpuContext,
    g: &GpuGaussians,
    cam: &xgs_raster::Camera,
    a: &SemanticBenchArgs,
) -> anyhow::Result<FrozenView> {
    let mut renderer = Renderer::new(gpu);
    let mut cap = Vec::new();
    let mut view = None;
    for _ in 0..a.warmup + a.reps {
        let t0 = Instant::now();
        view = Some(FrozenView::capture(&mut renderer, g, cam)?);
        gpu.wait();
        cap.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let view = view.expect("at least one rep");
    println!(
        "frozen view capture (once per view): {:.3} ms wall, {} intersections, {:.1} MB",
        median(&mut cap[a.warmup..]),
        view.intersections,
        view.bytes() as f64 / 1e6
    );
    Ok(view)
}

/// VQ update of one keyframe's dense features (`cells` of them); returns the VQ, whose
/// codebook the semantic step decodes with.
fn time_vq_update(
    gpu: &GpuContext,
    a: &SemanticBenchArgs,
    cells: usize,
    rng: &mut StdRng,
) -> anyhow::Result<GpuVq> {
    let (l, d) = (a.codewords, a.dim);
    let feats: Vec<f32> = (0..cells * d as usize)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let init = feats[..(l * d) as usize].to_vec();
    let mut vq = GpuVq::new(
        gpu,
        VqConfig {
            codewords: l,
            ..VqConfig::paper(d)
        },
        &init,
    )?;
    let rows: Vec<u32> = (0..l).map(|i| i * 17 % cells as u32).collect();
    let reservoir = feats[..(256.min(cells) * d as usize)].to_vec();
    let mut vq_ms = Vec::new();
    let mut vq_gpu: [Vec<f64>; 4] = Default::default();
    for i in 0..a.warmup + a.reps {
        let t0 = Instant::now();
        vq.update(&feats, &reservoir, &rows)?;
        gpu.wait();
        if i >= a.warmup {
            vq_ms.push(t0.elapsed().as_secs_f64() * 1e3);
            if let Some(t) = vq.last_gpu_ms()? {
                for (v, x) in vq_gpu.iter_mut().zip(t.iter().chain([&t.iter().sum()])) {
                    v.push(*x);
                }
            }
        }
    }
    let gpu_part = vq_gpu_part(&mut vq_gpu, cells, l, d);
    println!(
        "VQ update ({} features of D = {d}, L = {l}; upload + assign + accumulate + EMA): {:.3} ms wall{gpu_part}",
        cells,
        median(&mut vq_ms),
    );
    Ok(vq)
}

/// The VQ line's GPU times per kernel and in all (`vq_gpu`: assign, accumulate, EMA, sum),
/// empty where the adapter has no timestamps.
fn vq_gpu_part(vq_gpu: &mut [Vec<f64>; 4], cells: usize, l: u32, d: u32) -> String {
    match vq_gpu
        .iter_mut()
        .map(|v| (!v.is_empty()).then(|| median(v)))
        .collect::<Option<Vec<f64>>>()
    {
        Some(t) => format!(
            ", {:.3} ms GPU (assign {:.3}, accumulate {:.3}, EMA {:.3}; {:.0} M multiply-adds)",
            t[3],
            t[0],
            t[1],
            t[2],
            (cells as u64 * u64::from(l * d)) as f64 / 1e6
        ),
        None => String::new(),
    }
}

/// What the semantic step works on: the frozen view, the codebook, the dense targets and the
/// field being trained.
struct SemanticScene {
    view: FrozenView,
    vq: GpuVq,
    source: TargetSource,
    table: TargetTable,
    field: SemanticField,
}

/// The semantic step's times at one stride, one entry per timed iteration.
#[derive(Default)]
struct StrideTimes {
    samples: usize,
    targets: Vec<f64>,
    fwd: Vec<f64>,
    bwd: Vec<f64>,
    adam: Vec<f64>,
    wall: Vec<f64>,
}

impl SemanticScene {
    /// A dense target map D×H_f×W_f, as a feature source would give it, and a field of random
    /// logits over `g`.
    fn new(
        gpu: &GpuContext,
        a: &SemanticBenchArgs,
        view: FrozenView,
        vq: GpuVq,
        g: &GpuGaussians,
        (wf, hf): (u32, u32),
        rng: &mut StdRng,
    ) -> anyhow::Result<SemanticScene> {
        let (l, d) = (a.codewords, a.dim);
        let cells = (wf * hf) as usize;
        let dense: Vec<f32> = (0..cells * d as usize)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let source = TargetSource::dense(a.width, a.height, wf, hf, d as usize, &dense);
        let table = TargetTable::upload(gpu, source.table(), d)?;
        let mut field = SemanticField::new(gpu, g.len, l)?;
        let logits: Vec<f32> = (0..g.len as usize * l as usize)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        field.set_logits(&logits)?;
        Ok(SemanticScene {
            view,
            vq,
            source,
            table,
            field,
        })
    }

    /// The table of the semantic step (targets, forward, backward, Adam) per stride.
    fn time_strides(
        &mut self,
        gpu: &GpuContext,
        a: &SemanticBenchArgs,
        timestamps: bool,
        rng: &mut StdRng,
    ) -> anyhow::Result<()> {
        println!(
            "{:>3} {:>9} {:>11} {:>11} {:>11} {:>9} {:>9}  (ms; speed-up vs s=1 and % of s²)",
            "s", "samples", "targets", "fwd", "bwd", "fwd+bwd", "adam"
        );
        let mut base_iter = None;
        for &s in &a.strides {
            let mut t = self.time_stride(gpu, a, s, rng)?;
            let samples = t.samples;
            let (f, b, ad) = if timestamps {
                (median(&mut t.fwd), median(&mut t.bwd), median(&mut t.adam))
            } else {
                (median(&mut t.wall), 0.0, 0.0)
            };
            let iter = f + b;
            let b0 = *base_iter.get_or_insert(iter);
            println!(
                "{s:>3} {samples:>9} {:>11.3} {f:>11.3} {b:>11.3} {iter:>9.3} {ad:>9.3}  ×{:.2} ({:.0}% of s²)",
                median(&mut t.targets),
                b0 / iter,
                100.0 * b0 / iter / (s * s) as f64
            );
        }
        Ok(())
    }

    /// Semantic steps on stride-`s` grids at random offsets.
    fn time_stride(
        &mut self,
        gpu: &GpuContext,
        a: &SemanticBenchArgs,
        s: u32,
        rng: &mut StdRng,
    ) -> anyhow::Result<StrideTimes> {
        let mut t = StrideTimes::default();
        for i in 0..a.warmup + a.reps {
            let grid = SampleGrid {
                stride: s,
                offset: [rng.random_range(0..s), rng.random_range(0..s)],
            };
            let t0 = Instant::now();
            let target_rows = self.source.rows(grid);
            let tt = t0.elapsed().as_secs_f64() * 1e3;
            t.samples = target_rows.len();
            let step = SemanticStep {
                view: &self.view,
                codebook: &self.vq.codebook,
                table: &self.table,
                rows: &target_rows,
                grid,
                loss: SemanticLoss {
                    lambda_cos: 1.0,
                    lambda_l1: 1.0,
                },
                lr: 0.01,
            };
            let t1 = Instant::now();
            self.field.step(&step)?;
            gpu.wait();
            let wall = t1.elapsed().as_secs_f64() * 1e3;
            if i >= a.warmup {
                t.targets.push(tt);
                t.wall.push(wall);
                if let Some((f, b, ad)) = self.field.last_gpu_times()? {
                    t.fwd.push(f);
                    t.bwd.push(b);
                    t.adam.push(ad);
                }
            }
        }
        Ok(t)
    }

    /// Semantic render: L weights + decode to D at full resolution; returns its ms, GPU where
    /// timed, else wall.
    fn time_render(&mut self, a: &SemanticBenchArgs, timestamps: bool) -> anyhow::Result<f64> {
        let (l, d) = (a.codewords, a.dim);
        let full = SampleGrid {
            stride: 1,
            offset: [0, 0],
        };
        let mut r_ms = Vec::new();
        let mut r_gpu = Vec::new();
        for i in 0..a.warmup + a.reps {
            let t0 = Instant::now();
            self.field
                .render(&self.view, full, Some((&self.vq.codebook, d)))?;
            if i >= a.warmup {
                r_ms.push(t0.elapsed().as_secs_f64() * 1e3);
                if let Some((f, _, _)) = self.field.last_gpu_times()? {
                    r_gpu.push(f);
                }
            }
        }
        let wall = median(&mut r_ms);
        let sem_gpu = (!r_gpu.is_empty()).then(|| median(&mut r_gpu));
        match timestamps {
            true => {
                let t = median(&mut r_gpu);
                println!(
                    "semantic render {}×{} (softmax + blend {l} weights + decode to {d}): {t:.3} ms GPU = {:.0} FPS (wall incl. readback of {:.0} MB: {wall:.3} ms)",
                    a.width,
                    a.height,
                    1e3 / t,
                    (a.width * a.height * d * 4) as f64 / 1e6
                );
            }
            false => println!(
                "semantic render {}×{}: {wall:.3} ms wall incl. readback = {:.0} FPS",
                a.width,
                a.height,
                1e3 / wall
            ),
        }
        Ok(sem_gpu.unwrap_or(wall))
    }
}

/// The yardstick: an ordinary 64-channel feature render of the same map and view (the
/// whole pipeline: projection, sort, blend), as `xgs bench raster` times it, against the
/// semantic render's `sem` ms.
fn compare_with_feature_render(
    gpu: &GpuContext,
    host: &xgs_raster::Gaussians,
    cam: &xgs_raster::Camera,
    a: &SemanticBenchArgs,
    sem: f64,
) -> anyhow::Result<()> {
    let (feat_gpu, feat_wall) = feature_render(gpu, host, cam, a)?;
    let feat = feat_gpu.unwrap_or(feat_wall);
    println!(
        "feature render {}×{} of the same map (64 channels, project + sort + blend): {feat:.3} ms {} = {:.0} FPS",
        a.width,
        a.height,
        if feat_gpu.is_some() { "GPU" } else { "wall" },
        1e3 / feat
    );
    println!(
        "semantic render / feature render: ×{:.2} (target: ≤ ×3)",
        sem / feat
    );
    Ok(())
}

/// GPU (when timed) and wall ms of a 64-channel feature render of `host`'s geometry with
/// random features, GPU-driven as `xgs bench raster` renders.
fn feature_render(
    gpu: &GpuContext,
    host: &xgs_raster::Gaussians,
    cam: &xgs_raster::Camera,
    a: &SemanticBenchArgs,
) -> anyhow::Result<(Option<f64>, f64)> {
    let mut host = host.clone();
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    host.channels = 64;
    host.features = (0..host.len() * 64)
        .map(|_| rng.random_range(0.0..1.0))
        .collect();
    let g = GpuGaussians::upload(gpu, &host)?;
    let mut r = Renderer::new(gpu);
    let opts = xgs_raster::RenderOptions::default();
    let isects = r.render_gpu(&g, cam, &opts)?.intersections;
    r.set_gpu_driven(Some(isects + isects / 4 + 1024));
    let (mut t_gpu, mut t_wall) = (Vec::new(), Vec::new());
    for i in 0..a.warmup + a.reps {
        let t0 = Instant::now();
        r.render_gpu(&g, cam, &opts)?;
        gpu.wait();
        if i >= a.warmup {
            t_wall.push(t0.elapsed().as_secs_f64() * 1e3);
            t_gpu.extend(r.last_gpu_ms()?);
        }
    }
    let g_ms = (!t_gpu.is_empty()).then(|| median(&mut t_gpu));
    Ok((g_ms, median(&mut t_wall)))
}
