//! Runs the built `xgs` binary: `query` and `eval grounding` on a map built from a synthetic
//! scene's ground truth (`thinker::oracle`), `bench thinker` at tiny sizes, and bad inputs.

use std::path::Path;
use std::process::{Command, Output};

use xgs_core::io::npy::write_npy_f32;
use xgs_core::map::write_map;
use xgs_core::synth::{SynthConfig, write_scene};
use xgs_core::thinker::grounding::Scene;
use xgs_core::thinker::oracle::oracle_map;

fn xgs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xgs"))
        .args(args)
        .output()
        .expect("xgs runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn unit(v: Vec<f32>) -> Vec<f32> {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    v.into_iter().map(|x| x / n).collect()
}

/// A 48×36 scene, its oracle map, and negatives near every class (the classes' mean).
fn setup(dir: &Path) -> (Scene, String, String) {
    let cfg = SynthConfig {
        frames: 4,
        feature_dim: 32,
        ..SynthConfig::with_size(48, 36)
    };
    write_scene(&dir.join("scene"), &cfg, None).unwrap();
    let scene = Scene::read(&dir.join("scene")).unwrap();
    let map = oracle_map(&scene, &[0, 3], 1, 8.0).unwrap();
    write_map(&dir.join("map"), &map).unwrap();
    let mut mean = [0.0f32; 32];
    for e in scene.embeddings.values() {
        mean.iter_mut()
            .zip(unit(e.clone()))
            .for_each(|(m, v)| *m += v);
    }
    let neg: Vec<f32> = (0..4)
        .flat_map(|k| {
            unit(
                mean.iter()
                    .enumerate()
                    .map(|(j, m)| m + 0.02 * ((j + k) % 3) as f32)
                    .collect(),
            )
        })
        .collect();
    write_npy_f32(&dir.join("neg.npy"), &neg, 4, 32).unwrap();
    let s = |p: &str| dir.join(p).to_string_lossy().into_owned();
    (scene, s("map"), s("neg.npy"))
}

#[test]
fn query_writes_selection_heatmaps_and_box() {
    let tmp = tempfile::tempdir().unwrap();
    let (scene, map, neg) = setup(tmp.path());
    let (class, emb) = scene
        .embeddings
        .iter()
        .find(|(c, _)| c.as_str() == "floor")
        .unwrap();
    let prompt = tmp.path().join("prompt.npy");
    write_npy_f32(&prompt, emb, 1, 32).unwrap();
    let out = tmp.path().join("q");
    let o = xgs(&[
        "query",
        &map,
        "--embedding",
        prompt.to_str().unwrap(),
        "--negatives",
        &neg,
        "--out",
        out.to_str().unwrap(),
        "--views",
        "2",
        "--width",
        "40",
        "--height",
        "30",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("match.json")).unwrap()).unwrap();
    let count = j["selection"]["count"].as_u64().unwrap();
    // The calibrated δ(p) by default: at least the floor, recorded beside the rule.
    assert_eq!(j["threshold"], "calibrated");
    assert!(j["selection"]["threshold"].as_f64().unwrap() >= 0.5, "{j}");
    eprintln!("metric: query_writes_selection_heatmaps_and_box/{class}/count = {count}");
    assert!(count > 100, "{class}: {j}");
    // The floor is flat: its box is thin in z.
    let (lo, hi) = (&j["selection"]["box_min"], &j["selection"]["box_max"]);
    assert!(
        hi[2].as_f64().unwrap() - lo[2].as_f64().unwrap() < 0.1,
        "{j}"
    );
    let sel = xgs_core::map::read_ply(&out.join("selected.ply")).unwrap();
    assert_eq!(sel.gaussians.len() as u64, count);
    for k in 0..2 {
        let img = image::open(out.join(format!("heatmap_{k:02}.png"))).unwrap();
        assert_eq!((img.width(), img.height()), (40, 30));
    }
    assert_eq!(j["views"].as_array().unwrap().len(), 2);
}

