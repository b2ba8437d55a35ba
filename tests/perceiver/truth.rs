//! The tracker's minimum sits at the truth. A map is built from a first frame at its true pose;
//! then (self-consistency) the map's own render at a later frame's true pose is handed in as
//! that frame, and Gauss–Newton alone, started a known offset away (2 cm, 1°) or at the truth,
//! must return the truth; and the mapped frame itself, tracked against the map built from it,
//! must come back to its own pose. On a tiny synthetic map and on TUM fr1/xyz's first frames.

mod common;

use common::*;
use xgs_core::io::{Layout, open_sequence};
use xgs_core::perceiver::config::TrackingMethod;
use xgs_core::perceiver::config::{Mode, SlamConfig};
use xgs_core::perceiver::tracking::probe::{
    Observed, ProbeOptions, ProbeRow, ProbeTracker, mixed_offset, probe_trackers,
};
use xgs_core::{OpenOptions, Pose};

/// The bounds of the issue that asked for this test: a known offset recovered to 1 mm, 0.05°.
const MAX_MM: f64 = 1.0;
const MAX_DEG: f64 = 0.05;
/// Started at the truth, the self-consistent minimum is there (measured on lavapipe: at most
/// 0.026 mm and 0.0004°, the same to 1e-4 mm run to run; with the odometry's depth divided
/// by alpha, which the mapping does not fit, 1.4 mm; with the black border in the
/// photometric term, 0.077 mm).
const TRUTH_MM: f64 = 0.05;
const TRUTH_DEG: f64 = 0.002;
/// A real frame against a map of it (measured 2.3 mm, 0.033° at 80×60 after 300 iterations:
/// the map, not the tracker, sets that floor).
const FRAME0_MM: f64 = 5.0;
const FRAME0_DEG: f64 = 0.1;

/// Gauss–Newton alone, in `passes` render-and-align passes.
fn gauss_newton(cfg: &SlamConfig, passes: u32) -> ProbeTracker {
    let mut t = cfg.tracking.clone();
    t.method = TrackingMethod::GaussNewton;
    t.refine_iterations = 0;
    t.gn_passes = passes;
    ProbeTracker {
        name: "gauss-newton".into(),
        cfg: t,
    }
}

fn probe(
    seq: &std::path::Path,
    cfg: &SlamConfig,
    frames: usize,
    observed: Observed,
    offset: Pose,
    passes: u32,
    border: u32,
) -> Vec<ProbeRow> {
    let gpu = gpu();
    let open = OpenOptions {
        max_frames: Some(frames + 1),
        load_semantics: false,
        ..OpenOptions::default()
    };
    let s = open_sequence(seq, &open).unwrap();
    let opts = ProbeOptions {
        frames,
        keyframe_every: 0,
        offset,
        observed,
        track_mapped: observed == Observed::Frame,
        chained: false,
        unobserved_border: border,
    };
    let start = if offset == Pose::identity() {
        "truth"
    } else {
        "offset"
    };
    let what = format!("{observed:?}-from-{start}-{passes}pass-border{border}").to_lowercase();
    let rows = probe_trackers(
        &gpu,
        s,
        cfg,
        &[gauss_newton(cfg, passes)],
        &opts,
        &mut |r| {
            metric(
                &format!("{what}/frame{}/mm", r.frame),
                r.translation_m * 1e3,
            );
            metric(&format!("{what}/frame{}/deg", r.frame), r.rotation_deg);
        },
    )
    .unwrap();
    assert!(!rows.is_empty());
    rows
}

fn assert_at_truth(rows: &[ProbeRow], max_mm: f64, max_deg: f64, what: &str) {
    for r in rows {
        assert!(!r.lost, "{what}: frame {} lost", r.frame);
        assert!(
            r.translation_m * 1e3 <= max_mm && r.rotation_deg <= max_deg,
            "{what}: frame {} ended {:.4} mm {:.5}° from the truth (bound {max_mm} mm {max_deg}°)",
            r.frame,
            r.translation_m * 1e3,
            r.rotation_deg
        );
    }
}

fn synthetic_config() -> SlamConfig {
    let mut cfg = fast_config(Mode::Rgbd);
    cfg.semantic.enabled = false;
    cfg
}

/// From the truth, one pass stays there; from 2 cm and 1° away, the first pass linearises
/// around a render that far off (at 48×36 it ends about 1.5 mm and 0.09° short), so the
/// bound is on two passes, the second rendering where the first ended.
#[test]
fn gauss_newton_returns_the_truth_on_a_synthetic_map() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("synth"), &small_scene(), Layout::Tum);
    let cfg = synthetic_config();
    let rows = probe(&seq, &cfg, 3, Observed::Render, Pose::identity(), 1, 0);
    assert_at_truth(&rows, TRUTH_MM, TRUTH_DEG, "render, from the truth");
    let rows = probe(
        &seq,
        &cfg,
        3,
        Observed::Render,
        mixed_offset(2.0, 1.0),
        2,
        0,
    );
    assert_at_truth(&rows, MAX_MM, MAX_DEG, "render, from 2 cm 1°");
}

/// The same on TUM fr1/xyz's first frames at 80×60, also with a black border the frame does
/// not observe; and the first frame itself, tracked
/// against the map built from it alone, comes back to its own pose (the map is fitted to it,
/// to the accuracy 300 iterations at this size give).
#[test]
fn gauss_newton_returns_the_truth_on_fr1_xyz() {
    let seq = data_dir().join("tum_fr1_xyz");
    let mut cfg = SlamConfig {
        mode: Mode::Rgbd,
        downscale: 8,
        ..SlamConfig::default()
    };
    cfg.semantic.enabled = false;
    cfg.mapping.initial_iterations = 300;
    let rows = probe(&seq, &cfg, 2, Observed::Render, Pose::identity(), 1, 0);
    assert_at_truth(&rows, TRUTH_MM, TRUTH_DEG, "fr1/xyz render, from the truth");
    let rows = probe(
        &seq,
        &cfg,
        2,
        Observed::Render,
        mixed_offset(2.0, 1.0),
        2,
        0,
    );
    assert_at_truth(&rows, MAX_MM, MAX_DEG, "fr1/xyz render, from 2 cm 1°");
    // A black, unobserved border (an undistorted frame's) is left out: still the truth.
    let rows = probe(&seq, &cfg, 2, Observed::Render, Pose::identity(), 1, 4);
    assert_at_truth(
        &rows,
        TRUTH_MM,
        TRUTH_DEG,
        "fr1/xyz render with a border, from the truth",
    );
    let rows = probe(&seq, &cfg, 0, Observed::Frame, Pose::identity(), 1, 0);
    assert_at_truth(
        &rows,
        FRAME0_MM,
        FRAME0_DEG,
        "fr1/xyz frame 0 against its own map",
    );
}
