use nalgebra::{Translation3, UnitQuaternion};
use xgs_raster::Gaussians;

use super::checkpoint::*;
use super::metrics::Metrics;
use super::outputs::KeyframeRecord;
use crate::Error;
use crate::io::trajectory::Trajectory;
use crate::map::MapData;
use crate::perceiver::config::SlamConfig;
use crate::perceiver::frame::keyframes::Keyframe;
use crate::se3::Pose;

fn pose(i: usize) -> Pose {
    Pose::from_parts(
        Translation3::new(i as f64 * 0.1, 0.5, -0.2 * i as f64),
        UnitQuaternion::from_euler_angles(0.1 * i as f64, 0.2, -0.05),
    )
}

fn sample() -> Checkpoint {
    let mut g = Gaussians::default();
    for i in 0..5 {
        let f = i as f32;
        g.push_rgb(
            [f, 1.0, 2.0],
            [1.0, 0.0, 0.0, 0.0],
            [-3.0; 3],
            0.5,
            [0.2, 0.4, 0.6],
            &[],
        );
        g.means[i][2] += f;
    }
    let mut trajectory = Trajectory::default();
    for i in 0..12 {
        trajectory.stamps.push(10.0 + i as f64 / 30.0);
        trajectory.poses.push(pose(i));
    }
    let keyframes: Vec<KeyframeRecord> = [0usize, 5, 10]
        .iter()
        .map(|&f| KeyframeRecord {
            frame: f,
            stamp: trajectory.stamps[f],
            pose: pose(f),
        })
        .collect();
    let window = vec![
        Keyframe {
            frame: 10,
            stamp: trajectory.stamps[10],
            pose: pose(10),
            touched: vec![0, 3, 1, 0, 9],
        },
        Keyframe {
            frame: 5,
            stamp: trajectory.stamps[5],
            pose: pose(5),
            touched: vec![2, 2, 0],
        },
    ];
    let mut metrics = Metrics {
        frames: 12,
        keyframes: 3,
        gaussians: 5,
        lost_frames: vec![4],
        ..Default::default()
    };
    metrics.add_time("mapping_fwd", 12.5);
    Checkpoint {
        map: MapData {
            gaussians: g,
            semantic: None,
        },
        trajectory,
        window,
        keyframes,
        next_frame: 12,
        config_hash: SlamConfig::default().hash_hex(),
        source: RunSource {
            sequence: Some("/data/seq".into()),
            frames: Some(12),
            stride: 2,
            max_frames: Some(12),
            prior_dir: Some("/data/seq/prior".into()),
            simulated_prior: None,
        },
        tracking_losses: vec![0.25, 0.5],
        metrics,
        semantic: None,
    }
}

fn assert_close(a: &Checkpoint, b: &Checkpoint) {
    assert_eq!(a.map, b.map);
    assert_eq!(a.next_frame, b.next_frame);
    assert_eq!(a.config_hash, b.config_hash);
    assert_eq!(a.metrics, b.metrics);
    assert_eq!(a.source, b.source);
    assert_eq!(a.tracking_losses, b.tracking_losses);
    assert_eq!(a.trajectory.len(), b.trajectory.len());
    for (p, q) in a.trajectory.poses.iter().zip(&b.trajectory.poses) {
        assert!((p.translation.vector - q.translation.vector).norm() < 1e-8);
        assert!(p.rotation.angle_to(&q.rotation) < 1e-8);
    }
    assert_eq!(a.window.len(), b.window.len());
    for (k, l) in a.window.iter().zip(&b.window) {
        assert_eq!((k.frame, &k.touched), (l.frame, &l.touched));
        assert_eq!(k.stamp, l.stamp);
        assert!((k.pose.translation.vector - l.pose.translation.vector).norm() < 1e-12);
    }
    let fa: Vec<usize> = a.keyframes.iter().map(|k| k.frame).collect();
    let fb: Vec<usize> = b.keyframes.iter().map(|k| k.frame).collect();
    assert_eq!(fa, fb);
}

