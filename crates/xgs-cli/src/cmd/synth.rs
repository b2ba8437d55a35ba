//! `xgs synth`: render a procedural room with ground truth into a TUM-layout folder.

use std::path::PathBuf;

use anyhow::Context;
use xgs_core::synth::{ClassEmbeddings, SynthConfig, write_scene};

#[derive(clap::Args, Debug)]
pub struct SynthArgs {
    /// Output folder (created if needed).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Number of frames along the camera arc.
    #[arg(long, default_value_t = 24)]
    pub frames: usize,
    /// Image width in pixels.
    #[arg(long, default_value_t = 96)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 72)]
    pub height: u32,
    /// Seeds the layout, textures and random class embeddings.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// JSON table {"class": [floats], …} of per-class features (default: seeded random unit
    /// vectors of dimension 16).
    #[arg(long, value_name = "FILE")]
    pub embeddings: Option<PathBuf>,
}

pub fn run(args: &SynthArgs) -> anyhow::Result<()> {
    let cfg = SynthConfig {
        frames: args.frames,
        seed: args.seed,
        ..SynthConfig::with_size(args.width, args.height)
    };
    let emb = args
        .embeddings
        .as_deref()
        .map(ClassEmbeddings::read)
        .transpose()?;
    let info = write_scene(&args.out, &cfg, emb.as_ref())
        .with_context(|| format!("writing the synthetic scene to {}", args.out.display()))?;
    println!(
        "wrote {} frames ({}×{}) to {}",
        info.frames,
        info.intrinsics.width,
        info.intrinsics.height,
        info.dir.display()
    );
    println!(
        "{} instances of {} classes ({}), features of dimension {}",
        info.instance_classes.len(),
        info.classes.len(),
        info.classes.join(", "),
        info.feature_dim
    );
    Ok(())
}
