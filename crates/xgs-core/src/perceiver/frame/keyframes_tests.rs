use nalgebra::{Translation3, UnitQuaternion};
use rand::SeedableRng;
use rand::rngs::StdRng;

use super::keyframes::*;
use crate::perceiver::config::KeyframeConfig;
use crate::se3::Pose;

fn at(x: f64, y: f64, z: f64) -> Pose {
    Pose::from_parts(Translation3::new(x, y, z), UnitQuaternion::identity())
}

/// Touched counts with Gaussians `lo..hi` visible among `n`.
fn vis(n: usize, lo: usize, hi: usize) -> Vec<u32> {
    (0..n)
        .map(|i| if (lo..hi).contains(&i) { 3 } else { 0 })
        .collect()
}

fn kf(frame: usize, pose: Pose, touched: Vec<u32>) -> Keyframe {
    Keyframe {
        frame,
        stamp: frame as f64 * 0.1,
        pose,
        touched,
    }
}

#[test]
fn covisibility_counts_touched_in_both() {
    let a = [0, 2, 5, 0, 1];
    let b = [1, 1, 0, 0, 7, 9];
    // visible a: {1,2,4}; b: {0,1,4,5}
    assert_eq!(covisibility(&a, &b), (2, 5));
    assert_eq!(covisibility(&b, &a), (2, 5));
    assert_eq!(covisibility(&[], &[]), (0, 0));
    assert_eq!(overlap_iou(&[], &[0, 0]), 0.0);
    assert!((overlap_iou(&a, &b) - 0.4).abs() < 1e-12);
    assert!((overlap_min(&a, &b) - 2.0 / 3.0).abs() < 1e-12);
}

#[test]
fn keyframe_on_large_translation_not_on_static_camera() {
    let cfg = KeyframeConfig::default();
    let last = at(0.0, 0.0, 0.0);
    // median depth 2 m: 0.08·2 = 0.16 m forces a keyframe even with full overlap.
    assert!(should_add_keyframe(
        &last,
        &at(0.2, 0.0, 0.0),
        2.0,
        1.0,
        &cfg
    ));
    assert!(!should_add_keyframe(
        &last,
        &at(0.0, 0.0, 0.0),
        2.0,
        1.0,
        &cfg
    ));
    // Low overlap needs at least 0.05·2 = 0.1 m of motion.
    assert!(!should_add_keyframe(
        &last,
        &at(0.05, 0.0, 0.0),
        2.0,
        0.5,
        &cfg
    ));
    assert!(should_add_keyframe(
        &last,
        &at(0.12, 0.0, 0.0),
        2.0,
        0.5,
        &cfg
    ));
    assert!(!should_add_keyframe(
        &last,
        &at(0.12, 0.0, 0.0),
        2.0,
        0.95,
        &cfg
    ));
    // A rotation alone moves nothing.
    let rot = Pose::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_euler_angles(0.0, 0.3, 0.0),
    );
    assert!(!should_add_keyframe(&last, &rot, 2.0, 1.0, &cfg));
}

#[test]
fn window_should_add_follows_interval_and_overlap() {
    let cfg = KeyframeConfig::default();
    let mut w = KeyframeWindow::new(&cfg);
    let v = vis(100, 0, 50);
    assert!(w.should_add(0, &at(0.0, 0.0, 0.0), 2.0, &v, &cfg));
    w.insert(kf(0, at(0.0, 0.0, 0.0), v.clone()));
    // Static camera, full overlap: never.
    for f in 1..40 {
        assert!(!w.should_add(f, &at(0.0, 0.0, 0.0), 2.0, &v, &cfg));
    }
    // Low overlap, but too soon.
    let moved = vis(100, 40, 90);
    assert!(!w.should_add(3, &at(0.3, 0.0, 0.0), 2.0, &moved, &cfg));
    assert!(w.should_add(5, &at(0.3, 0.0, 0.0), 2.0, &moved, &cfg));
}

#[test]
fn window_never_exceeds_capacity() {
    let cfg = KeyframeConfig::default();
    let mut w = KeyframeWindow::new(&cfg);
    for f in 0..40 {
        // Overlapping views along a line: the overlap rule rarely fires, distance must.
        let v = vis(200, f * 3, f * 3 + 60);
        let ev = w.insert(kf(f, at(f as f64 * 0.1, 0.0, 0.0), v));
        assert!(w.len() <= 8, "frame {f}: {} keyframes", w.len());
        assert!(ev.len() <= 2);
        assert_eq!(w.newest().map(|k| k.frame), Some(f));
    }
    assert_eq!(w.len(), 8);
    assert_eq!(w.history().len(), 40);
}

