//! `xgs synth`: render a procedural room with ground truth into a sequence folder in any of the
//! layouts the readers understand, and `xgs synth prior`: write SIMULATED priors for a sequence.

use std::path::PathBuf;

use anyhow::Context;
use xgs_core::io::{Layout, OpenOptions};
use xgs_core::synth::prior_sim::{SimPriorConfig, write_simulated_prior_with};
use xgs_core::synth::{ClassEmbeddings, Motion, SynthConfig, write_scene_as_with};

const AFTER_HELP: &str = "\
Layouts (--layout):
  tum      rgb.txt, depth.txt, groundtruth.txt, camera.toml, rgb/ depth/ PNGs (5000 units/m), instance/
  replica  NICE-SLAM: results/frame%06d.png + depth%06d.png (6553.5 units/m), traj.txt, cam_params.json
  scannet  SensReader export: color/N.png, depth/N.png (mm), pose/N.txt, intrinsic/
  generic  rgb/<stamp>.png, depth/<stamp>.png (5000 units/m), groundtruth.txt, camera.toml
  mcap     synth.mcap: rgb8 + 32FC1 depth Images, CameraInfo, PoseStamped ground truth
All get semantic/ (region maps = instance ids, per-frame feature tables), keyed by RGB stem
(mcap: the color stamp with 6 decimals).

Simulated priors (for testing the prior pathway without a foundation model):
  xgs synth prior SEQ --out PRIOR_DIR [--scale 1.05] [--noise 0.02] [--pose-noise-m 0]
                      [--pose-noise-rad 0] [--seed 0] [--max-frames N] [--stride K]
writes PRIOR_DIR/depth/<rgb stem>.exr (sensor depth × scale × (1 + noise·N(0,1))),
PRIOR_DIR/poses.txt (ground truth, translation × scale, plus noise) and PRIOR_DIR/SIMULATED.txt.
Readers take it with OpenOptions::prior_dir (default: <sequence>/prior).";

#[derive(clap::Args, Debug)]
#[command(
    after_help = AFTER_HELP,
    subcommand_negates_reqs = true,
    args_conflicts_with_subcommands = true
)]
pub struct SynthArgs {
    #[command(subcommand)]
    pub action: Option<SynthAction>,
    /// Output folder (created if needed).
    #[arg(long, value_name = "DIR", required = true)]
    pub out: Option<PathBuf>,
    /// Dataset layout to write.
    #[arg(long, value_enum, default_value_t = LayoutArg::Tum)]
    pub layout: LayoutArg,
    /// Number of frames along the camera arc.
    #[arg(long, default_value_t = 24, value_parser = super::values::at_least_1::<usize>)]
    pub frames: usize,
    /// Image width in pixels.
    #[arg(long, default_value_t = 96, value_parser = super::values::at_least_1::<u32>)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 72, value_parser = super::values::at_least_1::<u32>)]
    pub height: u32,
    /// Seeds the layout, textures and random class embeddings.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Camera motion: a gentle arc, or yaw/roll sweeps at handheld rates (rotation-heavy).
    #[arg(long, value_enum, default_value_t = MotionArg::Arc)]
    pub motion: MotionArg,
    /// JSON table {"class": [floats], …} of per-class features (default: seeded random unit
    /// vectors of dimension 16).
    #[arg(long, value_name = "FILE")]
    pub embeddings: Option<PathBuf>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum MotionArg {
    Arc,
    Sweep,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutArg {
    Tum,
    Replica,
    Scannet,
    Generic,
    Mcap,
}

impl From<LayoutArg> for Layout {
    fn from(l: LayoutArg) -> Layout {
        match l {
            LayoutArg::Tum => Layout::Tum,
            LayoutArg::Replica => Layout::Replica,
            LayoutArg::Scannet => Layout::ScanNet,
            LayoutArg::Generic => Layout::Generic,
            LayoutArg::Mcap => Layout::Mcap,
        }
    }
}

#[derive(clap::Subcommand, Debug)]
pub enum SynthAction {
    /// Write SIMULATED depth and pose priors for an existing sequence (any layout).
    Prior(PriorArgs),
}

#[derive(clap::Args, Debug)]
pub struct PriorArgs {
    /// The sequence (folder) to simulate priors for; it is only read.
    #[arg(value_name = "SEQ")]
    pub seq: PathBuf,
    /// The prior folder to write (created if needed).
    #[arg(long, value_name = "PRIOR_DIR")]
    pub out: PathBuf,
    /// Global scale error of depth and translation.
    #[arg(long, default_value_t = 1.05, value_parser = super::values::positive)]
    pub scale: f64,
    /// Relative per-pixel depth noise (standard deviation).
    #[arg(long, default_value_t = 0.02, value_parser = super::values::non_negative)]
    pub noise: f64,
    /// Per-axis translation noise, metres.
    #[arg(long, default_value_t = 0.0, value_parser = super::values::non_negative)]
    pub pose_noise_m: f64,
    /// Per-axis rotation noise, radians.
    #[arg(long, default_value_t = 0.0, value_parser = super::values::non_negative)]
    pub pose_noise_rad: f64,
    /// Seeds the noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Only the first N frames (after --stride).
    #[arg(long, value_name = "N", value_parser = super::values::at_least_1::<usize>)]
    pub max_frames: Option<usize>,
    /// Every K-th frame.
    #[arg(long, value_name = "K", default_value_t = 1, value_parser = super::values::at_least_1::<usize>)]
    pub stride: usize,
}

pub fn run(args: &SynthArgs) -> anyhow::Result<()> {
    if let Some(SynthAction::Prior(p)) = &args.action {
        return run_prior(p);
    }
    let out = args
        .out
        .as_deref()
        .context("--out DIR is required to write a scene")?;
    let cfg = SynthConfig {
        frames: args.frames,
        seed: args.seed,
        motion: match args.motion {
            MotionArg::Arc => Motion::Arc,
            MotionArg::Sweep => Motion::Sweep,
        },
        ..SynthConfig::with_size(args.width, args.height)
    };
    let emb = args
        .embeddings
        .as_deref()
        .map(ClassEmbeddings::read)
        .transpose()?;
    let layout = Layout::from(args.layout);
    let info = write_scene_as_with(out, &cfg, layout, emb.as_ref())
        .with_context(|| format!("writing the synthetic scene to {}", out.display()))?;
    crate::outln!(
        "wrote {} frames ({}×{}) to {} ({layout})",
        info.frames,
        info.intrinsics.width,
        info.intrinsics.height,
        info.dir.display()
    )?;
    crate::outln!(
        "{} instances of {} classes ({}), features of dimension {}",
        info.instance_classes.len(),
        info.classes.len(),
        info.classes.join(", "),
        info.feature_dim
    )?;
    Ok(())
}

fn run_prior(p: &PriorArgs) -> anyhow::Result<()> {
    let cfg = SimPriorConfig {
        scale: p.scale,
        noise: p.noise,
        pose_noise_m: p.pose_noise_m,
        pose_noise_rad: p.pose_noise_rad,
        seed: p.seed,
    };
    let opts = OpenOptions {
        max_frames: p.max_frames,
        stride: p.stride,
        ..OpenOptions::default()
    };
    let s = write_simulated_prior_with(&p.seq, &p.out, &cfg, &opts).with_context(|| {
        format!(
            "simulating priors for {} into {}",
            p.seq.display(),
            p.out.display()
        )
    })?;
    crate::outln!(
        "wrote SIMULATED priors for {} frames ({} depth maps, {} poses) to {}",
        s.frames,
        s.depth_maps,
        s.poses,
        p.out.display()
    )?;
    Ok(())
}
