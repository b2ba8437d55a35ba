//! Semantic distillation inside a whole run on tiny synthetic scenes (`xgs synth`'s regions +
//! class embeddings): the per-pixel argmax class of decoded rendered features on frames that
//! are not keyframes reaches mIoU ≥ 0.7, with the default random embeddings and with a
//! 384-dimensional user table; the map carries logits + codebook; the metrics carry the
//! semantic timings; a run with `semantic.enabled = false` has none of it. A run stopped
//! halfway and resumed keeps its semantics (the checkpoint carries logits, codebook, EMA state)
//! and reaches the uninterrupted run's mIoU.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::*;
use rand::{Rng, SeedableRng};
use xgs_core::map::read_map;
use xgs_core::perceiver::config::Mode;
use xgs_core::perceiver::online::run::RunOptions;
use xgs_core::synth::embed::ClassEmbeddings;
use xgs_core::synth::write_scene;

fn semantic_run(dir: &Path, enabled: bool) -> xgs_core::perceiver::files::metrics::Metrics {
    semantic_run_in(dir, "out", enabled, None)
}

/// A run into `dir/out_name`; with `stop_after`, stopped there (checkpoint) and resumed.
fn semantic_run_in(
    dir: &Path,
    out_name: &str,
    enabled: bool,
    stop_after: Option<usize>,
) -> xgs_core::perceiver::files::metrics::Metrics {
    let gpu = gpu();
    let out = dir.join(out_name);
    let mut cfg = fast_config(Mode::Rgbd);
    cfg.semantic.enabled = enabled;
    let open = xgs_core::io::OpenOptions {
        load_semantics: true,
        ..open_opts(24)
    };
    let opts = RunOptions {
        semantic_classes: Some(dir.join("semantic/classes.json")),
        ..run_opts(&out)
    };
    if let Some(n) = stop_after {
        let stop = RunOptions {
            stop_after: Some(n),
            ..opts.clone()
        };
        run_seq(&gpu, dir, &open, &cfg, &stop).unwrap();
        let ck = xgs_core::perceiver::files::checkpoint::read_checkpoint(&out).unwrap();
        let sem = ck
            .semantic
            .as_ref()
            .expect("the checkpoint has a semantic section");
        let map_sem = ck
            .map
            .semantic
            .as_ref()
            .expect("the checkpoint's map has a codebook");
        assert_eq!(ck.map.gaussians.channels, 64);
        assert_eq!(ck.map.gaussians.features.len(), ck.map.gaussians.len() * 64);
        // The EMA counts are the run's, not a restart's N = 1 per codeword.
        assert!(
            sem.counts.iter().any(|&n| (n - 1.0).abs() > 0.1),
            "{:?}",
            sem.counts
        );
        assert_eq!(sem.sums.len(), 64 * map_sem.dim);
        assert!(
            map_sem
                .supervision
                .as_ref()
                .unwrap()
                .iter()
                .any(|&s| s > 0.0)
        );
    }
    let opts = RunOptions {
        resume: stop_after.is_some(),
        ..opts
    };
    let m = run_seq(&gpu, dir, &open, &cfg, &opts).unwrap();
    eprintln!("mIoU {:?}", m.semantic_miou);
    let map = read_map(&out.join("map")).unwrap();
    if enabled {
        let s = map.semantic.expect("map has a codebook");
        assert_eq!(map.gaussians.channels, 64);
        assert_eq!(s.codebook.len(), 64 * s.dim);
        for k in [
            "semantic_vq_update",
            "semantic_target_build",
            "semantic_optimiser_wait",
            "semantic_phase",
        ] {
            assert!(m.timings_ms.contains_key(k), "no {k} in the metrics");
        }
        assert!(std::fs::read_dir(out.join("renders")).unwrap().any(|e| {
            e.unwrap()
                .file_name()
                .to_string_lossy()
                .ends_with("_semantic.png")
        }));
    } else {
        assert!(map.semantic.is_none() && map.gaussians.channels == 0);
        assert!(m.semantic_miou.is_none());
        assert!(!m.timings_ms.keys().any(|k| k.starts_with("semantic")));
    }
    m
}