#[test]
fn round_trip_and_overwrite() {
    let tmp = tempfile::tempdir().unwrap();
    let ck = sample();
    write_checkpoint(tmp.path(), &ck).unwrap();
    let back = read_checkpoint(tmp.path()).unwrap();
    assert_close(&ck, &back);
    let w = back.keyframe_window(&SlamConfig::default().keyframes);
    assert_eq!(w.frames(), vec![10, 5]);
    assert_eq!(w.history(), &[0, 5, 10]);
    assert!(
        back.check_config(tmp.path(), &SlamConfig::default())
            .is_ok()
    );
    let mut other = SlamConfig::default();
    other.mapping.iterations = 7;
    let e = back.check_config(tmp.path(), &other).unwrap_err();
    assert!(matches!(e, Error::Mismatch { .. }) && e.to_string().contains("state.json"));

    // Non-finite metrics are stored as absent rather than making state.json unreadable.
    let mut nan = sample();
    nan.metrics.fps = f64::NAN;
    nan.metrics.psnr = Some(f64::INFINITY);
    write_checkpoint(tmp.path(), &nan).unwrap();
    let m = read_checkpoint(tmp.path()).unwrap().metrics;
    assert_eq!((m.fps, m.psnr), (0.0, None));

    // A second checkpoint replaces the first and leaves no temporary folders behind.
    let mut ck2 = sample();
    ck2.next_frame = 20;
    ck2.window.pop();
    write_checkpoint(tmp.path(), &ck2).unwrap();
    assert_close(&ck2, &read_checkpoint(tmp.path()).unwrap());
    let mut names: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, vec![CHECKPOINT_DIR.to_string()]);
}

#[test]
fn semantic_section_round_trips() {
    // 5 Gaussians, L = 3 codewords of D = 2: logits, codebook and supervision ride in the
    // map; N, M and the reservoir in checkpoint/semantic/.
    let tmp = tempfile::tempdir().unwrap();
    let mut ck = sample();
    ck.map.gaussians.channels = 3;
    ck.map.gaussians.features = (0..15).map(|i| i as f32 * 0.25 - 1.0).collect();
    ck.map.semantic = Some(crate::map::Semantic {
        dim: 2,
        encoder: "test".into(),
        codebook: vec![1.0, 0.0, 0.0, 1.0, 0.5, 0.5],
        supervision: Some(vec![0.0, 1.0, 2.0, 0.0, 3.0]),
        negatives: None,
    });
    ck.semantic = Some(SemanticCheckpoint {
        counts: vec![4.0, 0.25, 7.5],
        sums: vec![4.0, 0.0, 0.0, 0.25, 3.75, 3.75],
        reservoir: vec![0.1, 0.2, 0.3, 0.4],
    });
    write_checkpoint(tmp.path(), &ck).unwrap();
    let back = read_checkpoint(tmp.path()).unwrap();
    assert_close(&ck, &back);
    assert_eq!(back.semantic, ck.semantic);
    // A checkpoint without semantics has no semantic section.
    write_checkpoint(tmp.path(), &sample()).unwrap();
    assert!(read_checkpoint(tmp.path()).unwrap().semantic.is_none());
    assert!(!tmp.path().join("checkpoint/semantic").exists());
}

#[test]
fn falls_back_to_old_after_an_interrupted_swap() {
    let tmp = tempfile::tempdir().unwrap();
    write_checkpoint(tmp.path(), &sample()).unwrap();
    // As if the run died between the two renames.
    std::fs::rename(
        tmp.path().join(CHECKPOINT_DIR),
        tmp.path().join("checkpoint.old"),
    )
    .unwrap();
    assert_close(&sample(), &read_checkpoint(tmp.path()).unwrap());
}

#[test]
fn corrupt_state_errors_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    write_checkpoint(tmp.path(), &sample()).unwrap();
    let state = tmp.path().join(CHECKPOINT_DIR).join("state.json");
    let good = std::fs::read_to_string(&state).unwrap();
    for bad in [
        "{ not json".to_string(),
        good.replace("\"format_version\": 2", "\"format_version\": 99"),
        good.replace("\"format_version\": 2,", ""),
        good.replace("\"next_frame\": 12", "\"next_frame\": -1"),
        good.replace("\"trajectory_len\": 12", "\"trajectory_len\": 11"),
        good.replace("\"touched\": 5", "\"touched\": 6"),
        good.replace("\"next_frame\"", "\"extra\": 1, \"next_frame\""),
    ] {
        assert_ne!(bad, good);
        std::fs::write(&state, &bad).unwrap();
        let e = read_checkpoint(tmp.path()).unwrap_err();
        let p = e.path().map(|p| p.to_path_buf()).unwrap_or_default();
        assert!(p.starts_with(tmp.path().join(CHECKPOINT_DIR)), "{e}");
        if bad.contains("\"format_version\": 99") {
            assert!(matches!(e, Error::Invalid { .. }) && p == state, "{e}");
        }
    }
}

