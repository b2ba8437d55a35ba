//! `xgs run`: the Perceiver over a sequence (or the built-in synthetic scene), with a progress
//! bar, and `xgs config`: the default configuration as TOML.

use std::path::{Path, PathBuf};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use xgs_core::io::{OpenOptions, open_sequence};
use xgs_core::perceiver::run::{Progress, RunOptions, run as run_perceiver};
use xgs_core::slam::{Mode, SlamConfig};
use xgs_core::synth::prior_sim::SimPriorConfig;
use xgs_core::synth::{SynthConfig, write_scene};
use xgs_raster::GpuContext;

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Sequence folder (TUM, Replica, ScanNet, generic camera.toml folder) or .mcap file;
    /// default: the built-in synthetic scene, rendered into OUT/synthetic-input/.
    pub seq: Option<PathBuf>,
    /// Output folder: trajectory.txt, keyframes.txt, map/, metrics.json, renders/, report.html.
    #[arg(long, value_name = "DIR", default_value = "xgs-run")]
    pub out: PathBuf,
    /// TOML configuration (see `xgs config`); unknown keys are errors.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Overrides the config's mode.
    #[arg(long, value_parser = parse_mode)]
    pub mode: Option<Mode>,
    /// Continue the killed run in OUT from its checkpoint (same config required).
    #[arg(long)]
    pub resume: bool,
    /// No progress bar, only the final summary.
    #[arg(long)]
    pub quiet: bool,
    /// One line per frame on stderr (iterations, keyframe, lost).
    #[arg(long, short)]
    pub verbose: bool,
    /// Process at most this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Read every k-th frame.
    #[arg(long, default_value_t = 1)]
    pub stride: usize,
    /// Map on the tracking thread (deterministic; slower).
    #[arg(long)]
    pub sequential: bool,
    /// Overrides the config's end-of-run colour refinement iterations.
    #[arg(long)]
    pub refine: Option<u32>,
    /// Read VFM priors from this folder (layout of `prior/`) instead of SEQ/prior/.
    #[arg(long, value_name = "DIR")]
    pub prior_dir: Option<PathBuf>,
    /// SIMULATE a VFM prior from the sensor depth and ground truth (for benchmarks of mode
    /// rgb_prior without a model): depth × --prior-scale × (1 + N(0, --prior-noise)).
    #[arg(long)]
    pub simulate_prior: bool,
    /// Global scale error of the simulated prior.
    #[arg(long, default_value_t = 1.05)]
    pub prior_scale: f64,
    /// Relative per-pixel noise of the simulated prior depth.
    #[arg(long, default_value_t = 0.02)]
    pub prior_noise: f64,
    /// Shrink frames by this integer factor (overrides the config's `downscale`).
    #[arg(long)]
    pub downscale: Option<u32>,
    /// Read semantic inputs from this folder (layout of `semantic/`) instead of SEQ/semantic/.
    #[arg(long, value_name = "DIR")]
    pub semantic_dir: Option<PathBuf>,
    /// Skip semantic distillation even when the sequence has semantic inputs.
    #[arg(long)]
    pub no_semantics: bool,
}

fn parse_mode(s: &str) -> Result<Mode, String> {
    match s {
        "rgbd" => Ok(Mode::Rgbd),
        "rgb_prior" | "rgb-prior" => Ok(Mode::RgbPrior),
        "rgb" => Ok(Mode::Rgb),
        _ => Err(format!("unknown mode {s:?} (rgbd, rgb_prior, rgb)")),
    }
}

/// The configuration a run uses: the file's (or the defaults), then the flags.
pub fn config_for(args: &RunArgs) -> anyhow::Result<SlamConfig> {
    let mut cfg = match &args.config {
        Some(p) => SlamConfig::read(p)?,
        None => SlamConfig::default(),
    };
    if let Some(m) = args.mode {
        cfg.mode = m;
    }
    if args.sequential {
        cfg.parallel = false;
    }
    if let Some(r) = args.refine {
        cfg.color_refinement_iterations = r;
    }
    if let Some(d) = args.downscale {
        cfg.downscale = d;
    }
    if args.no_semantics {
        cfg.semantic.enabled = false;
    }
    cfg.validate()?;
    Ok(cfg)
}