/// Grounding and entropy tokens on the map a run distilled (not an oracle map).
fn distilled_map_thinker(scene_dir: &Path, out: &Path, map: &xgs_core::map::MapData) {
    use xgs_core::thinker::Threshold;
    use xgs_core::thinker::grounding::{Protocol, Scene, evaluate, read_keyframes};
    let gpu = gpu();
    let scene = Scene::read(scene_dir).unwrap();
    let kfs = read_keyframes(&out.join("keyframes.txt")).unwrap();
    let frames: Vec<usize> = (0..24).filter(|f| !kfs.contains(f)).step_by(4).collect();
    let sem = map.semantic.as_ref().unwrap();
    // The run carried the scene's negatives (semantic/negatives.npy) and encoder into the map.
    let negatives = sem
        .negatives
        .clone()
        .expect("the map has the negatives' embeddings");
    assert!(
        sem.encoder.starts_with("synthetic-random"),
        "{}",
        sem.encoder
    );
    let mut mious = Vec::new();
    for (p, t) in [
        (Protocol::Canonical, Threshold::Fixed(0.5)),
        (Protocol::Canonical, Threshold::Calibrated),
        (Protocol::Classes, Threshold::Calibrated),
    ] {
        let r = evaluate(&gpu, map, &scene, &frames, &negatives, t, p).unwrap();
        eprintln!(
            "grounding on the distilled map, protocol {}, δ {t}: mIoU {:.3}, precision {:.3}, recall {:.3}",
            p.name(),
            r.miou,
            r.mean_precision,
            r.mean_recall
        );
        assert!(r.classes.len() >= 5, "{r:?}");
        let rule = if t == Threshold::Calibrated {
            "calibrated"
        } else {
            "fixed"
        };
        metric(&format!("grounding_{}_{rule}_miou", p.name()), r.miou);
        mious.push(r.miou);
    }
    // 48×36 bounds pixel IoU (an oracle map reaches ≈ 0.65); the distilled map comes close,
    // and with the canonical negatives only (random vectors here) the calibrated threshold
    // recovers what δ = 0.5 loses to everything the negatives say nothing about.
    assert!(mious[2] >= 0.5, "grounding mIoU {mious:?}");
    assert!(
        mious[1] >= 0.45 && mious[1] >= mious[0] + 0.15,
        "grounding mIoU {mious:?}"
    );
    let sup = sem
        .supervision
        .as_ref()
        .expect("the map has supervision counts");
    let mut t = xgs_core::thinker::Thinker::new(&gpu, map).unwrap();
    let tok = t.entropy_tokens(64).unwrap();
    assert!(
        tok.indices.iter().all(|&i| sup[i as usize] >= 1.0),
        "untrained Gaussians among the entropy tokens"
    );
}

#[test]
fn semantic_miou_with_random_embeddings() {
    let dir = tempfile::tempdir().unwrap();
    write_scene(dir.path(), &small_scene(), None).unwrap();
    let m = semantic_run(dir.path(), true);
    let miou = m.semantic_miou.expect("mIoU measured");
    assert!(miou >= 0.7, "mIoU {miou}");
    // The Thinker on the distilled map: grounding on held-out frames under both protocols,
    // and entropy tokens that are all supervised Gaussians.
    let out = dir.path().join("out");
    distilled_map_thinker(dir.path(), &out, &read_map(&out.join("map")).unwrap());
    // Stopped after 12 of 24 frames and resumed: no lower than without the stop, by more than
    // two runs' spread (one-sided: a resume may end better; one that lost the codebook or the
    // logits ends far lower).
    let resumed = semantic_run_in(dir.path(), "resumed", true, Some(12));
    let r = resumed.semantic_miou.expect("mIoU measured after resume");
    assert!(
        r >= miou - RESUME_MIOU_MARGIN,
        "mIoU {r} after resume, {miou} without (margin {RESUME_MIOU_MARGIN})"
    );
    // Without semantics: the run is as before (no logits, no codebook, no semantic metrics).
    let m = semantic_run(dir.path(), false);
    assert!(m.psnr.is_some());
}

#[test]
fn semantic_miou_with_384_dimensional_embeddings() {
    let dir = tempfile::tempdir().unwrap();
    // Learn the scene's class names, then write a 384-d table for them as JSON.
    let probe = dir.path().join("probe");
    write_scene(&probe, &small_scene(), None).unwrap();
    let classes: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(probe.join("semantic/classes.json")).unwrap(),
    )
    .unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(384);
    let table: BTreeMap<String, Vec<f32>> = classes["classes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let v: Vec<f32> = (0..384).map(|_| rng.random_range(-1.0..1.0)).collect();
            (c.as_str().unwrap().to_string(), v)
        })
        .collect();
    let json = dir.path().join("embeddings.json");
    std::fs::write(&json, serde_json::to_string(&table).unwrap()).unwrap();
    let emb = ClassEmbeddings::read(&json).unwrap();
    assert_eq!(emb.dim, 384);
    let scene = dir.path().join("scene");
    write_scene(&scene, &small_scene(), Some(&emb)).unwrap();
    let m = semantic_run(&scene, true);
    let miou = m.semantic_miou.expect("mIoU measured");
    assert!(miou >= 0.7, "mIoU {miou}");
}

// How much lower a resumed run's mIoU may end: resumed − uninterrupted measured −0.000 ± 0.003
// over 20 runs on lavapipe (scripts/ci-repeat.sh, docs/development.md "Run-to-run spread"); 0.02
// is over 6× that spread.
const RESUME_MIOU_MARGIN: f64 = 0.02;
