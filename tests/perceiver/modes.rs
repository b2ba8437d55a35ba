//! The Perceiver's other modes on the small synthetic scene: RGB + prior with the prior read
//! from files (a simulated VFM written by `write_simulated_prior_with`, with pose noise, so
//! tracking must beat the prior's own poses), RGB only (Sim(3)-aligned ATE), and RGB-D with
//! mapping on its own thread. Each run also scores its non-keyframes.

mod common;

use common::*;
use xgs_core::io::Layout;
use xgs_core::io::trajectory::Trajectory;
use xgs_core::perceiver::config::Mode;
use xgs_core::perceiver::files::metrics::Metrics;
use xgs_core::perceiver::files::outputs::{ate_rmse, read_metrics};
use xgs_core::synth::prior_sim::{SimPriorConfig, write_simulated_prior_with};

const FRAMES: usize = 6;

#[test]
fn rgb_prior_from_files() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("seq"), &small_scene(), Layout::Tum);
    let prior = tmp.path().join("prior");
    // Noisy poses: a tracker that only followed the prior would score the prior's own ATE.
    let sim = SimPriorConfig {
        pose_noise_m: PRIOR_POSE_NOISE_M,
        pose_noise_rad: PRIOR_POSE_NOISE_RAD,
        ..SimPriorConfig::default()
    };
    let summary = write_simulated_prior_with(&seq, &prior, &sim, &open_opts(FRAMES)).unwrap();
    assert_eq!(summary.frames, FRAMES);
    assert_eq!(summary.depth_maps, FRAMES);
    let open = xgs_core::io::OpenOptions {
        prior_dir: Some(prior.clone()),
        ..open_opts(FRAMES)
    };
    let out = tmp.path().join("out");
    let mut cfg = fast_config(Mode::RgbPrior);
    cfg.tracking.iterations = PRIOR_TRACKING_ITERATIONS;
    let m = run_seq(&gpu, &seq, &open, &cfg, &run_opts(&out)).unwrap();
    assert_eq!(check_outputs(&out), FRAMES);
    let ate = m.ate_rmse_m.expect("ground truth");
    let still = standing_still_ate(&seq, &open_opts(FRAMES));
    let gt = ground_truth(&seq);
    let prior_poses = Trajectory::read_tum(&prior.join("poses.txt")).unwrap();
    let prior_ate = ate_rmse(&gt, &prior_poses).unwrap();
    eprintln!(
        "RGB + prior: ATE {ate} m, the prior's poses {prior_ate} m, standing still {still} m"
    );
    assert!(
        ate < PRIOR_BEATEN_BY * prior_ate,
        "RGB + prior ATE {ate} m does not beat the prior's own poses ({prior_ate} m)"
    );
    // A prior folder marked SIMULATED.txt labels the metrics, as --simulate-prior does.
    for m in [&m, &read_metrics(&out.join("metrics.json")).unwrap()] {
        assert!(
            m.notes
                .iter()
                .any(|n| n.starts_with("prior: SIMULATED") && n.contains("SIMULATED.txt")),
            "notes {:?}",
            m.notes
        );
    }
    check_held_out(&m);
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
    // Monocular: scale is unobservable, so the bound is on the Sim(3)-aligned ATE.
    assert!(m.ate_rmse_m.expect("ground truth").is_finite());
    let sim3 = m.ate_sim3_m.expect("RGB-only runs report the Sim(3) ATE");
    let still = standing_still_ate(&seq, &open_opts(FRAMES));
    eprintln!("RGB only: Sim(3) ATE {sim3} m, standing still {still} m");
    assert!(
        sim3.is_finite() && sim3 <= RGB_SIM3_ATE_MAX_M,
        "RGB-only Sim(3) ATE {sim3} m"
    );
    assert!(
        m.notes.iter().all(|n| !n.contains("SIMULATED")),
        "{:?}",
        m.notes
    );
    check_held_out(&m);
}

#[test]
fn parallel_rgbd() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("seq"), &small_scene(), Layout::Tum);
    let out = tmp.path().join("out");
    let cfg = xgs_core::perceiver::config::SlamConfig {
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
    assert_eq!(m.ate_sim3_m, None, "RGB-D runs report SE(3) ATE only");
    check_held_out(&m);
}

/// Every non-keyframe was scored (the run is shorter than the held-out cap).
fn check_held_out(m: &Metrics) {
    assert_eq!(m.nonkeyframes_evaluated, m.frames - m.keyframes, "{m:?}");
    let p = m.nonkeyframe_psnr.expect("non-keyframe PSNR");
    let s = m.nonkeyframe_ssim.expect("non-keyframe SSIM");
    eprintln!(
        "non-keyframes: PSNR {p:.2} dB, SSIM {s:.3}; keyframes {:?} dB",
        m.psnr
    );
    assert!(p.is_finite() && p > 10.0, "non-keyframe PSNR {p}");
    assert!(s > 0.0 && s <= 1.0, "non-keyframe SSIM {s}");
}

fn ground_truth(seq: &std::path::Path) -> Trajectory {
    let mut gt = Trajectory::default();
    for f in xgs_core::io::open_sequence(seq, &open_opts(FRAMES)).unwrap() {
        let f = f.unwrap();
        gt.stamps.push(f.timestamp);
        gt.poses.push(f.gt_pose.expect("ground truth"));
    }
    gt
}

// The simulated prior's pose noise per axis. With none, a tracker that never moved the pose
// off the prior's prediction scored 0.59 cm, under the old 1.5 cm bound.
const PRIOR_POSE_NOISE_M: f64 = 0.01;
const PRIOR_POSE_NOISE_RAD: f64 = 0.005;
// Tracking iterations of this test: the fast config's 30 move the pose at most ~3 cm (Adam,
// lr 1e-3), too little against the noisy prior's initial guesses (2 cm per axis gave 2.72 cm
// tracked against the prior's 3.51 cm).
const PRIOR_TRACKING_ITERATIONS: u32 = 60;
// Tracking must cut the prior's own pose error by at least this factor.
const PRIOR_BEATEN_BY: f64 = 0.75;
// Measured 1.04 cm with the noisy prior (the prior's own poses: 1.79 cm); about twice that.
const RGB_PRIOR_ATE_MAX_M: f64 = 0.02;
// Measured 2.53 cm Sim(3)-aligned (6 frames at 48×36, fast config; standing still 11.7 cm,
// SE(3)-aligned 9.5 cm); about twice that.
const RGB_SIM3_ATE_MAX_M: f64 = 0.05;
// Measured 2.56 cm, as sequential (2.57 cm): the fast config's 30 tracking iterations, not the
// thread, set it. About twice that.
const PARALLEL_ATE_MAX_M: f64 = 0.05;
