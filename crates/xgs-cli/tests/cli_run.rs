//! `xgs run` on bad input exits non-zero with a message naming the problem and writes no
//! outputs; `xgs config` prints TOML that parses back to the default configuration.

use std::path::Path;
use std::process::{Command, Output};

use xgs_core::io::Layout;
use xgs_core::perceiver::config::SlamConfig;
use xgs_core::synth::SynthConfig;
use xgs_core::synth::export::write_scene_as;

fn xgs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xgs"))
        .args(args)
        .output()
        .expect("xgs runs")
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

/// Runs `xgs run` expecting failure; returns stderr, after checking no output file appeared.
fn run_fails(seq: Option<&Path>, out: &Path, extra: &[&str]) -> String {
    let out_s = s(out);
    let seq_s = seq.map(s);
    let mut args = vec!["run"];
    if let Some(p) = &seq_s {
        args.push(p);
    }
    args.extend(["--out", &out_s, "--quiet"]);
    args.extend(extra);
    let o = xgs(&args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "xgs {args:?} succeeded: {err}");
    for name in [
        "trajectory.txt",
        "keyframes.txt",
        "metrics.json",
        "report.html",
        "map",
    ] {
        assert!(
            !out.join(name).exists(),
            "{name} written by a failed run ({err})"
        );
    }
    err
}

fn small_scene() -> SynthConfig {
    SynthConfig {
        frames: 3,
        ..SynthConfig::with_size(48, 36)
    }
}

#[test]
fn missing_sequence_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("no-such-seq");
    let err = run_fails(Some(&missing), &tmp.path().join("out"), &[]);
    assert!(err.contains("no-such-seq"), "{err}");
}

#[test]
fn empty_folders() {
    let tmp = tempfile::tempdir().unwrap();
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let err = run_fails(Some(&empty), &tmp.path().join("out"), &[]);
    assert!(err.contains("empty"), "{err}");

    // A TUM folder whose lists hold no frame.
    let tum = tmp.path().join("rgbd_dataset_freiburg1_empty");
    std::fs::create_dir(&tum).unwrap();
    for f in ["rgb.txt", "depth.txt", "groundtruth.txt"] {
        std::fs::write(tum.join(f), "# timestamp filename\n").unwrap();
    }
    let err = run_fails(Some(&tum), &tmp.path().join("out2"), &[]);
    assert!(
        err.contains("rgb.txt") || err.contains("no frames"),
        "{err}"
    );
}

#[test]
fn bad_config_files() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = tmp.path().join("seq");
    write_scene_as(&seq, &small_scene(), Layout::Generic).unwrap();

    let unknown = tmp.path().join("unknown.toml");
    std::fs::write(&unknown, "[tracking]\niterashuns = 10\n").unwrap();
    let err = run_fails(
        Some(&seq),
        &tmp.path().join("out"),
        &["--config", &s(&unknown)],
    );
    assert!(
        err.contains("iterashuns") && err.contains("unknown.toml"),
        "{err}"
    );

    let range = tmp.path().join("range.toml");
    std::fs::write(&range, "[tracking]\niterations = 0\n").unwrap();
    let err = run_fails(
        Some(&seq),
        &tmp.path().join("out"),
        &["--config", &s(&range)],
    );
    assert!(
        err.contains("tracking.iterations") && err.contains("range.toml"),
        "{err}"
    );

    let missing = tmp.path().join("missing.toml");
    let err = run_fails(
        Some(&seq),
        &tmp.path().join("out"),
        &["--config", &s(&missing)],
    );
    assert!(err.contains("missing.toml"), "{err}");
}

// Needs the GPU: `xgs run` opens the adapter before it reads the first frame.
#[test]
fn rgbd_mode_without_depth() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = tmp.path().join("seq");
    write_scene_as(&seq, &small_scene(), Layout::Generic).unwrap();
    std::fs::remove_dir_all(seq.join("depth")).unwrap();
    let err = run_fails(Some(&seq), &tmp.path().join("out"), &["--mode", "rgbd"]);
    assert!(err.contains("depth"), "{err}");
}

// Needs the GPU, as above.
#[test]
fn downscale_not_dividing_the_image() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = tmp.path().join("seq");
    write_scene_as(&seq, &small_scene(), Layout::Generic).unwrap();
    let err = run_fails(Some(&seq), &tmp.path().join("out"), &["--downscale", "7"]);
    assert!(err.contains("downscale") && err.contains("48×36"), "{err}");
}

#[test]
fn config_prints_the_default() {
    let o = xgs(&["config"]);
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    assert_eq!(
        SlamConfig::from_toml_str(&text).unwrap(),
        SlamConfig::default()
    );

    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("cfg.toml");
    assert!(xgs(&["config", "--out", &s(&path)]).status.success());
    assert_eq!(SlamConfig::read(&path).unwrap(), SlamConfig::default());
}
