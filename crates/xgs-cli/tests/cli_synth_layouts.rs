//! Runs the built `xgs` binary: `synth --layout` for every layout (opened back with xgs-core)
//! and `synth prior` feeding a sequence through `OpenOptions::prior_dir`.

use std::path::Path;
use std::process::{Command, Output};

use xgs_core::io::{Layout, OpenOptions, open_sequence};

fn xgs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xgs"))
        .args(args)
        .output()
        .expect("xgs runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn count(dir: &Path, opts: &OpenOptions) -> (Layout, usize) {
    let seq = open_sequence(dir, opts).unwrap();
    let layout = seq.layout();
    let frames: Vec<_> = seq.map(|f| f.unwrap()).collect();
    (layout, frames.len())
}

#[test]
fn synth_writes_every_layout() {
    let root = tempfile::tempdir().unwrap();
    for (name, layout) in [
        ("tum", Layout::Tum),
        ("replica", Layout::Replica),
        ("scannet", Layout::ScanNet),
        ("generic", Layout::Generic),
        ("mcap", Layout::Mcap),
    ] {
        let dir = root.path().join(name);
        let d = dir.to_string_lossy().into_owned();
        let o = xgs(&[
            "synth", "--out", &d, "--layout", name, "--frames", "3", "--width", "16", "--height",
            "12",
        ]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        assert_eq!(count(&dir, &OpenOptions::default()), (layout, 3), "{name}");
    }
    let o = xgs(&["synth", "--out", "x", "--layout", "kitti"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("possible values"), "{}", stderr(&o));
}

#[test]
fn synth_prior_feeds_prior_dir() {
    let root = tempfile::tempdir().unwrap();
    let seq = root.path().join("seq");
    let pdir = root.path().join("priors");
    let (s, p) = (
        seq.to_string_lossy().into_owned(),
        pdir.to_string_lossy().into_owned(),
    );
    let o = xgs(&[
        "synth", "--out", &s, "--layout", "scannet", "--frames", "4", "--width", "16", "--height",
        "12",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = xgs(&[
        "synth", "prior", &s, "--out", &p, "--scale", "2", "--noise", "0", "--stride", "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("SIMULATED priors for 2 frames"));
    assert!(pdir.join("SIMULATED.txt").is_file());
    let opts = OpenOptions {
        prior_dir: Some(pdir.clone()),
        ..OpenOptions::default()
    };
    let frames: Vec<_> = open_sequence(&seq, &opts)
        .unwrap()
        .map(|f| f.unwrap())
        .collect();
    let with: Vec<bool> = frames.iter().map(|f| f.prior.is_some()).collect();
    assert_eq!(
        with,
        [true, false, true, false],
        "stride 2 simulated frames 0 and 2"
    );
    for f in frames.iter().filter(|f| f.prior.is_some()) {
        let (d, pr) = (f.depth.as_ref().unwrap(), f.prior.as_ref().unwrap());
        let pd = pr.depth.as_ref().unwrap();
        for (&a, &b) in d.data.iter().zip(&pd.data) {
            assert!((b - 2.0 * a).abs() <= 1e-6 * a, "{a} {b}");
        }
        let (g, gt) = (pr.pose.unwrap(), f.gt_pose.unwrap());
        assert!((g.translation.vector - 2.0 * gt.translation.vector).norm() < 1e-6);
    }
    let o = xgs(&["synth", "prior", &s, "--out", &p, "--scale=-1"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("scale"), "{}", stderr(&o));
    let missing = root.path().join("nope").to_string_lossy().into_owned();
    let o = xgs(&["synth", "prior", &missing, "--out", &p]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("nope"), "{}", stderr(&o));
}
