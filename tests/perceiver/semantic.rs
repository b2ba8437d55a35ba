//! Semantic distillation inside a whole run on tiny synthetic scenes (`xgs synth`'s regions +
//! class embeddings): the per-pixel argmax class of decoded rendered features on frames that
//! are not keyframes reaches mIoU ≥ 0.7, with the default random embeddings and with a
//! 384-dimensional user table; the map carries logits + codebook; the metrics carry the
//! semantic timings; a run with `semantic.enabled = false` has none of it.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::*;
use rand::{Rng, SeedableRng};
use xgs_core::map::read_map;
use xgs_core::perceiver::run::RunOptions;
use xgs_core::slam::Mode;
use xgs_core::synth::embed::ClassEmbeddings;
use xgs_core::synth::write_scene;

fn semantic_run(dir: &Path, enabled: bool) -> xgs_core::slam::metrics::Metrics {
    let gpu = gpu();
    let out = dir.join("out");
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

#[test]
fn semantic_miou_with_random_embeddings() {
    let dir = tempfile::tempdir().unwrap();
    write_scene(dir.path(), &small_scene(), None).unwrap();
    let m = semantic_run(dir.path(), true);
    let miou = m.semantic_miou.expect("mIoU measured");
    assert!(miou >= 0.7, "mIoU {miou}");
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
