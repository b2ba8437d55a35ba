//! `xgs run`: the Perceiver over a sequence (or the built-in synthetic scene), with progress
//! (phase, elapsed, FPS, ETA), Ctrl-C handling and the `--out` policy; and `xgs config`: the
//! default configuration as commented TOML.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use xgs_core::perceiver::config::profile::{cpu_profile, is_cpu_adapter, profile_changes};
use xgs_core::perceiver::config::{Mode, SlamConfig};
use xgs_core::perceiver::files::metrics::Metrics;
use xgs_core::perceiver::online::run::{Progress, run as run_perceiver};
use xgs_core::perceiver::online::status::{Phase, RunStatus};
use xgs_core::runs::outdir::Spelling;
use xgs_core::runs::{ConfigOverrides, RunRequest};
use xgs_core::synth::prior_sim::SimPriorConfig;
use xgs_raster::GpuContext;

mod progress_line;

use super::progress::{fmt_duration, fmt_fps};
use progress_line::ProgressLine;

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Sequence folder (TUM, Replica, ScanNet, generic camera.toml folder) or .mcap file;
    /// default: the built-in synthetic scene, rendered into OUT/synthetic-input/ (its ground
    /// truth: OUT/synthetic-input/groundtruth.txt).
    pub seq: Option<PathBuf>,
    /// Output folder: trajectory.txt, keyframes.txt, map/, metrics.json, renders/, report.html.
    /// Must be empty or new, unless --force or --resume.
    #[arg(long, value_name = "DIR", default_value = "xgs-run")]
    pub out: PathBuf,
    /// Replace an earlier run's outputs in OUT (removes only the files and folders xgs writes).
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// TOML configuration (see `xgs config`); unknown keys and out-of-range values are errors.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// What the sequence supplies for geometry (overrides the config's `mode`): rgbd = sensor
    /// depth, rgb_prior = RGB + VFM depth/pose priors from prior/, rgb = RGB only.
    #[arg(long, value_parser = parse_mode)]
    pub mode: Option<Mode>,
    /// Continue the stopped (Ctrl-C) or killed run in OUT from its checkpoint (same SEQ and
    /// config required).
    #[arg(long)]
    pub resume: bool,
    /// No progress output, only the final summary.
    #[arg(long)]
    pub quiet: bool,
    /// One line per frame on stderr (iterations, keyframe, lost).
    #[arg(long, short)]
    pub verbose: bool,
    /// Process at most this many frames.
    #[arg(long, value_name = "N", value_parser = super::values::at_least_1::<usize>)]
    pub max_frames: Option<usize>,
    /// Read every k-th frame (1 = every frame).
    #[arg(long, value_name = "K", default_value_t = 1, value_parser = super::values::at_least_1::<usize>)]
    pub stride: usize,
    /// Map on the tracking thread (sets the config's `parallel = false`; slower).
    #[arg(long)]
    pub sequential: bool,
    /// End-of-run color refinement iterations (overrides the config's
    /// `color_refinement_iterations`; 0 = off).
    #[arg(long, value_name = "ITERATIONS")]
    pub refine: Option<u32>,
    /// Read VFM priors from this folder (layout of `prior/`) instead of SEQ/prior/.
    #[arg(long, value_name = "DIR")]
    pub prior_dir: Option<PathBuf>,
    /// SIMULATE a VFM prior from the sensor depth and ground truth (for benchmarks of mode
    /// rgb_prior without a model): depth × --prior-scale × (1 + N(0, --prior-noise)).
    #[arg(long)]
    pub simulate_prior: bool,
    /// Global scale error of the simulated prior (factor; 1 = exact).
    #[arg(long, value_name = "FACTOR", default_value_t = 1.05, value_parser = super::values::positive)]
    pub prior_scale: f64,
    /// Relative per-pixel noise of the simulated prior depth (standard deviation, fraction).
    #[arg(long, value_name = "FRACTION", default_value_t = 0.02, value_parser = super::values::non_negative)]
    pub prior_noise: f64,
    /// Shrink frames by this integer factor (overrides the config's `downscale`).
    #[arg(long, value_name = "FACTOR", value_parser = super::values::downscale)]
    pub downscale: Option<u32>,
    /// Write map.ply with only the map's own SH coefficients (default: padded with zero
    /// f_rest_* to degree 3, the layout the Inria 3DGS loader and SIBR expect).
    #[arg(long)]
    pub compact_ply: bool,
    #[command(flatten)]
    pub gpu: super::GpuArgs,
    /// Read semantic inputs from this folder (layout of `semantic/`) instead of SEQ/semantic/.
    #[arg(long, value_name = "DIR")]
    pub semantic_dir: Option<PathBuf>,
    /// Skip semantic distillation even when the sequence has semantic inputs.
    #[arg(long)]
    pub no_semantics: bool,
    /// Iteration counts for the device: `cpu` lowers mapping, semantic and colour
    /// refinement iterations (see `xgs_core::perceiver::config::profile`) so a CPU adapter (lavapipe)
    /// finishes in minutes; `gpu` keeps the configuration as it is; `auto` is `cpu` on a CPU
    /// adapter without --config, else `gpu` (with --config the file is used as written
    /// unless `--profile cpu` is given, which then lowers the file's values). Flags such as
    /// --refine apply after the profile.
    #[arg(long, value_enum, default_value_t = Profile::Auto)]
    pub profile: Profile,
    /// Serve the splat viewer while the run works (as `xgs view` does; --port, --host): the
    /// page follows the map and the trajectory as keyframes are mapped.
    #[arg(long)]
    pub view: bool,
    /// With --view: start only once a page has opened the viewer (so it sees every keyframe).
    #[arg(long, requires = "view")]
    pub view_wait: bool,
    #[command(flatten)]
    pub serve: super::view::ServeArgs,
}

