//! Each exported layout, opened by `open_sequence`, must give back the TUM export's frames.

use super::*;
use crate::io::{Frame, OpenOptions, open_sequence};

fn cfg() -> SynthConfig {
    SynthConfig {
        frames: 5,
        ..SynthConfig::with_size(40, 30)
    }
}

fn read_all(dir: &Path, opts: &OpenOptions) -> (Layout, crate::camera::Intrinsics, Vec<Frame>) {
    let seq = open_sequence(dir, opts).unwrap();
    let (layout, k) = (seq.layout(), *seq.intrinsics());
    let frames: Vec<Frame> = seq.map(|f| f.unwrap()).collect();
    (layout, k, frames)
}

fn assert_pose_eq(a: &Pose, b: &Pose, what: &str) {
    let dt = (a.translation.vector - b.translation.vector).norm();
    let dr = a.rotation.angle_to(&b.rotation);
    assert!(dt < 1e-6 && dr < 1e-6, "{what}: Δt {dt}, Δr {dr}");
}

/// Exports `layout` and checks it frame by frame against the TUM export; `step` is the depth
/// quantum of the layout (metres per unit; 0 for float depth).
fn check_layout(layout: Layout, step: f64) {
    let root = tempfile::tempdir().unwrap();
    let (tum_dir, dir) = (root.path().join("tum"), root.path().join("other"));
    let cfg = cfg();
    write_scene(&tum_dir, &cfg, None).unwrap();
    let info = write_scene_as(&dir, &cfg, layout).unwrap();
    assert_eq!(info.frames, cfg.frames);
    let opts = OpenOptions::default();
    let (_, tum_k, tum) = read_all(&tum_dir, &opts);
    let (got_layout, k, frames) = read_all(&dir, &opts);
    assert_eq!(got_layout, layout);
    assert_eq!(k, tum_k, "{layout}: intrinsics");
    assert_eq!(k, cfg.intrinsics());
    assert_eq!(frames.len(), tum.len(), "{layout}: frame count");
    assert_eq!(frames.len(), cfg.frames);
    let tol = 0.5 / super::super::DEPTH_SCALE + 0.5 * step + 1e-6;
    for (i, (f, t)) in frames.iter().zip(&tum).enumerate() {
        assert_eq!(f.index, i);
        assert_eq!(f.rgb, t.rgb, "{layout} frame {i}: RGB");
        let (d, td) = (f.depth.as_ref().unwrap(), t.depth.as_ref().unwrap());
        assert_eq!((d.width, d.height), (td.width, td.height));
        let mut valid = 0;
        for (p, (&a, &b)) in d.data.iter().zip(&td.data).enumerate() {
            assert_eq!(a == 0.0, b == 0.0, "{layout} frame {i} pixel {p}: validity");
            assert!(
                ((a - b) as f64).abs() <= tol,
                "{layout} frame {i} pixel {p}: {a} vs {b}"
            );
            valid += (a > 0.0) as usize;
        }
        assert!(valid > d.data.len() / 2, "the room fills the view");
        let gt = f.gt_pose.expect("every layout carries ground truth");
        assert_pose_eq(&gt, &t.gt_pose.unwrap(), &format!("{layout} frame {i}"));
        assert_pose_eq(&info.trajectory.poses[i], &gt, "SceneInfo trajectory");
        assert!((info.trajectory.stamps[i] - f.timestamp).abs() < 1e-9);
        assert_eq!(f.semantic, t.semantic, "{layout} frame {i}: semantics");
        assert!(f.semantic.is_some());
    }
}

#[test]
fn replica_matches_tum() {
    check_layout(Layout::Replica, 1.0 / crate::io::replica::DEPTH_SCALE);
}

#[test]
fn scannet_matches_tum() {
    check_layout(Layout::ScanNet, 1.0 / crate::io::scannet::DEPTH_SCALE);
}

#[test]
fn generic_matches_tum() {
    check_layout(Layout::Generic, 1.0 / GENERIC_DEPTH_SCALE);
}

#[test]
fn mcap_matches_tum() {
    check_layout(Layout::Mcap, 0.0);
}

#[test]
fn timestamps_follow_each_layouts_clock() {
    let root = tempfile::tempdir().unwrap();
    let cfg = SynthConfig {
        frames: 3,
        ..SynthConfig::with_size(8, 6)
    };
    let tum_stamps: Vec<f64> = (0..3).map(|i| cfg.stamp(i).parse().unwrap()).collect();
    for (layout, want) in [
        (Layout::Replica, vec![0.0, 1.0, 2.0]),
        (Layout::ScanNet, vec![0.0, 1.0, 2.0]),
        (Layout::Generic, tum_stamps.clone()),
        (Layout::Mcap, tum_stamps.clone()),
    ] {
        let dir = root.path().join(format!("{layout:?}"));
        write_scene_as(&dir, &cfg, layout).unwrap();
        let (_, _, frames) = read_all(&dir, &OpenOptions::default());
        let got: Vec<f64> = frames.iter().map(|f| f.timestamp).collect();
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() < 1e-6, "{layout}: {got:?} vs {want:?}");
        }
    }
}

