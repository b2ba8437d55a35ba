//! The Perceiver's other modes on the small synthetic scene: RGB + prior with the prior read
//! from files (a simulated VFM written by `write_simulated_prior`), RGB only, and RGB-D with
//! mapping on its own thread.

mod common;

use common::*;
use xgs_core::io::Layout;
use xgs_core::slam::Mode;
use xgs_core::synth::prior_sim::{SimPriorConfig, write_simulated_prior_with};

const FRAMES: usize = 6;

#[test]
fn rgb_prior_from_files() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("seq"), &small_scene(), Layout::Tum);
    let prior = tmp.path().join("prior");
    let sim = SimPriorConfig::default();
    let summary = write_simulated_prior_with(&seq, &prior, &sim, &open_opts(FRAMES)).unwrap();
    assert_eq!(summary.frames, FRAMES);
    assert_eq!(summary.depth_maps, FRAMES);
    let open = xgs_core::io::OpenOptions {
        prior_dir: Some(prior),
        ..open_opts(FRAMES)
    };
    let out = tmp.path().join("out");
    let m = run_seq(
        &gpu,
        &seq,
        &open,
        &fast_config(Mode::RgbPrior),
        &run_opts(&out),
    )
    .unwrap();
    assert_eq!(check_outputs(&out), FRAMES);
    let ate = m.ate_rmse_m.expect("ground truth");
    let still = standing_still_ate(&seq, &open_opts(FRAMES));
    eprintln!("RGB + prior: ATE {ate} m, standing still {still} m");
    assert!(
        ate.is_finite() && ate <= RGB_PRIOR_ATE_MAX_M,
        "RGB + prior ATE {ate} m"
    );
    assert!(
        ate < 0.5 * still,
        "RGB + prior ATE {ate} m, standing still {still} m"
    );
}

#[test]
fn rgb_prior_without_prior_is_an_error() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("seq"), &small_scene(), Layout::Tum);
    let out = tmp.path().join("out");
    let e = run_seq(
        &gpu,
        &seq,
        &open_opts(FRAMES),
        &fast_config(Mode::RgbPrior),
        &run_opts(&out),
    )
    .unwrap_err();
    assert!(e.to_string().contains("rgb_prior needs a prior"), "{e}");
    assert!(!out.join("trajectory.txt").exists());
}

#[test]
fn rgb_only() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("seq"), &small_scene(), Layout::Tum);
    let out = tmp.path().join("out");
    let m = run_seq(
        &gpu,
        &seq,
        &open_opts(FRAMES),
        &fast_config(Mode::Rgb),
        &run_opts(&out),
    )
    .unwrap();
    assert_eq!(check_outputs(&out), FRAMES);
    assert_eq!(m.frames, FRAMES);
    // Monocular: scale is unobservable and SE(3) alignment does not fix it, so only finiteness.
    assert!(m.ate_rmse_m.expect("ground truth").is_finite());
}

#[test]
fn parallel_rgbd() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("seq"), &small_scene(), Layout::Tum);
    let out = tmp.path().join("out");
    let cfg = xgs_core::slam::SlamConfig {
        parallel: true,
        ..fast_config(Mode::Rgbd)
    };
    let m = run_seq(&gpu, &seq, &open_opts(FRAMES), &cfg, &run_opts(&out)).unwrap();
    assert_eq!(check_outputs(&out), FRAMES);
    let ate = m.ate_rmse_m.expect("ground truth");
    let still = standing_still_ate(&seq, &open_opts(FRAMES));
    assert!(
        ate.is_finite() && ate <= PARALLEL_ATE_MAX_M,
        "parallel ATE {ate} m"
    );
    assert!(
        ate < 0.5 * still,
        "parallel ATE {ate} m, standing still {still} m"
    );
}

// Measured 0.75 cm: the simulated prior's poses (ground truth × 1.05) seed the motion, so this
// beats RGB-D under the same few iterations; twice that as the bound.
const RGB_PRIOR_ATE_MAX_M: f64 = 0.015;
// Measured 2.56 cm, as sequential (2.57 cm): the fast config's 30 tracking iterations, not the
// thread, set it. About twice that.
const PARALLEL_ATE_MAX_M: f64 = 0.05;
