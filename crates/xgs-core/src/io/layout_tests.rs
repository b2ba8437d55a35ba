//! Tests of the Replica, ScanNet and generic readers and of layout detection, on tiny fake
//! sequences built in a tempdir, including their bad inputs.

use std::path::Path;

use crate::io::images::test_util::*;
use crate::io::semantic::tests::write_npy_f32;
use crate::io::{
    Frame, Layout, OpenOptions, Sequence, detect_layout, generic, open_sequence, replica, scannet,
};
use crate::se3::Pose;
use crate::{Error, Result};

fn frames(seq: Result<impl Sequence>) -> Result<Vec<Frame>> {
    seq?.collect()
}

fn expect_err(r: Result<Vec<Frame>>, file: &str, kind: fn(&Error) -> bool) {
    let e = r.expect_err("expected an error");
    assert!(kind(&e), "{e}");
    assert!(e.to_string().contains(file), "{e} (should name {file})");
}

const MISSING: fn(&Error) -> bool = |e| matches!(e, Error::Missing { .. });
const CORRUPT: fn(&Error) -> bool = |e| matches!(e, Error::Corrupt { .. });
const INVALID: fn(&Error) -> bool = |e| matches!(e, Error::Invalid { .. });
const MISMATCH: fn(&Error) -> bool = |e| matches!(e, Error::Mismatch { .. });

fn pose_line(x: f64) -> String {
    format!("1 0 0 {x} 0 1 0 0 0 0 1 0 0 0 0 1\n")
}

fn fake_replica(root: &Path, n: usize) {
    for i in 0..n {
        write_rgb(&root.join(format!("results/frame{i:06}.jpg")), 12, 8);
        write_u16(
            &root.join(format!("results/depth{i:06}.png")),
            12,
            8,
            |x, _| 6553 + x as u16,
        );
    }
    std::fs::write(
        root.join("traj.txt"),
        (0..n).map(|i| pose_line(i as f64)).collect::<String>(),
    )
    .unwrap();
    std::fs::write(
        root.join("cam_params.json"),
        r#"{"camera": {"w": 12, "h": 8, "fx": 10.0, "fy": 10.0, "cx": 5.5, "cy": 3.5, "scale": 6553.5}}"#,
    )
    .unwrap();
}

#[test]
fn replica_reads_frames_poses_and_camera() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("room0");
    fake_replica(&root, 3);
    assert_eq!(detect_layout(&root).unwrap(), Layout::Replica);
    let seq = open_sequence(&root, &OpenOptions::default()).unwrap();
    assert_eq!(
        (seq.intrinsics().width, seq.intrinsics().fx, seq.layout()),
        (12, 10.0, Layout::Replica)
    );
    let f: Vec<Frame> = seq.map(|f| f.unwrap()).collect();
    assert_eq!(f.len(), 3);
    assert_eq!(f[2].timestamp, 2.0);
    assert_eq!(f[2].gt_pose.unwrap().translation.vector.x, 2.0);
    assert!((f[0].depth.as_ref().unwrap().get(3, 0) - 6556.0 / 6553.5).abs() < 1e-6);
    // cam_params.json in the parent folder (NICE-SLAM ships one for all scenes).
    std::fs::rename(
        root.join("cam_params.json"),
        dir.path().join("cam_params.json"),
    )
    .unwrap();
    assert_eq!(
        frames(replica::open(&root, &OpenOptions::default()))
            .unwrap()
            .len(),
        3
    );
}