/// `xgs run --profile`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Profile {
    /// `cpu` on a CPU adapter when no --config is given, else `gpu`.
    Auto,
    /// Fewer iterations, for CPU adapters.
    Cpu,
    /// The configuration as it is.
    Gpu,
}

fn parse_mode(s: &str) -> Result<Mode, String> {
    match s {
        "rgbd" => Ok(Mode::Rgbd),
        "rgb_prior" | "rgb-prior" => Ok(Mode::RgbPrior),
        "rgb" => Ok(Mode::Rgb),
        _ => Err(format!("unknown mode {s:?}: one of rgbd, rgb_prior, rgb")),
    }
}

/// What the command line asks for, as the one run description CLI and Python share.
pub fn request(args: &RunArgs) -> RunRequest {
    RunRequest {
        force: args.force,
        resume: args.resume,
        overrides: ConfigOverrides {
            mode: args.mode,
            sequential: args.sequential,
            refine: args.refine,
            downscale: args.downscale,
            no_semantics: args.no_semantics,
        },
        max_frames: args.max_frames,
        stride: args.stride,
        prior_dir: args.prior_dir.clone(),
        semantic_dir: args.semantic_dir.clone(),
        simulate_prior: args.simulate_prior.then(|| SimPriorConfig {
            scale: args.prior_scale,
            noise: args.prior_noise,
            ..SimPriorConfig::default()
        }),
        compact_ply: args.compact_ply,
        command_line: command_line(),
        ..RunRequest::new(args.seq.clone(), args.out.clone())
    }
}

/// Whether `--profile` picks the CPU profile on this adapter.
pub fn wants_cpu_profile(args: &RunArgs, info: &xgs_raster::wgpu::AdapterInfo) -> bool {
    match args.profile {
        Profile::Cpu => true,
        Profile::Gpu => false,
        Profile::Auto => args.config.is_none() && is_cpu_adapter(info),
    }
}

/// The file's configuration, or the defaults.
fn base_config(args: &RunArgs) -> anyhow::Result<SlamConfig> {
    Ok(match &args.config {
        Some(p) => SlamConfig::read(p)?,
        None => SlamConfig::default(),
    })
}

