//! `xgs eval grounding`: per-class pixel IoU and 3D precision/recall of text grounding on a
//! synthetic scene (`xgs synth`), over the frames that are not keyframes.

use std::path::PathBuf;

use anyhow::Context;
use xgs_core::map::read_map;
use xgs_core::thinker::CANONICAL_NEGATIVES;
use xgs_core::thinker::grounding::{Scene, evaluate, read_keyframes};
use xgs_core::thinker::prompt::read_embeddings;
use xgs_raster::GpuContext;

#[derive(clap::Args, Debug)]
pub struct GroundingArgs {
    #[command(flatten)]
    pub gpu: crate::cmd::GpuArgs,
    /// Map folder with semantics (e.g. `xgs run`'s out/map).
    pub map: PathBuf,
    /// The synthetic scene folder the map was made from (`xgs synth`).
    pub scene: PathBuf,
    /// Negatives' embeddings (.npy, K×D). Default: the "object", "things", "stuff",
    /// "texture" rows of --embeddings.
    #[arg(long)]
    pub negatives: Option<PathBuf>,
    /// The class-embedding table the scene was made with (`xgs synth --embeddings`), for the
    /// default negatives.
    #[arg(long)]
    pub embeddings: Option<PathBuf>,
    /// Frames used as keyframes (one index per line): they are left out. Default: none.
    #[arg(long)]
    pub keyframes: Option<PathBuf>,
    /// Evaluate every k-th remaining frame.
    #[arg(long, default_value_t = 1)]
    pub every: usize,
    /// Relevance threshold δ (pixels and Gaussians).
    #[arg(long, default_value_t = 0.5)]
    pub threshold: f32,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: &GroundingArgs, adapter: Option<&str>) -> anyhow::Result<()> {
    anyhow::ensure!(a.every >= 1, "--every must be ≥ 1");
    anyhow::ensure!(
        a.threshold.is_finite() && (0.0..1.0).contains(&a.threshold),
        "--threshold {} must be in [0, 1)",
        a.threshold
    );
    let map = read_map(&a.map)?;
    let scene = Scene::read(&a.scene)?;
    let negatives = match (&a.negatives, &a.embeddings) {
        (Some(p), _) => read_embeddings(p)?.2,
        (None, Some(t)) => {
            let table = xgs_core::synth::ClassEmbeddings::read(t)?;
            let mut v = Vec::new();
            for n in CANONICAL_NEGATIVES {
                v.extend_from_slice(table.get(n).with_context(|| {
                    format!(
                        "{}: no \"{n}\" entry for the default negatives (or pass --negatives)",
                        t.display()
                    )
                })?);
            }
            v
        }
        (None, None) => anyhow::bail!(
            "no negatives: pass --negatives FILE.npy or --embeddings TABLE.json with \"object\", \"things\", \"stuff\", \"texture\" rows"
        ),
    };
    let keyframes = match &a.keyframes {
        Some(p) => read_keyframes(p)?,
        None => Vec::new(),
    };
    let frames: Vec<usize> = (0..scene.stems.len())
        .filter(|f| !keyframes.contains(f))
        .step_by(a.every)
        .collect();
    let gpu = GpuContext::new(adapter)?;
    let report = evaluate(&gpu, &map, &scene, &frames, &negatives, a.threshold)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!(
        "grounding on {} frames (δ = {}), {} classes",
        report.frames.len(),
        report.threshold,
        report.classes.len()
    );
    println!(
        "{:<16} {:>7} {:>9} {:>7} {:>10} {:>9}",
        "class", "IoU", "precision", "recall", "gt pixels", "gt gauss"
    );
    for c in &report.classes {
        println!(
            "{:<16} {:>7.3} {:>9.3} {:>7.3} {:>10} {:>9}",
            c.class, c.iou, c.precision, c.recall, c.gt_pixels, c.gt_gaussians
        );
    }
    println!(
        "mIoU {:.3}   mean precision {:.3}   mean recall {:.3}",
        report.miou, report.mean_precision, report.mean_recall
    );
    Ok(())
}
