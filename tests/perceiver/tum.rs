//! The Perceiver on real data: the first 15 frames of TUM fr1/xyz (undistorted, downscaled 4×
//! to 160×120), RGB-D with a reduced iteration budget. The run completes and its trajectory
//! error stays under a bound measured on this span.

mod common;

use common::*;
use xgs_core::perceiver::config::Mode;

#[test]
fn tum_fr1_xyz_rgbd() {
    let gpu = gpu();
    let seq = data_dir().join("tum_fr1_xyz");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let mut cfg = fast_config(Mode::Rgbd);
    cfg.downscale = 4;
    cfg.tracking.iterations = TRACKING_ITERATIONS;
    cfg.mapping.iterations = 30;
    cfg.mapping.initial_iterations = 200;
    cfg.color_refinement_iterations = 0;
    let m = run_seq(&gpu, &seq, &open_opts(FRAMES), &cfg, &run_opts(&out)).unwrap();

    assert_eq!(check_outputs(&out), FRAMES);
    assert!(
        m.notes.iter().any(|n| n.contains("160×120")),
        "{:?}",
        m.notes
    );
    let ate = m.ate_rmse_m.expect("fr1/xyz has ground truth");
    assert!(
        ate.is_finite() && ate <= ATE_MAX_M,
        "ATE {:.3} cm > {:.1} cm",
        ate * 100.0,
        ATE_MAX_M * 100.0
    );
}

const FRAMES: usize = 15;
const TRACKING_ITERATIONS: u32 = 40;
// Measured 0.57 cm (2 keyframes, lavapipe, 342 s of CPU; 0.54 cm with 60/50/300 iterations in
// 517 s) on this span with this config; about twice that leaves
// room for float differences between devices while still failing a drifting tracker. For
// scale: RGBD-SLAM v2 gets 0.72 cm on fr1/xyz at full resolution.
const ATE_MAX_M: f64 = 0.012;
