//! `xgs bench semantic` runs at tiny sizes (lavapipe on CI) and prints every component and the
//! speed-up against stride 1.

use std::process::Command;

#[test]
fn bench_semantic_runs_tiny() {
    let o = Command::new(env!("CARGO_BIN_EXE_xgs"))
        .args([
            "bench",
            "semantic",
            "--gaussians",
            "2000",
            "--width",
            "48",
            "--height",
            "32",
            "--dim",
            "24",
            "--codewords",
            "8",
            "--cells",
            "6x4",
            "--strides",
            "1,2,4",
            "--reps",
            "2",
            "--warmup",
            "1",
        ])
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .expect("xgs runs");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for want in [
        "adapter:",
        "VQ update",
        "frozen view capture",
        "semantic render",
        "×1.00",
    ] {
        assert!(out.contains(want), "no '{want}' in:\n{out}");
    }
    assert_eq!(
        out.lines().filter(|l| l.contains("% of s²)")).count(),
        4,
        "{out}"
    );
}
