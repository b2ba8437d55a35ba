//! What a user meets around the work: exit codes (usage 2, failure 1), quiet ends on closed
//! pipes and clear ones on a full disk, clean stderr on lavapipe, the `--out` policy checked
//! before any work, and Ctrl-C leaving a checkpoint, partial outputs and a `--resume` hint.

use std::io::Read;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use xgs_core::io::Layout;
use xgs_core::synth::SynthConfig;
use xgs_core::synth::export::write_scene_as;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_xgs"))
}

fn xgs(args: &[&str]) -> Output {
    bin().args(args).output().expect("xgs runs")
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

// One test per exit code of `xgs` (documented in crates/xgs-cli/src/main.rs and
// docs/running.md): 0 here and in `a_closed_pipe_ends_quietly`, 1, 2, and 130 in
// `ctrl_c_leaves_a_checkpoint_partial_outputs_and_resumes`.

#[test]
fn success_exits_0() {
    assert_eq!(xgs(&["--help"]).status.code(), Some(0));
    assert_eq!(xgs(&["config"]).status.code(), Some(0));
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("room");
    let o = xgs(&[
        "synth",
        "--out",
        &s(&out),
        "--frames",
        "2",
        "--width",
        "16",
        "--height",
        "12",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

#[test]
fn usage_errors_exit_2() {
    for args in [
        &["run", "--no-such-flag"][..],
        &["run", "--stride"],
        &["run", "--mode", "lidar"],
        &["run", "--profile", "fast"],
        &["no-such-command"],
        &["info", "--out", "x"],
    ] {
        let o = xgs(args);
        assert_eq!(o.status.code(), Some(2), "xgs {args:?}: {}", stderr(&o));
    }
    let o = xgs(&["run", "--mode", "lidar"]);
    assert!(stderr(&o).contains("rgb_prior"), "{}", stderr(&o));
}

/// A flag's value out of its range is a usage error too, in clap's words, before any work
/// (no output folder is made).
#[test]
fn flag_values_out_of_range_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = s(&dir.path().join("out"));
    for (args, flag) in [
        (&["run", "--out", &out, "--stride", "0"][..], "--stride"),
        (&["run", "--out", &out, "--max-frames", "0"], "--max-frames"),
        (&["run", "--out", &out, "--downscale", "0"], "--downscale"),
        (&["run", "--out", &out, "--downscale", "17"], "--downscale"),
        (
            &["run", "--out", &out, "--prior-scale", "0"],
            "--prior-scale",
        ),
        (
            &["run", "--out", &out, "--prior-noise=-0.1"],
            "--prior-noise",
        ),
        (&["synth", "--out", &out, "--frames", "0"], "--frames"),
        (
            &["synth", "prior", "seq", "--out", &out, "--stride", "0"],
            "--stride",
        ),
        (&["render", "--out", &out, "--stride", "0"], "--stride"),
        (&["render", "--out", &out, "--width", "0"], "--width"),
        (
            &["eval", "traj", "gt.txt", "est.txt", "--max-diff=-1"],
            "--max-diff",
        ),
        (
            &["query", "map", "--embedding", "e.npy", "--threshold", "1"],
            "--threshold",
        ),
        (
            &["query", "map", "--embedding", "e.npy", "--views", "65"],
            "--views",
        ),
        (&["bench", "raster", "--reps", "0"], "--reps"),
    ] {
        let o = xgs(args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "xgs {args:?}: {err}");
        assert!(
            err.starts_with("error: invalid value") && err.contains(flag),
            "xgs {args:?}: {err}"
        );
        assert!(err.contains("--help"), "clap's usage hint: {err}");
    }
    assert!(
        !dir.path().join("out").exists(),
        "no work before the flags are checked"
    );
}

#[test]
fn failures_exit_1() {
    let o = xgs(&["eval", "traj", "/no/such/gt.txt", "/no/such/est.txt"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("gt.txt"), "{}", stderr(&o));
    assert!(stderr(&o).starts_with("error: "), "{}", stderr(&o));
}

/// Runs `args` with stdout a pipe whose reader is already gone.
fn into_closed_pipe(args: &[&str]) -> Output {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    bin()
        .args(args)
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .unwrap()
}

fn traj_files(dir: &Path) -> (String, String) {
    let mut text = String::from("# timestamp tx ty tz qx qy qz qw\n");
    for i in 0..400 {
        let t = i as f64 * 0.1;
        text.push_str(&format!("{t:.3} {:.4} 0 {:.4} 0 0 0 1\n", t.cos(), t.sin()));
    }
    let (gt, est) = (dir.join("gt.txt"), dir.join("est.txt"));
    std::fs::write(&gt, &text).unwrap();
    std::fs::write(&est, &text).unwrap();
    (s(&gt), s(&est))
}

#[test]
fn a_closed_pipe_ends_quietly() {
    let tmp = tempfile::tempdir().unwrap();
    let (gt, est) = traj_files(tmp.path());
    for args in [
        vec!["config"],
        vec!["eval", "traj", &gt, &est],
        vec!["eval", "traj", &gt, &est, "--json"],
        vec!["--help"],
    ] {
        let o = into_closed_pipe(&args);
        let err = stderr(&o);
        assert!(
            o.status.success() && !err.contains("panic") && !err.contains("Broken pipe"),
            "xgs {args:?}: {:?} {err}",
            o.status
        );
    }
}

#[test]
fn a_full_disk_is_a_clear_error() {
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full exists on Linux");
    let o = bin()
        .arg("config")
        .stdout(full)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.starts_with("error: writing to standard output") && err.contains("space"),
        "{err}"
    );
    assert!(!err.contains("panic"), "{err}");
}

// Needs the GPU adapter (lavapipe here): Mesa's device-select layer must stay quiet.
#[test]
fn info_stderr_has_no_error_lines() {
    let o = bin()
        .arg("info")
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("NODEVICE_SELECT")
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        !err.lines().any(|l| l.contains("error:")),
        "xgs info printed errors:\n{err}"
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("* "));
    let o = into_closed_pipe(&["info"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

fn tiny_seq(dir: &Path, frames: usize) -> String {
    let cfg = SynthConfig {
        frames,
        ..SynthConfig::with_size(48, 36)
    };
    write_scene_as(dir, &cfg, Layout::Generic).unwrap();
    s(dir)
}

#[test]
fn out_folder_policy_is_checked_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = tiny_seq(&tmp.path().join("seq"), 3);

    // A file where the folder should be, or inside its path.
    let file = tmp.path().join("afile");
    std::fs::write(&file, "x").unwrap();
    let o = xgs(&["run", &seq, "--out", &s(&file), "--quiet"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("afile is a file"), "{}", stderr(&o));
    let o = xgs(&["run", &seq, "--out", &s(&file.join("sub")), "--quiet"]);
    assert!(
        stderr(&o).contains("cannot create output folder") && stderr(&o).contains("is a file"),
        "{}",
        stderr(&o)
    );
    // A folder that cannot be made.
    let o = xgs(&["run", &seq, "--out", "/proc/forbidden", "--quiet"]);
    assert!(
        stderr(&o).contains("cannot create output folder /proc/forbidden"),
        "{}",
        stderr(&o)
    );
    assert!(!stderr(&o).contains("os error"), "{}", stderr(&o));

    // An earlier run's outputs: refused, then --force removes only xgs's files.
    let out = tmp.path().join("out");
    std::fs::create_dir_all(out.join("renders")).unwrap();
    std::fs::write(out.join("report.html"), "old").unwrap();
    std::fs::write(out.join("renders/kf_00000.png"), "old").unwrap();
    std::fs::write(out.join("notes-of-mine.txt"), "keep").unwrap();
    let o = xgs(&["run", &seq, "--out", &s(&out), "--quiet"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("not empty") && stderr(&o).contains("--force"),
        "{}",
        stderr(&o)
    );
    assert!(out.join("report.html").exists());
    // --force, stopped by a bad --downscale just before the GPU would open.
    let o = xgs(&[
        "run",
        &seq,
        "--out",
        &s(&out),
        "--quiet",
        "--force",
        "--downscale",
        "7",
    ]);
    assert!(stderr(&o).contains("downscale"), "{}", stderr(&o));
    assert!(!out.join("report.html").exists() && !out.join("renders").exists());
    assert!(out.join("notes-of-mine.txt").exists());

    // --resume without a checkpoint says so.
    let o = xgs(&[
        "run",
        &seq,
        "--out",
        &s(&tmp.path().join("fresh")),
        "--resume",
    ]);
    assert!(
        stderr(&o).contains("no checkpoint to resume"),
        "{}",
        stderr(&o)
    );
    // A bad flag without SEQ fails before the synthetic scene is written.
    let synth_out = tmp.path().join("synth-out");
    let o = xgs(&["run", "--out", &s(&synth_out), "--stride", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!synth_out.join("synthetic-input").exists());
}

// Needs the GPU: a tiny run interrupted by SIGINT, then resumed.
#[test]
fn ctrl_c_leaves_a_checkpoint_partial_outputs_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = tiny_seq(&tmp.path().join("seq"), 12);
    let cfg = tmp.path().join("fast.toml");
    std::fs::write(
        &cfg,
        "parallel = false\ncolor_refinement_iterations = 5\n[tracking]\niterations = 10\n\
         [mapping]\niterations = 10\ninitial_iterations = 30\n[output]\nrenders = 1\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    let mut child = bin()
        .args(["run", &seq, "--out", &s(&out), "--config", &s(&cfg)])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Without a terminal, progress is one stderr line per phase: wait for tracking.
    let mut err_pipe = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut all = Vec::new();
        let mut buf = [0u8; 256];
        while let Ok(n) = err_pipe.read(&mut buf) {
            if n == 0 {
                break;
            }
            all.extend_from_slice(&buf[..n]);
            let _ = tx.send(String::from_utf8_lossy(&all).into_owned());
        }
        String::from_utf8_lossy(&all).into_owned()
    });
    let t0 = Instant::now();
    loop {
        let seen = rx
            .recv_timeout(Duration::from_secs(120))
            .unwrap_or_default();
        if seen.contains("] tracking:") {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no tracking: {seen}"
        );
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let status = child.wait().unwrap();
    let err = reader.join().unwrap();
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(
        err.contains("--resume") && err.contains("interrupted"),
        "{err}"
    );
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics["partial"], true, "{metrics}");
    let frames = metrics["frames"].as_u64().unwrap();
    assert!((1..12).contains(&frames), "{frames} frames before the stop");
    assert!(out.join("checkpoint").is_dir());
    assert!(out.join("report.html").is_file() && out.join("map/map.ply").is_file());
    assert!(
        std::fs::read_to_string(out.join("report.html"))
            .unwrap()
            .contains("PARTIAL")
    );

    // The printed command resumes and finishes the run.
    let o = xgs(&[
        "run",
        &seq,
        "--out",
        &s(&out),
        "--config",
        &s(&cfg),
        "--resume",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics["partial"], false);
    assert_eq!(metrics["frames"].as_u64(), Some(12));
    assert!(!out.join("checkpoint").exists());
}

// Needs the GPU: `--profile cpu` lowers a configuration's iteration counts, says so on stdout
// and the run records the lowered configuration; `auto` leaves an explicit --config as written.
#[test]
fn the_cpu_profile_lowers_iterations_and_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = tiny_seq(&tmp.path().join("seq"), 2);
    let cfg = tmp.path().join("fast.toml");
    std::fs::write(
        &cfg,
        "parallel = false\ncolor_refinement_iterations = 5\n[tracking]\niterations = 5\n\
         [mapping]\niterations = 40\ninitial_iterations = 10\nsemantic_iterations = 0\n\
         [output]\nrenders = 1\n[semantic]\nenabled = false\n",
    )
    .unwrap();
    let config_of = |out: &Path| -> String {
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap())
                .unwrap();
        m["run"]["config_toml"].as_str().unwrap().to_owned()
    };
    let out = tmp.path().join("cpu");
    let o = xgs(&[
        "run",
        &seq,
        "--out",
        &s(&out),
        "--config",
        &s(&cfg),
        "--profile",
        "cpu",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("CPU profile (mapping.iterations 40 → 30, schedule: settled maps only;")
            && stdout.contains("--profile gpu"),
        "{stdout}"
    );
    let toml = config_of(&out);
    assert!(
        toml.contains("iterations = 30") && toml.contains("initial_iterations = 10"),
        "{toml}"
    );

    let out = tmp.path().join("auto");
    let o = xgs(&["run", &seq, "--out", &s(&out), "--config", &s(&cfg)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        !String::from_utf8_lossy(&o.stdout).contains("profile"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(config_of(&out).contains("iterations = 40"));
}
