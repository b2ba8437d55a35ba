//! `xgs eval grounding`: per-class pixel IoU and 3D precision/recall of text grounding on a
//! synthetic scene (`xgs synth`), over the frames that are not keyframes (by default the
//! run's `keyframes.txt` beside the map), under a negatives protocol (`--protocol`).

use std::path::PathBuf;

use anyhow::Context;
use xgs_core::map::read_map;
use xgs_core::thinker::grounding::{GroundingReport, Protocol, Scene, evaluate, read_keyframes};
use xgs_core::thinker::prompt::read_embeddings;
use xgs_core::thinker::{CANONICAL_NEGATIVES, Threshold};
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
    /// "texture" rows of --embeddings, else the map's negatives.npy, else the scene's
    /// semantic/negatives.npy.
    #[arg(long)]
    pub negatives: Option<PathBuf>,
    /// The class-embedding table the scene was made with (`xgs synth --embeddings`), for the
    /// default negatives.
    #[arg(long)]
    pub embeddings: Option<PathBuf>,
    /// Frames used as keyframes (one index per line): they are left out. Default: the run's
    /// keyframes.txt beside the map folder (MAP/../keyframes.txt).
    #[arg(long, conflicts_with = "all_frames")]
    pub keyframes: Option<PathBuf>,
    /// Score every frame, training views included (maps not made by a run).
    #[arg(long)]
    pub all_frames: bool,
    /// Negatives of each class prompt: `canonical` (the four canonical phrases, LangSplat),
    /// `classes` (those and the scene's other class names, the benchmark's vocabulary) or
    /// `both` (one line each).
    #[arg(long, value_enum, default_value_t = ProtocolArg::Classes)]
    pub protocol: ProtocolArg,
    /// Evaluate every k-th remaining frame.
    #[arg(long, default_value_t = 1, value_parser = super::values::at_least_1::<usize>)]
    pub every: usize,
    /// Relevance threshold δ of pixels and Gaussians: `calibrated` (each prompt's own, from
    /// the map's codebook: midway between the best-matching codeword and the nearest other
    /// concept, at least 0.5) or a number in [0, 1) for every prompt.
    #[arg(long, default_value = "calibrated")]
    pub threshold: Threshold,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProtocolArg {
    Canonical,
    Classes,
    Both,
}

pub fn run(a: &GroundingArgs, adapter: Option<&str>) -> anyhow::Result<()> {
    let map = read_map(&a.map)?;
    let scene = Scene::read(&a.scene)?;
    let map_negatives = a.map.join(xgs_core::map::NEGATIVES_NAME);
    let scene_negatives = a.scene.join("semantic/negatives.npy");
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
        (None, None) if map_negatives.is_file() => read_embeddings(&map_negatives)?.2,
        (None, None) if scene_negatives.is_file() => read_embeddings(&scene_negatives)?.2,
        (None, None) => anyhow::bail!(
            "no negatives: neither {} nor {} exists; pass --negatives FILE.npy or --embeddings TABLE.json with \"object\", \"things\", \"stuff\", \"texture\" rows",
            map_negatives.display(),
            scene_negatives.display()
        ),
    };
    let keyframes = if a.all_frames {
        Vec::new()
    } else {
        let p = match &a.keyframes {
            Some(p) => p.clone(),
            None => {
                let beside = a
                    .map
                    .parent()
                    .map(|d| d.join("keyframes.txt"))
                    .unwrap_or_else(|| PathBuf::from("keyframes.txt"));
                anyhow::ensure!(
                    beside.is_file(),
                    "no keyframes list: {} does not exist; pass --keyframes FILE (the run's keyframes.txt) or --all-frames to score every frame, training views included",
                    beside.display()
                );
                beside
            }
        };
        read_keyframes(&p)?
    };
    let frames: Vec<usize> = (0..scene.stems.len())
        .filter(|f| !keyframes.contains(f))
        .step_by(a.every)
        .collect();
    let gpu = GpuContext::new(adapter)?;
    let protocols = match a.protocol {
        ProtocolArg::Canonical => vec![Protocol::Canonical],
        ProtocolArg::Classes => vec![Protocol::Classes],
        ProtocolArg::Both => vec![Protocol::Canonical, Protocol::Classes],
    };
    let reports: Vec<GroundingReport> = protocols
        .iter()
        .map(|&p| evaluate(&gpu, &map, &scene, &frames, &negatives, a.threshold, p))
        .collect::<xgs_core::Result<_>>()?;
    if a.json {
        let j = match &reports[..] {
            [one] => serde_json::to_string_pretty(one)?,
            many => serde_json::to_string_pretty(many)?,
        };
        println!("{j}");
        return Ok(());
    }
    for report in &reports {
        print_report(report);
    }
    Ok(())
}

fn print_report(report: &GroundingReport) {
    let what = match report.protocol {
        Protocol::Canonical => {
            "the canonical negatives \"object\", \"things\", \"stuff\", \"texture\"".to_string()
        }
        Protocol::Classes => format!(
            "{} negatives: the canonical four and the scene's other classes",
            report.negatives
        ),
    };
    println!(
        "grounding on {} frames (δ = {}), {} classes; protocol {}: {what}",
        report.frames.len(),
        report.threshold,
        report.classes.len(),
        report.protocol.name()
    );
    println!(
        "{:<16} {:>7} {:>7} {:>9} {:>7} {:>10} {:>9}",
        "class", "δ", "IoU", "precision", "recall", "gt pixels", "gt gauss"
    );
    for c in &report.classes {
        println!(
            "{:<16} {:>7.4} {:>7.3} {:>9.3} {:>7.3} {:>10} {:>9}",
            c.class, c.threshold, c.iou, c.precision, c.recall, c.gt_pixels, c.gt_gaussians
        );
    }
    println!(
        "mIoU {:.3}   mean precision {:.3}   mean recall {:.3}   (protocol {})",
        report.miou,
        report.mean_precision,
        report.mean_recall,
        report.protocol.name()
    );
}
