//! Runs the built `xgs` binary: `eval traj` on the shared TUM trajectories, `synth` into a
//! temporary folder (then evaluates its ground truth against itself), and bad inputs.

use std::path::PathBuf;
use std::process::{Command, Output};

fn xgs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xgs"))
        .args(args)
        .output()
        .expect("xgs runs")
}

fn data(rel: &str) -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel);
    p.to_string_lossy().into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn eval_traj_prints_evo_numbers() {
    let gt = data("tum_fr1_xyz/groundtruth.txt");
    let est = data("trajectories/freiburg1_xyz-rgbdslam.txt");
    let o = xgs(&["eval", "traj", &gt, &est, "--align", "se3"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    // evo_ape tum groundtruth.txt freiburg1_xyz-rgbdslam.txt -a: rmse 0.013470 (evo 1.38.1).
    assert!(out.contains("      rmse\t0.013470\n"), "{out}");
    assert!(out.contains("785 associated poses"), "{out}");
    assert!(
        out.contains("RPE w.r.t. rotation angle in degrees"),
        "{out}"
    );

    let o = xgs(&["eval", "traj", &gt, &est, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("valid JSON");
    let rmse = v["ate"]["rmse"].as_f64().unwrap();
    assert!((rmse - 0.013470).abs() < 5e-7, "{rmse}");
    assert_eq!(v["matched"], 785);
    assert_eq!(v["alignment"], "se3");

    // Monocular pair with scale: evo_ape ... fr2_desk_ORB.txt -a --correct_scale → 0.006123.
    let o = xgs(&[
        "eval",
        "traj",
        &data("trajectories/fr2_desk_groundtruth.txt"),
        &data("trajectories/fr2_desk_ORB.txt"),
        "--align",
        "sim3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("      rmse\t0.006123\n"),
        "{}",
        stdout(&o)
    );
}

#[test]
fn synth_writes_a_scene_that_evaluates_to_zero() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("scene");
    let out_s = out.to_string_lossy().into_owned();
    let o = xgs(&[
        "synth", "--out", &out_s, "--frames", "5", "--width", "40", "--height", "30", "--seed", "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("wrote 5 frames (40×30)"),
        "{}",
        stdout(&o)
    );
    for f in [
        "rgb.txt",
        "depth.txt",
        "groundtruth.txt",
        "camera.toml",
        "semantic/classes.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    assert_eq!(std::fs::read_dir(out.join("rgb")).unwrap().count(), 5);
    let gt = out.join("groundtruth.txt").to_string_lossy().into_owned();
    let o = xgs(&["eval", "traj", &gt, &gt, "--json", "--align", "none"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["matched"], 5);
    assert!(v["ate"]["max"].as_f64().unwrap() < 1e-12);
}

#[test]
fn bad_inputs_fail_cleanly_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir
        .path()
        .join("no_such_traj.txt")
        .to_string_lossy()
        .into_owned();
    let gt = data("tum_fr1_xyz/groundtruth.txt");
    let o = xgs(&["eval", "traj", &gt, &missing]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.starts_with("error: ") && err.contains("no_such_traj.txt"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");

    let garbage = dir.path().join("garbage.txt");
    std::fs::write(&garbage, "1.0 not a pose\n").unwrap();
    let o = xgs(&["eval", "traj", &gt, &garbage.to_string_lossy()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("garbage.txt"), "{}", stderr(&o));

    // A usage error: clap's own message and a failure exit (its code is clap's business).
    let o = xgs(&["eval", "traj", &gt, &gt, "--align", "affine"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("affine"), "{}", stderr(&o));

    let emb = dir.path().join("emb.json");
    std::fs::write(&emb, r#"{"floor": [1.0, 2.0]}"#).unwrap();
    let out = dir.path().join("s").to_string_lossy().into_owned();
    let o = xgs(&[
        "synth",
        "--out",
        &out,
        "--frames",
        "2",
        "--embeddings",
        &emb.to_string_lossy(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("emb.json") && err.contains("wall"), "{err}");

    // A value out of range is a usage error (exit 2), in clap's words.
    let o = xgs(&["synth", "--out", &out, "--frames", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).starts_with("error: "), "{}", stderr(&o));
}