#[test]
fn missing_or_truncated_members_name_the_file() {
    for member in [
        "map/map.json",
        "trajectory.txt",
        "keyframes.txt",
        "touched.bin",
    ] {
        let tmp = tempfile::tempdir().unwrap();
        write_checkpoint(tmp.path(), &sample()).unwrap();
        let p = tmp.path().join(CHECKPOINT_DIR).join(member);
        std::fs::remove_file(&p).unwrap();
        let e = read_checkpoint(tmp.path()).unwrap_err();
        assert!(matches!(e, Error::Missing { .. }), "{member}: {e}");
        assert_eq!(e.path(), Some(p.as_path()), "{member}");
    }
    let tmp = tempfile::tempdir().unwrap();
    write_checkpoint(tmp.path(), &sample()).unwrap();
    let p = tmp.path().join(CHECKPOINT_DIR).join("touched.bin");
    let b = std::fs::read(&p).unwrap();
    std::fs::write(&p, &b[..b.len() - 3]).unwrap();
    assert_eq!(
        read_checkpoint(tmp.path()).unwrap_err().path(),
        Some(p.as_path())
    );
    std::fs::write(&p, [b.as_slice(), &[0u8]].concat()).unwrap();
    assert_eq!(
        read_checkpoint(tmp.path()).unwrap_err().path(),
        Some(p.as_path())
    );
    // No checkpoint at all.
    let empty = tempfile::tempdir().unwrap();
    assert!(matches!(
        read_checkpoint(empty.path()),
        Err(Error::Missing { .. })
    ));
}

#[test]
fn another_source_is_refused_naming_the_difference() {
    let tmp = tempfile::tempdir().unwrap();
    write_checkpoint(tmp.path(), &sample()).unwrap();
    let back = read_checkpoint(tmp.path()).unwrap();
    let same = sample().source;
    assert!(back.check_source(tmp.path(), &same).is_ok());
    type Change = fn(&mut RunSource);
    let changes: [(&str, Change); 6] = [
        ("sequence", |s| s.sequence = Some("/data/other".into())),
        ("stride", |s| s.stride = 1),
        ("max frames", |s| s.max_frames = None),
        ("frame count", |s| s.frames = Some(13)),
        ("prior folder", |s| s.prior_dir = None),
        ("simulated prior", |s| s.simulated_prior = Some("x".into())),
    ];
    for (what, change) in changes {
        let mut other = same.clone();
        change(&mut other);
        let e = back.check_source(tmp.path(), &other).unwrap_err();
        assert!(matches!(e, Error::Mismatch { .. }), "{what}: {e}");
        assert!(
            e.to_string().contains(what) && e.to_string().contains("state.json"),
            "{what}: {e}"
        );
    }
}

#[test]
fn source_resolves_the_prior_folder_as_the_readers_do() {
    let tmp = tempfile::tempdir().unwrap();
    let opts = crate::io::OpenOptions {
        stride: 3,
        max_frames: Some(9),
        ..Default::default()
    };
    let s = RunSource::new(tmp.path(), &opts);
    assert_eq!(
        (s.stride, s.max_frames, s.prior_dir.clone()),
        (3, Some(9), None)
    );
    std::fs::create_dir(tmp.path().join("prior")).unwrap();
    let s = RunSource::new(tmp.path(), &opts);
    assert_eq!(
        s.prior_dir,
        Some(tmp.path().join("prior").display().to_string())
    );
    let off = crate::io::OpenOptions {
        load_priors: false,
        ..opts.clone()
    };
    assert_eq!(RunSource::new(tmp.path(), &off).prior_dir, None);
}