/// The file's configuration (or the defaults), the CPU profile if `cpu`, then the flags.
pub fn config_with_profile(args: &RunArgs, cpu: bool) -> anyhow::Result<SlamConfig> {
    let mut cfg = base_config(args)?;
    if cpu {
        cfg = cpu_profile(&cfg);
    }
    Ok(request(args).overrides.apply(cfg)?)
}

/// A run stopped by Ctrl-C after writing its checkpoint and partial outputs (exit 130).
#[derive(Debug)]
pub struct Interrupted {
    pub out: PathBuf,
    pub resume_command: String,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "interrupted: a checkpoint and the outputs so far (metrics.json says \"partial\": true) are in {}\ncontinue with:\n  {}",
            self.out.display(),
            self.resume_command
        )
    }
}

impl std::error::Error for Interrupted {}

/// This command line again, with `--resume` instead of `--force`.
fn resume_command() -> String {
    let quote = |a: String| {
        if !a.is_empty()
            && a.chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_./=:,@+".contains(c))
        {
            a
        } else {
            format!("'{}'", a.replace('\'', r"'\''"))
        }
    };
    let mut args: Vec<String> = std::env::args().filter(|a| a != "--force").collect();
    if !args.iter().any(|a| a == "--resume") {
        args.push("--resume".into());
    }
    args.into_iter().map(quote).collect::<Vec<_>>().join(" ")
}

fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    // Everything that can be checked without work is checked first, the GPU opened last.
    let req = request(args);
    let mut cfg = req.check(base_config(args)?)?;
    let seq_path = req.prepare(Spelling::CLI)?;
    let seq = req.open(&seq_path, &cfg)?;
    let k = *seq.intrinsics();
    let f = cfg.downscale.max(1);
    let gpu = GpuContext::new(args.gpu.adapter())?;
    let profile_note = apply_profile(args, &gpu, &mut cfg)?;
    if !args.quiet {
        eprintln!(
            "xgs run: {} ({}, {}×{}), mode {}, on {}",
            seq_path.display(),
            seq.layout(),
            k.width / f,
            k.height / f,
            cfg.mode.name(),
            gpu.info.name
        );
    }
    if let Some(note) = &profile_note {
        crate::outln!("{note}")?;
    }
    let mut live = start_live_view(args, &gpu)?;
    let status = Arc::new(RunStatus::default());
    install_ctrlc(&status);
    let progress = ProgressLine::start(seq.len_hint(), &status, args.quiet, args.verbose);
    let mut on_frame = |p: &Progress| {
        progress.print_frame(p.frame);
        if let Some(l) = live.as_mut() {
            l.on_frame(p);
        }
        progress.record_frame(p.frame);
    };
    let opts = req.run_options(&seq_path, &cfg, status.clone());
    let result = run_perceiver(&gpu, seq, &cfg, &opts, &mut on_frame);
    let started = progress.started;
    progress.finish();
    if let Some(l) = live {
        l.finish(&args.out);
    }
    let metrics = match result {
        Err(e @ xgs_core::Error::Stopped { .. }) => {
            anyhow::bail!("{e}\ncontinue with:\n  {}", resume_command())
        }
        r => r?,
    };
    print_summary(args, &metrics, started)?;
    if metrics.partial {
        return Err(Interrupted {
            out: args.out.clone(),
            resume_command: resume_command(),
        }
        .into());
    }
    Ok(())
}

/// Switches `cfg` to the CPU profile when `--profile` picks it; returns the line that says so.
fn apply_profile(
    args: &RunArgs,
    gpu: &GpuContext,
    cfg: &mut SlamConfig,
) -> anyhow::Result<Option<String>> {
    if !wants_cpu_profile(args, &gpu.info) {
        return Ok(None);
    }
    let with = config_with_profile(args, true)?;
    let changes = profile_changes(cfg, &with);
    *cfg = with;
    Ok(Some(if changes.is_empty() {
        "CPU profile: the configuration already asks for no more than it".to_string()
    } else {
        format!(
            "{} adapter: CPU profile ({}; --profile gpu keeps the configuration as written)",
            if is_cpu_adapter(&gpu.info) {
                "CPU"
            } else {
                "GPU"
            },
            changes.join(", ")
        )
    }))
}