#[test]
fn query_bad_inputs_fail_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, map, neg) = setup(tmp.path());
    let p = |n: &str| tmp.path().join(n).to_string_lossy().into_owned();
    write_npy_f32(&tmp.path().join("short.npy"), &[0.5; 8], 1, 8).unwrap();
    write_npy_f32(&tmp.path().join("nan.npy"), &[f32::NAN; 32], 1, 32).unwrap();
    std::fs::write(tmp.path().join("junk.npy"), b"not an npy").unwrap();
    let cases: [(&[&str], &str); 7] = [
        (
            &["query", &map, "--embedding", &neg, "--threshold", "1.5"],
            "not in [0, 1)",
        ),
        (
            &["query", &map, "--embedding", &neg, "--threshold", "auto"],
            "neither \"calibrated\" nor a number",
        ),
        (
            &[
                "query",
                &p("nowhere"),
                "--embedding",
                &p("short.npy"),
                "--negatives",
                &neg,
            ],
            "map.json",
        ),
        (
            &[
                "query",
                &map,
                "--embedding",
                &p("short.npy"),
                "--negatives",
                &neg,
            ],
            "8-dimensional",
        ),
        (
            &[
                "query",
                &map,
                "--embedding",
                &p("nan.npy"),
                "--negatives",
                &neg,
            ],
            "non-finite",
        ),
        (
            &[
                "query",
                &map,
                "--embedding",
                &p("junk.npy"),
                "--negatives",
                &neg,
            ],
            "junk.npy",
        ),
        (&["query", &map, "--embedding", &neg], "give one prompt"),
    ];
    for (args, want) in cases {
        let o = xgs(args);
        assert!(!o.status.success(), "{args:?} succeeded");
        let t = text(&o);
        assert!(t.contains(want) && !t.contains("panicked"), "{args:?}: {t}");
    }
    write_npy_f32(&tmp.path().join("good.npy"), &[0.5; 32], 1, 32).unwrap();
    let o = xgs(&["query", &map, "--embedding", &p("good.npy")]);
    assert!(text(&o).contains("no negatives"), "{}", text(&o));
}

#[test]
fn eval_grounding_reports_per_class_iou() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, map, neg) = setup(tmp.path());
    let scene = tmp.path().join("scene").to_string_lossy().into_owned();
    let kf = tmp.path().join("kf.txt");
    std::fs::write(&kf, "# keyframes\n0\n3\n").unwrap();
    let o = xgs(&[
        "eval",
        "grounding",
        &map,
        &scene,
        "--negatives",
        &neg,
        "--keyframes",
        kf.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["frames"], serde_json::json!([1, 2]));
    assert_eq!(j["protocol"], "classes");
    // The lines ci-repeat reads: the spread of the bounded values.
    for key in ["miou", "mean_precision"] {
        eprintln!(
            "metric: eval_grounding_reports_per_class_iou/{key} = {}",
            j[key]
        );
    }
    assert!(j["miou"].as_f64().unwrap() > 0.5, "{j}");
    assert!(j["mean_precision"].as_f64().unwrap() > 0.9, "{j}");
    // The default keyframes are the run's keyframes.txt beside the map: none here.
    let o = xgs(&["eval", "grounding", &map, &scene, "--negatives", &neg]);
    assert!(
        !o.status.success()
            && text(&o).contains("keyframes.txt")
            && text(&o).contains("--all-frames"),
        "{}",
        text(&o)
    );
    std::fs::copy(&kf, tmp.path().join("keyframes.txt")).unwrap();
    // Both protocols, the scene's semantic/negatives.npy (xgs synth writes it) by default.
    let o = xgs(&["eval", "grounding", &map, &scene, "--protocol", "both"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("grounding on 2 frames")
            && t.contains("protocol canonical")
            && t.contains("protocol classes"),
        "{t}"
    );
    std::fs::remove_file(tmp.path().join("scene/semantic/negatives.npy")).unwrap();
    let o = xgs(&["eval", "grounding", &map, &scene]);
    assert!(
        !o.status.success() && text(&o).contains("no negatives"),
        "{}",
        text(&o)
    );
}

#[test]
fn bench_thinker_runs_at_tiny_sizes() {
    let o = xgs(&[
        "bench",
        "thinker",
        "--sizes",
        "2000",
        "--codewords",
        "8",
        "--dim",
        "16",
        "--scene",
        "500",
        "--width",
        "64",
        "--height",
        "48",
        "--reps",
        "2",
        "--warmup",
        "1",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("adapter:") && t.contains("FPS") && t.contains("     2000"),
        "{t}"
    );
}
