//! Accuracy of the Perceiver on the synthetic scene (96×72, 20 frames, RGB-D, sequential, no
//! colour refinement): the trajectory error and the keyframe PSNR stay within measured bounds,
//! and every output file is present and parses back.

mod common;

use common::*;
use xgs_core::io::Layout;
use xgs_core::io::trajectory::Trajectory;
use xgs_core::perceiver::config::Mode;
use xgs_core::perceiver::files::outputs::read_metrics;
use xgs_core::synth::SynthConfig;

#[test]
fn rgbd_synthetic_accuracy() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(
        &tmp.path().join("seq"),
        &SynthConfig::default(),
        Layout::Tum,
    );
    let out = tmp.path().join("out");
    let mut cfg = xgs_core::perceiver::config::SlamConfig {
        mode: Mode::Rgbd,
        parallel: false,
        color_refinement_iterations: 0,
        ..Default::default()
    };
    cfg.mapping.initial_iterations = INITIAL_ITERATIONS;
    let m = run_seq(&gpu, &seq, &open_opts(20), &cfg, &run_opts(&out)).unwrap();

    assert_eq!(check_outputs(&out), 20);
    let traj = Trajectory::read_tum(&out.join("trajectory.txt")).unwrap();
    assert!(
        traj.stamps.windows(2).all(|w| w[0] < w[1]),
        "stamps not increasing"
    );
    let written = read_metrics(&out.join("metrics.json")).unwrap();
    assert_eq!(written.ate_rmse_m, m.ate_rmse_m);
    assert!(m.lost_frames.is_empty(), "lost frames {:?}", m.lost_frames);

    let ate = m.ate_rmse_m.expect("the synthetic scene has ground truth");
    assert!(ate <= 0.005, "ATE {:.3} cm > 0.5 cm", ate * 100.0);
    let psnr = m.psnr.expect("keyframes were evaluated");
    assert!(psnr >= PSNR_MIN_DB, "PSNR {psnr:.2} dB < {PSNR_MIN_DB} dB");
    let ssim = m.ssim.expect("keyframes were evaluated");
    assert!(ssim > 0.0 && ssim <= 1.0, "SSIM {ssim}");
}

// MonoGS's 1050 on the first keyframe gave ATE 0.434 cm, 22.53 dB in 560 s of CPU on lavapipe;
// 400 gives 0.439 cm, 22.49 dB in 415 s, so the test uses 400.
const INITIAL_ITERATIONS: u32 = 400;
// Measured 22.49 dB mean keyframe PSNR (4 keyframes, no colour refinement); 1.5 dB below that
// leaves room for lavapipe/GPU float differences while still catching a map that lost detail.
const PSNR_MIN_DB: f64 = 21.0;

/// The tracking hot path (issue 16): a frame tracked against an unchanged map snapshot is two
/// submissions (the GPU-driven reference render; every odometry step plus the one readback),
/// so at most one per Gauss–Newton step; `metrics.json` carries the counters, tracking's
/// p50/p95 and both threads' timeline. (Creations per frame are reported, not yet zero: an
/// occasional frame still rebuilds a few buffers and bind groups.)
#[test]
fn tracking_hot_path_counters() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("seq"), &small_scene(), Layout::Tum);
    let out = tmp.path().join("out");
    let mut cfg = fast_config(Mode::Rgbd);
    // Gauss–Newton's own path: Adam's refinement adds a submission per iteration.
    cfg.tracking.refine_iterations = 0;
    let m = run_seq(&gpu, &seq, &open_opts(12), &cfg, &run_opts(&out)).unwrap();
    let written = read_metrics(&out.join("metrics.json")).unwrap();
    let w = written
        .gpu_per_tracked_frame
        .expect("frames were tracked against an unchanged snapshot");
    eprintln!("{w:?}");
    assert!(w.frames >= 3, "{w:?}");
    assert_eq!(w.submissions.max, 2, "{w:?}");
    assert!(w.submissions_per_step_max <= 1.0, "{w:?}");
    let t = written.tracking_ms.expect("tracking times");
    assert_eq!(
        t.count,
        m.frames - 1,
        "every frame but the first is tracked"
    );
    assert!(t.p50 > 0.0 && t.p50 <= t.p95 && t.p95 <= t.max);
    for thread in ["tracking", "mapping"] {
        assert!(
            written
                .timeline
                .iter()
                .any(|e| e.thread == thread && e.end_ms >= e.start_ms),
            "no {thread} span in the timeline"
        );
    }
}