#[test]
fn replica_bad_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let mk = |name: &str| {
        let r = dir.path().join(name).join("scene");
        fake_replica(&r, 2);
        r
    };
    let o = OpenOptions::default();
    let r = mk("short_traj");
    std::fs::write(r.join("traj.txt"), pose_line(0.0)).unwrap();
    expect_err(frames(replica::open(&r, &o)), "traj.txt", MISMATCH);
    let r = mk("nan_traj");
    std::fs::write(r.join("traj.txt"), pose_line(f64::NAN) + &pose_line(1.0)).unwrap();
    expect_err(frames(replica::open(&r, &o)), "traj.txt", INVALID);
    let r = mk("garbled_traj");
    std::fs::write(r.join("traj.txt"), "1 2 3\n".repeat(2)).unwrap();
    expect_err(frames(replica::open(&r, &o)), "traj.txt", CORRUPT);
    let r = mk("no_traj");
    std::fs::remove_file(r.join("traj.txt")).unwrap();
    expect_err(frames(replica::open(&r, &o)), "traj.txt", MISSING);
    let r = mk("no_depth");
    std::fs::remove_file(r.join("results/depth000001.png")).unwrap();
    expect_err(frames(replica::open(&r, &o)), "depth000001.png", MISSING);
    let r = mk("garbage_jpg");
    write_garbage(&r.join("results/frame000000.jpg"));
    expect_err(frames(replica::open(&r, &o)), "frame000000.jpg", CORRUPT);
    let r = mk("depth_size");
    write_u16(&r.join("results/depth000000.png"), 6, 4, |_, _| 1);
    expect_err(frames(replica::open(&r, &o)), "depth000000.png", MISMATCH);
    let r = mk("bad_json");
    std::fs::write(r.join("cam_params.json"), "{\"camera\": {\"w\": 12}}").unwrap();
    expect_err(frames(replica::open(&r, &o)), "cam_params.json", CORRUPT);
    let r = mk("bad_fx");
    std::fs::write(
        r.join("cam_params.json"),
        r#"{"camera": {"w": 12, "h": 8, "fx": 0, "fy": 10, "cx": 5, "cy": 3}}"#,
    )
    .unwrap();
    expect_err(frames(replica::open(&r, &o)), "cam_params.json", INVALID);
    let r = mk("no_frames");
    for i in 0..2 {
        std::fs::remove_file(r.join(format!("results/frame{i:06}.jpg"))).unwrap();
    }
    expect_err(frames(replica::open(&r, &o)), "results", MISSING);
}

fn fake_scannet(root: &Path, n: usize) {
    for i in 0..n {
        write_rgb(&root.join(format!("color/{i}.jpg")), 24, 16);
        write_u16(&root.join(format!("depth/{i}.png")), 12, 8, |x, _| {
            1000 + x as u16
        });
        let pose = if i == 1 {
            "-inf -inf -inf -inf\n".repeat(4)
        } else {
            pose_line(i as f64)
        };
        std::fs::create_dir_all(root.join("pose")).unwrap();
        std::fs::write(root.join(format!("pose/{i}.txt")), pose).unwrap();
    }
    std::fs::create_dir_all(root.join("intrinsic")).unwrap();
    std::fs::write(
        root.join("intrinsic/intrinsic_color.txt"),
        "20 0 11.5 0\n0 20 7.5 0\n0 0 1 0\n0 0 0 1\n",
    )
    .unwrap();
}

#[test]
fn scannet_resizes_rgb_to_depth_and_reads_poses() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("scene0000_00");
    fake_scannet(&root, 3);
    assert_eq!(detect_layout(&root).unwrap(), Layout::ScanNet);
    let seq = open_sequence(&root, &OpenOptions::default()).unwrap();
    let k = *seq.intrinsics();
    // Halved: f 20 → 10, c (11.5, 7.5) → (5.5, 3.5) with pixel centres aligned.
    assert_eq!(
        (k.width, k.height, k.fx, k.fy, k.cx, k.cy),
        (12, 8, 10.0, 10.0, 5.5, 3.5)
    );
    let f: Vec<Frame> = seq.map(|f| f.unwrap()).collect();
    assert_eq!(f.len(), 3);
    assert_eq!(f[0].rgb.dimensions(), (12, 8));
    assert_eq!(f[0].depth.as_ref().unwrap().get(2, 0), 1.002);
    assert_eq!(
        f.iter().map(|f| f.gt_pose.is_some()).collect::<Vec<_>>(),
        vec![true, false, true]
    );
    assert_eq!(f[2].gt_pose.unwrap().translation.vector.x, 2.0);
    assert_eq!(f[2].timestamp, 2.0);
}