/// With --view, the live viewer, serving (and with --view-wait, opened) before the run starts.
fn start_live_view(
    args: &RunArgs,
    gpu: &GpuContext,
) -> anyhow::Result<Option<super::view_live::LiveView>> {
    if !args.view {
        return Ok(None);
    }
    let l = super::view_live::LiveView::start(&args.serve, &args.out, gpu)?;
    crate::outln!("xgs run: live viewer at {}", l.url())?;
    crate::out::flush()?;
    if args.view_wait {
        eprintln!("xgs run: waiting for a page to open {}", l.url());
        l.wait_for_viewer();
    }
    Ok(Some(l))
}

/// The final summary: the metrics, the wall time per phase and where the outputs are.
fn print_summary(args: &RunArgs, metrics: &Metrics, started: Instant) -> anyhow::Result<()> {
    let opt = |v: Option<f64>, scale: f64, unit: &str| {
        v.map_or("n/a".to_string(), |x| format!("{:.3}{unit}", x * scale))
    };
    crate::outln!(
        "{}{} frames, {} keyframes, {} Gaussians, {} lost; {} FPS; ATE {}; PSNR {}; SSIM {}",
        if metrics.partial { "PARTIAL: " } else { "" },
        metrics.frames,
        metrics.keyframes,
        metrics.gaussians,
        metrics.lost_frames.len(),
        fmt_fps(metrics.fps),
        opt(metrics.ate_rmse_m, 100.0, " cm"),
        opt(metrics.psnr, 1.0, " dB"),
        opt(metrics.ssim, 1.0, ""),
    )?;
    let phases: Vec<String> = metrics
        .phases_s
        .iter()
        .filter(|(_, s)| *s >= 0.0005)
        .map(|(l, s)| format!("{l} {}", fmt_duration(*s)))
        .collect();
    crate::outln!(
        "wall time {}: {}",
        fmt_duration(started.elapsed().as_secs_f64()),
        phases.join(", ")
    )?;
    crate::outln!(
        "outputs in {} (open {} in a browser)",
        args.out.display(),
        args.out.join("report.html").display()
    )?;
    Ok(())
}

/// First Ctrl-C: stop after the current frame, keeping a checkpoint and writing partial
/// outputs. Second: quit at once.
fn install_ctrlc(status: &Arc<RunStatus>) {
    let status = status.clone();
    let r = ctrlc::set_handler(move || {
        if status.stop_requested() {
            eprintln!("\nxgs: second interrupt: quitting without writing outputs");
            std::process::exit(130);
        }
        status.request_stop();
        match status.phase() {
            Phase::Refinement | Phase::WritingOutputs | Phase::Done => eprintln!(
                "\nxgs: interrupt: every frame is done; finishing the outputs (Ctrl-C again to quit at once)"
            ),
            _ => eprintln!(
                "\nxgs: interrupt: finishing this frame, then writing a checkpoint and the outputs so far (Ctrl-C again to quit at once)"
            ),
        }
    });
    if let Err(e) = r {
        eprintln!("xgs: warning: Ctrl-C will not stop the run cleanly: {e}");
    }
}

#[derive(clap::Args, Debug)]
pub struct ConfigArgs {
    /// Write the TOML to this file instead of printing it.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

pub fn config(args: &ConfigArgs) -> anyhow::Result<()> {
    let text = SlamConfig::default().to_commented_toml();
    match &args.out {
        Some(p) => xgs_core::io::write_atomic(p, text.as_bytes())?,
        None => crate::out!("{text}")?,
    }
    Ok(())
}