/// Window bundle adjustment (issue 17): a keyframe added with a perturbed pose (3 cm, 1.5°)
/// to a map built from an exact keyframe is pulled back towards its true pose by the mapping
/// iterations with `refine_poses`, and stays where it was without.
#[test]
fn bundle_adjustment_reduces_keyframe_pose_error() {
    use xgs_core::error::Source;
    use xgs_core::perceiver::mapping::mapper::{Mapper, StoredKeyframe};
    use xgs_core::se3::Pose;
    use xgs_core::synth::Room;
    use xgs_core::synth::room::{camera_pose, render};

    let gpu = gpu();
    let synth = SynthConfig::default();
    let room = Room::generate(synth.seed, synth.ceiling);
    let intrinsics = synth.intrinsics();
    let keyframe = |i: usize, pose: Pose| {
        let view = render(&room, &synth, &camera_pose(&synth, i));
        let rgb = image::RgbImage::from_fn(synth.width, synth.height, |x, y| {
            let c = view.rgb[(y * synth.width + x) as usize];
            image::Rgb(c.map(|v| (v * 255.0).round().clamp(0.0, 255.0) as u8))
        });
        StoredKeyframe {
            frame: i,
            stamp: i as f64,
            pose,
            rgb,
            depth: Some(xgs_core::DepthImage {
                width: synth.width,
                height: synth.height,
                data: view.depth.iter().map(|&z| z as f32).collect(),
            }),
            exposure: Default::default(),
            touched: Vec::new(),
            source: Source::Frame(i),
            semantic: None,
            observed: None,
        }
    };
    let truth = camera_pose(&synth, 2);
    let delta = xgs_core::se3::exp(&nalgebra::Vector6::new(
        0.02, -0.015, 0.015, 0.015, -0.018, 0.01,
    ));
    let perturbed = truth * delta;
    let error = |p: &Pose| {
        let d = truth.inverse() * p;
        (d.translation.vector.norm(), d.rotation.angle().to_degrees())
    };
    let (t0, r0) = error(&perturbed);
    let mut results = Vec::new();
    for refine in [false, true] {
        let mut cfg = xgs_core::SlamConfig::default();
        cfg.semantic.enabled = false;
        // Without refinement the map's quality does not matter: a few iterations suffice.
        // (300 / 150 iterations: 2.9 cm, 1.46° → 0.44 cm, 0.10° in 380 s on lavapipe.)
        (cfg.mapping.initial_iterations, cfg.mapping.iterations) =
            if refine { (100, 150) } else { (10, 5) };
        cfg.mapping.refine_poses = refine;
        let mut mapper = Mapper::new(&gpu, &intrinsics, &cfg);
        mapper
            .add_keyframe(keyframe(0, camera_pose(&synth, 0)))
            .unwrap();
        mapper.add_keyframe(keyframe(2, perturbed)).unwrap();
        let first = mapper.keyframes()[&0].pose;
        assert_eq!(first, camera_pose(&synth, 0), "the first keyframe is fixed");
        results.push(error(&mapper.keyframes()[&2].pose));
    }
    eprintln!(
        "before {t0:.4} m {r0:.3}°, fixed {:?}, refined {:?}",
        results[0], results[1]
    );
    assert_eq!(
        results[0],
        (t0, r0),
        "without refine_poses the pose stays as given"
    );
    let (t1, r1) = results[1];
    metric("refined/translation_mm", t1 * 1e3);
    metric("refined/rotation_deg", r1);
    assert!(t1 < 0.5 * t0, "translation error {t1:.4} m from {t0:.4} m");
    assert!(r1 < 0.5 * r0, "rotation error {r1:.3}° from {r0:.3}°");
}
