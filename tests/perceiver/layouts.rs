//! The Perceiver over every dataset layout the readers know (the synthetic scene exported as
//! TUM, Replica, ScanNet, generic and MCAP at 48×36): each run completes with one pose per
//! frame, writes its outputs, and reports a finite ATE exactly when the layout carries ground
//! truth.

mod common;

use common::*;
use xgs_core::io::{Layout, open_sequence};
use xgs_core::perceiver::config::Mode;

const FRAMES: usize = 6;
const SMOKE_ATE_MAX_M: f64 = 0.05;

fn run_layout(layout: Layout) {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("seq"), &small_scene(), layout);
    let open = open_opts(FRAMES);
    let s = open_sequence(&seq, &open).unwrap();
    assert_eq!(s.layout(), layout);
    let has_gt = s
        .map(|f| f.unwrap().gt_pose.is_some())
        .collect::<Vec<_>>()
        .iter()
        .all(|&g| g);
    let out = tmp.path().join("out");
    let m = run_seq(&gpu, &seq, &open, &fast_config(Mode::Rgbd), &run_opts(&out)).unwrap();
    assert_eq!(check_outputs(&out), FRAMES);
    assert_eq!(m.frames, FRAMES);
    match m.ate_rmse_m {
        Some(ate) => {
            assert!(has_gt, "{layout:?}: ATE without ground truth");
            let still = standing_still_ate(&seq, &open);
            eprintln!("{layout:?}: ATE {ate} m, standing still {still} m");
            assert!(ate.is_finite(), "{layout:?}: ATE {ate} m");
            // The fast config's 30 tracking iterations leave ~2.6 cm over these 6 frames (TUM
            // layout, measured): bound at about twice that, and well under standing still.
            assert!(ate < SMOKE_ATE_MAX_M, "{layout:?}: ATE {ate} m");
            assert!(
                ate < 0.5 * still,
                "{layout:?}: ATE {ate} m, standing still {still} m"
            );
        }
        None => assert!(!has_gt, "{layout:?}: ground truth but no ATE"),
    }
}

#[test]
fn tum() {
    run_layout(Layout::Tum);
}

#[test]
fn replica() {
    run_layout(Layout::Replica);
}

#[test]
fn scannet() {
    run_layout(Layout::ScanNet);
}

#[test]
fn generic() {
    run_layout(Layout::Generic);
}

#[test]
fn mcap() {
    run_layout(Layout::Mcap);
}