#[test]
fn generic_stems_sort_in_time_past_ten_seconds() {
    // Stamps 1.0 … 12.5 s: unpadded names would put 10.x before 2.x.
    let cfg = SynthConfig {
        frames: 24,
        frame_interval: 0.5,
        ..SynthConfig::with_size(8, 6)
    };
    let dir = tempfile::tempdir().unwrap();
    let info = write_scene_as(dir.path(), &cfg, Layout::Generic).unwrap();
    let (_, _, frames) = read_all(dir.path(), &OpenOptions::default());
    assert_eq!(frames.len(), 24);
    for (i, f) in frames.iter().enumerate() {
        assert!(
            (f.timestamp - (1.0 + 0.5 * i as f64)).abs() < 1e-9,
            "{}",
            f.timestamp
        );
        assert_pose_eq(&f.gt_pose.unwrap(), &info.trajectory.poses[i], "gt");
    }
}

#[test]
fn mcap_honours_stride_and_max_frames() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = SynthConfig {
        frames: 7,
        ..SynthConfig::with_size(16, 12)
    };
    write_scene_as(dir.path(), &cfg, Layout::Mcap).unwrap();
    let (_, _, all) = read_all(dir.path(), &OpenOptions::default());
    assert_eq!(all.len(), 7);
    for (stride, max, want) in [
        (2, None, vec![0, 2, 4, 6]),
        (3, Some(2), vec![0, 3]),
        (1, Some(3), vec![0, 1, 2]),
        (10, None, vec![0]),
    ] {
        let opts = OpenOptions {
            stride,
            max_frames: max,
            ..OpenOptions::default()
        };
        let seq = open_sequence(dir.path(), &opts).unwrap();
        assert_eq!(seq.len_hint(), Some(want.len()));
        let frames: Vec<Frame> = seq.map(|f| f.unwrap()).collect();
        assert_eq!(frames.len(), want.len(), "stride {stride}, max {max:?}");
        for (k, (f, &j)) in frames.iter().zip(&want).enumerate() {
            assert_eq!(f.index, k);
            assert_eq!(f.timestamp, all[j].timestamp);
            assert_eq!(f.rgb, all[j].rgb);
            assert_eq!(f.depth, all[j].depth);
        }
    }
    let file = dir.path().join(MCAP_FILE);
    for (stride, max) in [(0, None), (1, Some(0))] {
        let o = crate::io::mcap::McapOptions {
            stride,
            max_frames: max,
            ..Default::default()
        };
        let e = crate::io::mcap::open_mcap(&file, &o).err().unwrap();
        assert!(matches!(e, Error::Config(_)), "{e}");
    }
}

#[test]
fn mcap_topic_choice_is_passed_on() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = SynthConfig {
        frames: 2,
        ..SynthConfig::with_size(8, 6)
    };
    write_scene_as(dir.path(), &cfg, Layout::Mcap).unwrap();
    let mut opts = OpenOptions::default();
    opts.mcap_topics.rgb_topic = Some("/nope".into());
    let e = open_sequence(dir.path(), &opts).err().unwrap();
    assert!(e.to_string().contains("/nope"), "{e}");
    // A named pose topic is checked too: an image topic is refused as ground truth.
    opts.mcap_topics.rgb_topic = Some(RGB_TOPIC.into());
    opts.mcap_topics.pose_topic = Some(RGB_TOPIC.into());
    let e = open_sequence(dir.path(), &opts).err().unwrap();
    assert!(e.to_string().contains("not a pose topic"), "{e}");
}

#[test]
fn synthetic_is_not_a_file_layout_and_bad_configs_fail() {
    let dir = tempfile::tempdir().unwrap();
    let e = write_scene_as(dir.path(), &cfg(), Layout::Synthetic).unwrap_err();
    assert!(matches!(e, Error::Invalid { .. }), "{e}");
    let bad = SynthConfig { frames: 0, ..cfg() };
    for layout in [Layout::Replica, Layout::Mcap] {
        let e = write_scene_as(dir.path(), &bad, layout).unwrap_err();
        assert!(matches!(e, Error::Config(_)), "{e}");
    }
}