#[test]
fn scannet_bad_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let mk = |name: &str| {
        let r = dir.path().join(name);
        fake_scannet(&r, 2);
        r
    };
    let o = OpenOptions::default();
    let r = mk("no_intrinsic");
    std::fs::remove_file(r.join("intrinsic/intrinsic_color.txt")).unwrap();
    expect_err(
        frames(scannet::open(&r, &o)),
        "intrinsic_color.txt",
        MISSING,
    );
    let r = mk("bad_intrinsic");
    std::fs::write(
        r.join("intrinsic/intrinsic_color.txt"),
        "0 0 11.5 0\n0 20 7.5 0\n0 0 1 0\n0 0 0 1\n",
    )
    .unwrap();
    expect_err(
        frames(scannet::open(&r, &o)),
        "intrinsic_color.txt",
        INVALID,
    );
    let r = mk("garbled_pose");
    std::fs::write(r.join("pose/0.txt"), "1 0 0").unwrap();
    expect_err(frames(scannet::open(&r, &o)), "pose/0.txt", CORRUPT);
    let r = mk("missing_pose");
    std::fs::remove_file(r.join("pose/1.txt")).unwrap();
    expect_err(frames(scannet::open(&r, &o)), "pose/1.txt", MISSING);
    let r = mk("garbage_depth");
    write_garbage(&r.join("depth/1.png"));
    expect_err(frames(scannet::open(&r, &o)), "depth/1.png", CORRUPT);
    let r = mk("depth_size");
    write_u16(&r.join("depth/1.png"), 10, 8, |_, _| 1);
    expect_err(frames(scannet::open(&r, &o)), "depth/1.png", MISMATCH);
    let r = mk("odd_color");
    write_rgb(&r.join("color/1.jpg"), 20, 16);
    expect_err(frames(scannet::open(&r, &o)), "color/1.jpg", MISMATCH);
    let r = mk("no_color");
    std::fs::remove_dir_all(r.join("color")).unwrap();
    std::fs::create_dir_all(r.join("color")).unwrap();
    expect_err(frames(scannet::open(&r, &o)), "color", MISSING);
}

fn fake_generic(root: &Path, stems: &[&str]) {
    for s in stems {
        write_rgb(&root.join(format!("rgb/{s}.png")), 10, 6);
        write_u16(&root.join(format!("depth/{s}.png")), 10, 6, |x, _| {
            100 * x as u16
        });
    }
    std::fs::write(
        root.join("camera.toml"),
        "fx=8\nfy=8\ncx=4.5\ncy=2.5\nwidth=10\nheight=6\ndepth_scale=1000\n",
    )
    .unwrap();
}

#[test]
fn generic_folder_with_priors_and_semantics() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("shots");
    fake_generic(&root, &["b", "a", "c"]);
    std::fs::write(root.join("groundtruth.txt"), "1 5 0 0 0 0 0 1\n").unwrap();
    write_exr(&root.join("prior/depth/a.exr"), 10, 6, |x, _| x as f32);
    write_u16(&root.join("semantic/regions/b.png"), 10, 6, |x, _| {
        if x < 5 { 0 } else { 65535 }
    });
    write_npy_f32(
        &root.join("semantic/features/b.npy"),
        &[1, 3],
        &[1.0, 2.0, 3.0],
    );
    assert_eq!(detect_layout(&root).unwrap(), Layout::Generic);
    let f: Vec<Frame> = open_sequence(&root, &OpenOptions::default())
        .unwrap()
        .map(|f| f.unwrap())
        .collect();
    // Sorted by name; stems are not numbers so timestamps are positions.
    let names: Vec<String> = f
        .iter()
        .map(|f| f.source.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["a.png", "b.png", "c.png"]);
    assert_eq!(
        f.iter().map(|f| f.timestamp).collect::<Vec<_>>(),
        vec![0.0, 1.0, 2.0]
    );
    assert_eq!(f[1].gt_pose, Some(Pose::translation(5.0, 0.0, 0.0)));
    assert_eq!(f[0].depth.as_ref().unwrap().get(3, 0), 0.3);
    assert_eq!(
        f[0].prior
            .as_ref()
            .unwrap()
            .depth
            .as_ref()
            .unwrap()
            .get(7, 2),
        7.0
    );
    assert!(f[1].prior.is_none() && f[0].semantic.is_none());
    assert!(matches!(
        f[1].semantic,
        Some(crate::io::frame::SemanticInput::Regions { dim: 3, .. })
    ));
    // Options switch the extras off.
    let o = OpenOptions {
        load_priors: false,
        load_semantics: false,
        ..Default::default()
    };
    let g = frames(generic::open(&root, &o)).unwrap();
    assert!(g.iter().all(|f| f.prior.is_none() && f.semantic.is_none()));
    // Numeric stems give timestamps.
    let num = dir.path().join("num");
    fake_generic(&num, &["10.5", "11.25"]);
    let n = frames(generic::open(&num, &OpenOptions::default())).unwrap();
    assert_eq!(
        n.iter().map(|f| f.timestamp).collect::<Vec<_>>(),
        vec![10.5, 11.25]
    );
}