fn synthetic_input(out: &Path) -> anyhow::Result<PathBuf> {
    let dir = out.join("synthetic-input");
    if !dir.join("rgb.txt").exists() {
        write_scene(&dir, &SynthConfig::default(), None)
            .with_context(|| format!("writing the synthetic scene to {}", dir.display()))?;
    }
    Ok(dir)
}

pub fn run(args: &RunArgs, adapter: Option<&str>) -> anyhow::Result<()> {
    let cfg = config_for(args)?;
    let seq_path = match &args.seq {
        Some(p) => p.clone(),
        None => synthetic_input(&args.out)?,
    };
    let open = OpenOptions {
        max_frames: args.max_frames,
        stride: args.stride,
        load_semantics: cfg.semantic.enabled,
        semantic_dir: args.semantic_dir.clone(),
        prior_dir: args.prior_dir.clone(),
        ..OpenOptions::default()
    };
    open.validate()?;
    let seq = open_sequence(&seq_path, &open)?;
    let k = *seq.intrinsics();
    let f = cfg.downscale.max(1);
    // Checked again by the run; here so a bad flag fails before the GPU is opened.
    if !k.width.is_multiple_of(f) || !k.height.is_multiple_of(f) {
        anyhow::bail!(
            "--downscale {f} does not divide the {}×{} images of {}",
            k.width,
            k.height,
            seq_path.display()
        );
    }
    let gpu = GpuContext::new(adapter)?;
    if !args.quiet {
        eprintln!(
            "xgs run: {} ({}, {}×{}), mode {:?}, on {}",
            seq_path.display(),
            seq.layout(),
            k.width / cfg.downscale.max(1),
            k.height / cfg.downscale.max(1),
            cfg.mode,
            gpu.info.name
        );
    }
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        match seq.len_hint() {
            Some(n) => ProgressBar::new(n as u64),
            None => ProgressBar::new_spinner(),
        }
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let verbose = args.verbose;
    let mut on_frame = |p: &Progress| {
        if verbose {
            let f = p.frame;
            eprintln!(
                "frame {:5}  {:3} iterations{}{}{}  {} Gaussians",
                f.index,
                f.iterations,
                if f.converged { " (converged)" } else { "" },
                if f.keyframe { "  keyframe" } else { "" },
                if f.lost {
                    format!("  LOST: {}", f.lost_reason)
                } else {
                    String::new()
                },
                f.gaussians
            );
        }
        bar.set_position(p.frame.index as u64 + 1);
        bar.set_message(format!(
            "{:.1} FPS, {} keyframes, {} Gaussians{}",
            p.fps,
            p.frame.keyframes,
            p.frame.gaussians,
            if p.frame.lost { ", LOST" } else { "" }
        ));
    };
    let opts = RunOptions {
        out: args.out.clone(),
        resume: args.resume,
        stop_after: None,
        simulate_prior: args.simulate_prior.then(|| SimPriorConfig {
            scale: args.prior_scale,
            noise: args.prior_noise,
            ..SimPriorConfig::default()
        }),
        semantic_classes: Some(
            args.semantic_dir
                .clone()
                .unwrap_or_else(|| seq_path.join("semantic"))
                .join("classes.json"),
        ),
    };
    if let Some(s) = &opts.simulate_prior {
        s.validate()?;
    }
    let metrics = run_perceiver(&gpu, seq, &cfg, &opts, &mut on_frame)?;
    bar.finish_and_clear();
    let opt = |v: Option<f64>, scale: f64, unit: &str| {
        v.map_or("n/a".to_string(), |x| format!("{:.3}{unit}", x * scale))
    };
    println!(
        "{} frames, {} keyframes, {} Gaussians, {} lost; {:.1} FPS; ATE {}; PSNR {}; SSIM {}",
        metrics.frames,
        metrics.keyframes,
        metrics.gaussians,
        metrics.lost_frames.len(),
        metrics.fps,
        opt(metrics.ate_rmse_m, 100.0, " cm"),
        opt(metrics.psnr, 1.0, " dB"),
        opt(metrics.ssim, 1.0, ""),
    );
    println!("outputs in {}", args.out.display());
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct ConfigArgs {
    /// Write the TOML here instead of printing it.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

pub fn config(args: &ConfigArgs) -> anyhow::Result<()> {
    let text = SlamConfig::default().to_toml_string();
    match &args.out {
        Some(p) => xgs_core::error::write_atomic(p, text.as_bytes())?,
        None => print!("{text}"),
    }
    Ok(())
}
