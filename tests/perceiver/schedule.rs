//! Accuracy at speed: the bounded-lag schedule (tracking never runs against a map that owes
//! more than `schedule.max_lag` mapping iterations, the first keyframe settled before the
//! second frame), Gauss–Newton's retry, and Adam's refinement after it on a rotation-heavy
//! sweep. Small scenes (48×36) so that lavapipe runs each in seconds.

mod common;

use common::*;
use xgs_core::io::Layout;
use xgs_core::perceiver::config::Mode;
use xgs_core::synth::{Motion, SynthConfig};

fn sweep() -> SynthConfig {
    SynthConfig {
        motion: Motion::Sweep,
        ..small_scene()
    }
}

/// Runs `cfg` over 16 frames of `seq` into `out`: no frame lost, and every frame tracked
/// against a map that owed at most `bound` iterations.
fn run_within_lag(
    gpu: &xgs_raster::GpuContext,
    seq: &std::path::Path,
    out: &std::path::Path,
    cfg: &xgs_core::perceiver::config::SlamConfig,
    bound: u32,
) -> xgs_core::perceiver::files::metrics::Metrics {
    let m = run_seq(gpu, seq, &open_opts(16), cfg, &run_opts(out)).unwrap();
    let name = out.display();
    assert!(m.lost_frames.is_empty(), "{name}: lost {:?}", m.lost_frames);
    let lag = m.lag_iterations.expect("frames were tracked");
    assert!(lag.max <= f64::from(bound), "{name}: lag {lag:?} > {bound}");
    m
}

/// Parallel mapping with a lag bound: every frame is tracked against a map owing at most
/// `max_lag` iterations, the wait is reported, and the trajectory is as good as the
/// sequential run's (the map tracking uses is the same up to `max_lag` iterations).
#[test]
fn parallel_tracking_respects_the_lag_bound() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("seq"), &small_scene(), Layout::Tum);
    let mut ates = Vec::new();
    for (name, parallel, max_lag) in [("seq", false, 0), ("lag0", true, 0), ("lag10", true, 10)] {
        let mut cfg = fast_config(Mode::Rgbd);
        cfg.parallel = parallel;
        cfg.schedule.max_lag = max_lag;
        cfg.color_refinement_iterations = 0;
        let m = run_within_lag(&gpu, &seq, &tmp.path().join(name), &cfg, max_lag);
        let wait = m.wait_for_map_ms.expect("frames were tracked");
        if parallel {
            // The second frame waits for the first keyframe's whole initial optimisation.
            assert!(
                wait.max > 0.0,
                "{name}: nothing waited for the first keyframe: {wait:?}"
            );
        } else {
            assert!(wait.max < 1.0, "inline mapping never waits: {wait:?}");
        }
        ates.push((name, m.ate_rmse_m.expect("ground truth")));
    }
    eprintln!("{ates:?}");
    let sequential = ates[0].1;
    for (name, ate) in &ates[1..] {
        // 1.2× the sequential run's, with 1 mm for run-to-run float noise on a tiny scene.
        assert!(
            *ate <= 1.2 * sequential + 0.001,
            "{name}: ATE {:.3} cm vs sequential {:.3} cm",
            ate * 100.0,
            sequential * 100.0
        );
    }
}

/// The overlapped schedule (the GPU default, scaled to this test's budgets): the first
/// keyframe owes at most `initial_lag` when the second frame is tracked, later ones at most
/// `max_lag`, insertions hold nothing up, and every keyframe's budget fits the frame rate;
/// every frame is still tracked, and the trajectory stays within twice the sequential run's
/// (on lavapipe both threads share two cores, where the overlap buys no time).
#[test]
fn the_overlapped_schedule_keeps_its_bounds() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("seq"), &small_scene(), Layout::Tum);
    let mut ates = Vec::new();
    for (name, parallel) in [("seq", false), ("overlap", true)] {
        let mut cfg = fast_config(Mode::Rgbd);
        cfg.parallel = parallel;
        cfg.color_refinement_iterations = 0;
        cfg.schedule = xgs_core::perceiver::config::ScheduleConfig {
            max_lag: cfg.mapping.iterations,
            initial_lag: cfg.mapping.initial_iterations - cfg.mapping.iterations,
            track_during_insertion: true,
            target_fps: 30.0,
            ..Default::default()
        };
        let bound = cfg.schedule.initial_lag.max(cfg.schedule.max_lag);
        let m = run_within_lag(&gpu, &seq, &tmp.path().join(name), &cfg, bound);
        ates.push((name, m.ate_rmse_m.expect("ground truth")));
    }
    eprintln!("{ates:?}");
    println!(
        "metric: the_overlapped_schedule_keeps_its_bounds/ate_ratio = {}",
        ates[1].1 / ates[0].1
    );
    assert!(
        ates[1].1 <= 2.0 * ates[0].1 + 0.001,
        "overlapped ATE {:.3} cm vs sequential {:.3} cm",
        ates[1].1 * 100.0,
        ates[0].1 * 100.0
    );
}

/// Adam's refinement after Gauss–Newton never marks a frame lost on its own: it keeps its own
/// divergence history (an L1 loss is not on the odometry's cost scale) and falls back to the
/// aligned pose, across the range of `refine_iterations`, on the rotation-heavy sweep.
#[test]
fn refinement_loses_no_frame_on_the_sweep() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("seq"), &sweep(), Layout::Tum);
    let mut unrefined = None;
    for refine in [0, 1, 10] {
        let mut cfg = fast_config(Mode::Rgbd);
        cfg.tracking.refine_iterations = refine;
        cfg.color_refinement_iterations = 0;
        let m = run_seq(
            &gpu,
            &seq,
            &open_opts(16),
            &cfg,
            &run_opts(&tmp.path().join(format!("refine{refine}"))),
        )
        .unwrap();
        assert!(
            m.lost_frames.is_empty(),
            "refine_iterations = {refine}: lost {:?}",
            m.lost_frames
        );
        let ate = m.ate_rmse_m.expect("ground truth");
        // At 48×36 the sweep's ATE is centimetres (2.1 cm measured without refinement):
        // refinement must not make it worse than noise allows.
        let base = *unrefined.get_or_insert(ate);
        assert!(
            ate <= 1.25 * base + 0.002,
            "refine_iterations = {refine}: ATE {:.2} cm vs {:.2} cm unrefined",
            ate * 100.0,
            base * 100.0
        );
    }
}