#[test]
fn eviction_by_overlap_picks_the_lowest() {
    let cfg = KeyframeConfig::default();
    let mut w = KeyframeWindow::new(&cfg);
    // The new keyframe 3 sees 90..150. Unprotected: frame 1 (20..40, overlap 0) and frame 0
    // (0..15 and 90..95: 5 of its 20 shared, 0.25). Both are under the 0.3 cutoff; the lowest
    // overlap goes, though frame 0 is older.
    let mut v0 = vis(200, 0, 15);
    v0[90..95].fill(1);
    w.insert(kf(0, at(0.0, 0.0, 0.0), v0));
    w.insert(kf(1, at(0.1, 0.0, 0.0), vis(200, 20, 40)));
    assert!(
        w.insert(kf(2, at(0.2, 0.0, 0.0), vis(200, 0, 150)))
            .is_empty()
    );
    let ev = w.insert(kf(3, at(0.3, 0.0, 0.0), vis(200, 90, 150)));
    let gone: Vec<usize> = ev.iter().map(|k| k.frame).collect();
    assert_eq!(gone, vec![1]);
    assert_eq!(w.frames(), vec![3, 2, 0]);
}

#[test]
fn eviction_by_overlap_spares_protected() {
    let cfg = KeyframeConfig::default();
    let mut w = KeyframeWindow::new(&cfg);
    w.insert(kf(0, at(0.0, 0.0, 0.0), vis(100, 0, 50)));
    // Frame 0 shares nothing with frame 1, but the newest two are protected.
    let ev = w.insert(kf(1, at(1.0, 0.0, 0.0), vis(100, 50, 100)));
    assert!(ev.is_empty());
    assert_eq!(w.frames(), vec![1, 0]);
}

#[test]
fn eviction_by_distance_picks_the_crowded_far_one() {
    let cfg = KeyframeConfig::default();
    let mut w = KeyframeWindow::new(&cfg);
    let v = vis(10, 0, 10); // full overlap everywhere: only distance evicts
    // Seven spread keyframes plus one (frame 3) sitting almost on top of frame 2.
    let xs = [0.0, 1.0, 2.0, 2.01, 3.0, 4.0, 5.0, 6.0];
    for (f, &x) in xs.iter().enumerate() {
        assert!(w.insert(kf(f, at(x, 0.0, 0.0), v.clone())).is_empty());
    }
    let ev = w.insert(kf(8, at(7.0, 0.0, 0.0), v.clone()));
    assert_eq!(ev.len(), 1);
    // Frames 2 and 3 are the crowded pair; the one farther from the new keyframe (x = 7) goes.
    assert_eq!(ev[0].frame, 2);
    assert_eq!(w.len(), 8);
}

#[test]
fn compact_and_touched_updates() {
    let cfg = KeyframeConfig::default();
    let mut w = KeyframeWindow::new(&cfg);
    w.insert(kf(0, at(0.0, 0.0, 0.0), vec![1, 0, 2, 3]));
    w.compact(&[true, false, false, true]);
    assert_eq!(w.keyframes()[0].touched, vec![1, 3]);
    assert!(w.set_touched(0, vec![5, 5, 5]));
    assert!(!w.set_touched(9, vec![]));
    assert!(w.set_pose(0, at(1.0, 2.0, 3.0)));
    assert_eq!(w.keyframes()[0].pose.translation.vector.y, 2.0);
    // A keep mask shorter than the counts keeps the tail (Gaussians added since).
    w.compact(&[false]);
    assert_eq!(w.keyframes()[0].touched, vec![5, 5]);
}

#[test]
fn random_older_are_distinct_and_outside_the_window() {
    let cfg = KeyframeConfig {
        window: 3,
        ..Default::default()
    };
    let mut w = KeyframeWindow::new(&cfg);
    let mut rng = StdRng::seed_from_u64(3);
    assert!(w.pick_random_older(2, &mut rng).is_empty());
    for f in 0..10 {
        w.insert(kf(f, at(f as f64, 0.0, 0.0), vis(10, 0, 10)));
    }
    let window = w.frames();
    let mut seen = std::collections::BTreeSet::new();
    for _ in 0..50 {
        let p = w.pick_random_older(2, &mut rng);
        assert_eq!(p.len(), 2);
        assert_ne!(p[0], p[1]);
        assert!(p.iter().all(|f| !window.contains(f) && *f < 10));
        seen.extend(p);
    }
    assert_eq!(
        seen.len(),
        10 - window.len(),
        "all older keyframes get picked eventually"
    );
    assert_eq!(w.pick_random_older(100, &mut rng).len(), 7);
}

#[test]
fn median_depth_over_opaque_valid_pixels() {
    let depth = [5.0, 1.0, 3.0, 0.0, 2.0, f32::NAN, 100.0];
    let alpha = [1.0, 1.0, 1.0, 1.0, 0.99, 1.0, 0.5];
    // Qualifying: 5, 1, 3, 2 -> lower median 2.
    assert_eq!(median_depth(&depth, &alpha, 0.95), Some(2.0));
    assert_eq!(median_depth(&depth[..3], &alpha[..3], 0.95), Some(3.0));
    assert_eq!(median_depth(&depth, &[0.0; 7], 0.95), None);
    assert_eq!(median_depth(&[], &[], 0.95), None);
}