#[test]
fn generic_bad_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let mk = |name: &str| {
        let r = dir.path().join(name);
        fake_generic(&r, &["0", "1"]);
        r
    };
    let o = OpenOptions::default();
    let r = mk("no_toml");
    std::fs::remove_file(r.join("camera.toml")).unwrap();
    expect_err(frames(generic::open(&r, &o)), "camera.toml", MISSING);
    let r = mk("bad_toml");
    std::fs::write(
        r.join("camera.toml"),
        "fx=8\nfy=8\ncx=4.5\ncy=2.5\nwidth=0\nheight=6\n",
    )
    .unwrap();
    expect_err(frames(generic::open(&r, &o)), "camera.toml", INVALID);
    let r = mk("missing_depth");
    std::fs::remove_file(r.join("depth/1.png")).unwrap();
    expect_err(frames(generic::open(&r, &o)), "depth/1.png", MISSING);
    let r = mk("size");
    write_rgb(&r.join("rgb/1.png"), 9, 6);
    expect_err(frames(generic::open(&r, &o)), "rgb/1.png", MISMATCH);
    let r = mk("prior_size");
    write_exr(&r.join("prior/depth/0.exr"), 5, 3, |_, _| 1.0);
    expect_err(frames(generic::open(&r, &o)), "prior/depth/0.exr", MISMATCH);
    let r = mk("nan_features");
    write_u16(&r.join("semantic/regions/1.png"), 10, 6, |_, _| 0);
    write_npy_f32(
        &r.join("semantic/features/1.npy"),
        &[1, 2],
        &[f32::NAN, 0.0],
    );
    expect_err(
        frames(generic::open(&r, &o)),
        "semantic/features/1.npy",
        INVALID,
    );
    let r = mk("empty");
    std::fs::remove_dir_all(r.join("rgb")).unwrap();
    expect_err(frames(generic::open(&r, &o)), "empty", MISSING);
}

#[test]
fn detection_and_options() {
    let dir = tempfile::tempdir().unwrap();
    let nothing = dir.path().join("nothing");
    std::fs::create_dir_all(&nothing).unwrap();
    let e = open_sequence(&nothing, &OpenOptions::default())
        .err()
        .unwrap();
    assert!(matches!(e, Error::Invalid { .. }));
    for what in [
        "rgb.txt",
        "traj.txt",
        "intrinsic",
        "camera.toml",
        ".mcap",
        "nothing",
    ] {
        assert!(e.to_string().contains(what), "{e} should mention {what}");
    }
    let e = open_sequence(&dir.path().join("absent"), &OpenOptions::default())
        .err()
        .unwrap();
    assert!(matches!(e, Error::Missing { .. }) && e.to_string().contains("absent"));
    // MCAP: a file, or a folder holding exactly one.
    let bag = dir.path().join("bag");
    std::fs::create_dir_all(&bag).unwrap();
    std::fs::write(bag.join("run.mcap"), b"").unwrap();
    assert_eq!(detect_layout(&bag).unwrap(), Layout::Mcap);
    assert_eq!(detect_layout(&bag.join("run.mcap")).unwrap(), Layout::Mcap);
    let e = open_sequence(&bag, &OpenOptions::default()).err().unwrap();
    // Detection hands the folder's one file to the MCAP reader, which finds it empty.
    assert!(
        matches!(e, Error::Corrupt { .. }) && e.to_string().contains("run.mcap"),
        "{e:?}"
    );
    std::fs::write(bag.join("other.mcap"), b"").unwrap();
    assert!(detect_layout(&bag).is_err());
    // Bad options are config errors.
    let root = dir.path().join("g");
    fake_generic(&root, &["0"]);
    for o in [
        OpenOptions {
            stride: 0,
            ..Default::default()
        },
        OpenOptions {
            max_frames: Some(0),
            ..Default::default()
        },
        OpenOptions {
            depth_scale: Some(-1.0),
            ..Default::default()
        },
        OpenOptions {
            max_dt: f64::NAN,
            ..Default::default()
        },
    ] {
        assert!(matches!(
            open_sequence(&root, &o).err().unwrap(),
            Error::Config(_)
        ));
    }
}

#[test]
fn sequences_are_send_and_stream() {
    fn assert_send<T: Send>(_: &T) {}
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("g");
    fake_generic(&root, &["0", "1", "2", "3"]);
    let mut seq = open_sequence(
        &root,
        &OpenOptions {
            prefetch: 1,
            ..Default::default()
        },
    )
    .unwrap();
    assert_send(&seq);
    assert_eq!(seq.len_hint(), Some(4));
    let first = seq.next().unwrap().unwrap();
    assert_eq!(first.index, 0);
    // Consumed on another thread.
    let rest = std::thread::spawn(move || seq.map(|f| f.unwrap().index).collect::<Vec<_>>())
        .join()
        .unwrap();
    assert_eq!(rest, vec![1, 2, 3]);
}
