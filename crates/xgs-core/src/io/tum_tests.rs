//! TUM reader tests: the real fr1/xyz excerpt in shared/data, and bad inputs in a tempdir.

use super::*;
use crate::camera::Undistorter;
use crate::io::images::test_util::*;
use crate::io::{Frame, Sequence, open_sequence};

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/tum_fr1_xyz")
}

fn collect(seq: impl Sequence) -> Vec<Frame> {
    seq.map(|f| f.unwrap()).collect()
}

#[test]
fn real_fr1_xyz() {
    let root = data_dir();
    let seq = open(&root, &OpenOptions::default()).unwrap();
    assert_eq!(seq.layout(), Layout::Tum);
    // Undistorted output: the sequence reports a pinhole camera.
    assert_eq!(*seq.intrinsics(), FR1.pinhole());
    let len = seq.len_hint().unwrap();
    let frames = collect(seq);
    assert_eq!(frames.len(), len);

    // Count: brute force over the lists, independent of `associate`'s candidate search.
    let rgb = parse_list(
        &std::fs::read_to_string(root.join("rgb.txt")).unwrap(),
        Path::new("rgb"),
    )
    .unwrap();
    let depth = parse_list(
        &std::fs::read_to_string(root.join("depth.txt")).unwrap(),
        Path::new("d"),
    )
    .unwrap();
    assert_eq!((rgb.len(), depth.len()), (37, 37));
    // associate.py transliterated: all pairs under the bound, by increasing difference, each
    // stamp used once (brute force, independent of `associate`'s windowed search).
    let mut pot: Vec<(f64, f64, f64)> = Vec::new();
    for (a, _) in &rgb {
        for (b, _) in &depth {
            if (a - b).abs() < 0.02 {
                pot.push(((a - b).abs(), *a, *b));
            }
        }
    }
    pot.sort_by(|x, y| x.partial_cmp(y).unwrap());
    let (mut left_a, mut left_b): (Vec<f64>, Vec<f64>) = (
        rgb.iter().map(|r| r.0).collect(),
        depth.iter().map(|d| d.0).collect(),
    );
    let mut expected = Vec::new();
    for (_, a, b) in pot {
        if left_a.contains(&a) && left_b.contains(&b) {
            left_a.retain(|&x| x != a);
            left_b.retain(|&x| x != b);
            expected.push(a);
        }
    }
    expected.sort_by(f64::total_cmp);
    let got: Vec<f64> = frames.iter().map(|f| f.timestamp).collect();
    assert_eq!(got, expected);
    assert!(frames.len() >= 30);

    let gt = Trajectory::read_tum(&root.join("groundtruth.txt")).unwrap();
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f.index, i);
        // Association: this frame's RGB file is the one listed at its timestamp, and a depth
        // image exists within the bound.
        let (_, name) = rgb.iter().find(|(t, _)| *t == f.timestamp).unwrap();
        assert_eq!(f.source, root.join(name));
        assert!(depth.iter().any(|(d, _)| (d - f.timestamp).abs() < 0.02));
        // Ground truth: the nearest entry of groundtruth.txt.
        let k = gt.nearest(f.timestamp, 0.02).unwrap();
        assert_eq!(f.gt_pose, Some(gt.poses[k]));
        // Depth in metres, plausible for a desk scene.
        let d = f.depth.as_ref().unwrap();
        assert_eq!(
            (d.width, d.height, f.rgb.width(), f.rgb.height()),
            (640, 480, 640, 480)
        );
        let mut valid: Vec<f32> = d.data.iter().copied().filter(|&v| v > 0.0).collect();
        assert!(
            valid.len() > d.data.len() / 2,
            "frame {i}: {} valid",
            valid.len()
        );
        valid.sort_by(f32::total_cmp);
        let median = valid[valid.len() / 2];
        assert!(
            (0.5..3.0).contains(&median),
            "frame {i}: median depth {median}"
        );
        assert!(f.prior.is_none() && f.semantic.is_none());
    }
    // Timestamps strictly increase.
    assert!(frames.windows(2).all(|w| w[0].timestamp < w[1].timestamp));

    // Undistortion ran: the first frame equals the remap of the raw file, and differs from it.
    let raw = image::open(&frames[0].source).unwrap().into_rgb8();
    let und = Undistorter::new(&FR1, Path::new("fr1")).unwrap();
    assert_eq!(
        frames[0].rgb,
        und.undistort_rgb(&raw, Path::new("x")).unwrap()
    );
    assert_ne!(frames[0].rgb, raw);
}

#[test]
fn real_fr1_raw_depth_scale_stride_and_limit() {
    let root = data_dir();
    let opts = OpenOptions {
        undistort: false,
        stride: 5,
        max_frames: Some(3),
        ..Default::default()
    };
    let seq = open_sequence(&root, &opts).unwrap();
    assert_eq!(
        seq.intrinsics().distortion,
        FR1.distortion,
        "not undistorted → distortion kept"
    );
    assert_eq!(seq.len_hint(), Some(3));
    let frames: Vec<Frame> = seq.map(|f| f.unwrap()).collect();
    let all = collect(
        open(
            &root,
            &OpenOptions {
                undistort: false,
                ..Default::default()
            },
        )
        .unwrap(),
    );
    assert_eq!(frames.len(), 3);
    for (k, f) in frames.iter().enumerate() {
        assert_eq!(f.timestamp, all[5 * k].timestamp);
        assert_eq!(f.index, k);
    }
    // Depth is exactly raw / 5000 when not undistorted.
    let f = &frames[1];
    let depth_file = {
        let depth = parse_list(
            &std::fs::read_to_string(root.join("depth.txt")).unwrap(),
            Path::new("d"),
        )
        .unwrap();
        let j = depth
            .iter()
            .map(|(t, _)| (t - f.timestamp).abs())
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap()
            .0;
        root.join(&depth[j].1)
    };
    let raw = image::open(depth_file).unwrap().into_luma16();
    let d = f.depth.as_ref().unwrap();
    for (v, r) in d.data.iter().zip(raw.as_raw()) {
        assert_eq!(*v, (f64::from(*r) / 5000.0) as f32);
    }
    // A depth_scale override applies.
    let opts = OpenOptions {
        undistort: false,
        max_frames: Some(1),
        depth_scale: Some(1000.0),
        ..Default::default()
    };
    let g = collect(open(&root, &opts).unwrap()).remove(0);
    let (a, b) = (g.depth.unwrap(), all[0].depth.clone().unwrap());
    let i = b.data.iter().position(|&v| v > 0.0).unwrap();
    assert!((a.data[i] / b.data[i] - 5.0).abs() < 1e-5);
}

#[test]
fn association_is_greedy_and_unique() {
    // 0.10 is closest to 0.105; 0.11 must then take 0.12 rather than share 0.105.
    let a = [0.10, 0.11, 0.50];
    let b = [0.105, 0.12, 0.9];
    assert_eq!(associate(&a, &b, 0.02), vec![(0, 0), (1, 1)]);
    assert_eq!(associate(&a, &b, 0.001), vec![]);
    assert_eq!(associate(&[], &b, 0.02), vec![]);
}

#[test]
fn camera_from_folder_name() {
    assert_eq!(intrinsics_for_name("rgbd_dataset_freiburg1_xyz"), Some(FR1));
    assert_eq!(intrinsics_for_name("tum_fr2_desk"), Some(FR2));
    assert_eq!(intrinsics_for_name("FR3_office"), Some(FR3));
    assert_eq!(intrinsics_for_name("my_room"), None);
}

#[test]
fn parse_list_rejects_bad_lists_and_never_panics() {
    let p = Path::new("seq/rgb.txt");
    let ok = parse_list("# c\n\n1.0 rgb/1.png\n  2.5   rgb/2.png  \n", p).unwrap();
    assert_eq!(
        ok,
        vec![
            (1.0, "rgb/1.png".to_string()),
            (2.5, "rgb/2.png".to_string())
        ]
    );
    let invalid = [
        "",
        "# only a comment\n",
        "2.0 a\n1.0 b\n",
        "1.0 a\n1.0 b\n",
        "nan a\n",
        "inf a\n",
    ];
    for text in invalid {
        let e = parse_list(text, p).unwrap_err();
        assert!(matches!(e, Error::Invalid { .. }), "{text:?}: {e}");
        assert!(e.to_string().starts_with("seq/rgb.txt"));
    }
    for text in ["1.0\n", "x a\n", "1.0 a b\n"] {
        assert!(
            matches!(parse_list(text, p), Err(Error::Corrupt { .. })),
            "{text:?}"
        );
    }
    // Arbitrary bytes: an error or a list, never a panic.
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(9);
    let alphabet = b"0123456789. \n#-+einfa/\t";
    for _ in 0..2000 {
        let n = rng.random_range(0..40);
        let s: String = (0..n)
            .map(|_| alphabet[rng.random_range(0..alphabet.len())] as char)
            .collect();
        let _ = parse_list(&s, p);
    }
}

/// A small TUM-like sequence: 3 RGB/depth pairs at 16×12 with a camera.toml.
fn fake(root: &Path) {
    std::fs::create_dir_all(root).unwrap();
    let mut rgb = String::from("# timestamp filename\n");
    let mut depth = String::new();
    for i in 0..3 {
        let t = 10.0 + i as f64 * 0.1;
        rgb.push_str(&format!("{t:.6} rgb/{i}.png\n"));
        depth.push_str(&format!("{:.6} depth/{i}.png\n", t + 0.005));
        write_rgb(&root.join(format!("rgb/{i}.png")), 16, 12);
        write_u16(&root.join(format!("depth/{i}.png")), 16, 12, |x, _| {
            5000 + x as u16 * 100
        });
    }
    std::fs::write(root.join("rgb.txt"), rgb).unwrap();
    std::fs::write(root.join("depth.txt"), depth).unwrap();
    std::fs::write(
        root.join("groundtruth.txt"),
        "10.0 1 0 0 0 0 0 1\n10.2 2 0 0 0 0 0 1\n",
    )
    .unwrap();
    std::fs::write(
        root.join("camera.toml"),
        "fx=20\nfy=20\ncx=7.5\ncy=5.5\nwidth=16\nheight=12\n",
    )
    .unwrap();
}

fn first_err(root: &Path) -> Error {
    match open(root, &OpenOptions::default()) {
        Err(e) => e,
        Ok(seq) => seq
            .filter_map(|f| f.err())
            .next()
            .expect("expected a failing frame"),
    }
}

#[test]
fn fake_sequence_with_camera_toml() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("seq");
    fake(&root);
    let frames = collect(open(&root, &OpenOptions::default()).unwrap());
    assert_eq!(frames.len(), 3);
    assert_eq!(frames[1].depth.as_ref().unwrap().get(3, 0), 1.06);
    // Ground truth within 0.02 s: frames 0 and 2; frame 1 (10.1) has none.
    assert_eq!(
        frames
            .iter()
            .map(|f| f.gt_pose.map(|p| p.translation.vector.x))
            .collect::<Vec<_>>(),
        vec![Some(1.0), None, Some(2.0)]
    );
}

#[test]
fn bad_inputs_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path();
    let check = |name: &str, change: &dyn Fn(&Path), file: &str, kind: fn(&Error) -> bool| {
        let root = base.join(name);
        fake(&root);
        change(&root);
        let e = first_err(&root);
        assert!(kind(&e), "{name}: {e}");
        assert!(
            e.to_string().contains(file),
            "{name}: {e} (should name {file})"
        );
    };
    let missing = |e: &Error| matches!(e, Error::Missing { .. });
    let corrupt = |e: &Error| matches!(e, Error::Corrupt { .. });
    let invalid = |e: &Error| matches!(e, Error::Invalid { .. });
    let mismatch = |e: &Error| matches!(e, Error::Mismatch { .. });
    check(
        "no_rgb_txt",
        &|r| std::fs::remove_file(r.join("rgb.txt")).unwrap(),
        "rgb.txt",
        missing,
    );
    check(
        "no_depth_txt",
        &|r| std::fs::remove_file(r.join("depth.txt")).unwrap(),
        "depth.txt",
        missing,
    );
    check(
        "empty_rgb",
        &|r| std::fs::write(r.join("rgb.txt"), "# nothing\n").unwrap(),
        "rgb.txt",
        invalid,
    );
    check(
        "unsorted_depth",
        &|r| std::fs::write(r.join("depth.txt"), "2 depth/0.png\n1 depth/1.png\n").unwrap(),
        "depth.txt",
        invalid,
    );
    check(
        "no_assoc",
        &|r| std::fs::write(r.join("depth.txt"), "99 depth/0.png\n").unwrap(),
        "depth.txt",
        invalid,
    );
    check(
        "missing_png",
        &|r| std::fs::remove_file(r.join("rgb/1.png")).unwrap(),
        "rgb/1.png",
        missing,
    );
    check(
        "garbage_png",
        &|r| write_garbage(&r.join("rgb/0.png")),
        "rgb/0.png",
        corrupt,
    );
    check(
        "truncated_depth",
        &|r| {
            let p = r.join("depth/0.png");
            let bytes = std::fs::read(&p).unwrap();
            std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
        },
        "depth/0.png",
        corrupt,
    );
    check(
        "size_mismatch",
        &|r| write_u16(&r.join("depth/0.png"), 8, 6, |_, _| 1),
        "depth/0.png",
        mismatch,
    );
    check(
        "rgb_vs_camera",
        &|r| write_rgb(&r.join("rgb/0.png"), 20, 12),
        "rgb/0.png",
        mismatch,
    );
    check(
        "depth_8bit",
        &|r| {
            image::GrayImage::new(16, 12)
                .save(r.join("depth/0.png"))
                .unwrap()
        },
        "depth/0.png",
        invalid,
    );
    check(
        "bad_toml",
        &|r| std::fs::write(r.join("camera.toml"), "fx = [").unwrap(),
        "camera.toml",
        corrupt,
    );
    check(
        "bad_intrinsics",
        &|r| {
            std::fs::write(
                r.join("camera.toml"),
                "fx=-20\nfy=20\ncx=7.5\ncy=5.5\nwidth=16\nheight=12\n",
            )
            .unwrap()
        },
        "camera.toml",
        invalid,
    );
    check(
        "bad_gt",
        &|r| std::fs::write(r.join("groundtruth.txt"), "10 1 2\n").unwrap(),
        "groundtruth.txt",
        corrupt,
    );
    check(
        "unknown_camera",
        &|r| std::fs::remove_file(r.join("camera.toml")).unwrap(),
        "unknown_camera",
        invalid,
    );
}

#[test]
fn priors_and_regions_follow_the_undistortion() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("seq");
    fake(&root);
    std::fs::write(
        root.join("camera.toml"),
        "fx=20\nfy=20\ncx=7.5\ncy=5.5\nwidth=16\nheight=12\ndistortion=[0.4, 0.0, 0.0, 0.0]\n",
    )
    .unwrap();
    write_exr(&root.join("prior/depth/0.exr"), 16, 12, |x, y| {
        (1 + x + 16 * y) as f32
    });
    write_u16(&root.join("semantic/regions/0.png"), 16, 12, |x, y| {
        (x + 16 * y) as u16
    });
    crate::io::semantic::tests::write_npy_f32(
        &root.join("semantic/features/0.npy"),
        &[192, 1],
        &[0.5; 192],
    );
    let seq = open(
        &root,
        &OpenOptions {
            max_frames: Some(1),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(seq.intrinsics().distortion, None);
    let f = collect(seq).remove(0);
    let k = Intrinsics {
        distortion: Some([0.4, 0.0, 0.0, 0.0, 0.0]),
        ..FR3
    };
    let k = Intrinsics {
        fx: 20.0,
        fy: 20.0,
        cx: 7.5,
        cy: 5.5,
        width: 16,
        height: 12,
        ..k
    };
    let und = Undistorter::new(&k, Path::new("c")).unwrap();
    let raw: Vec<f32> = (0..192).map(|i| (1 + i) as f32).collect();
    let prior = f.prior.unwrap().depth.unwrap();
    assert_eq!(
        prior.data,
        und.remap_nearest(&raw, 0.0, Path::new("p")).unwrap()
    );
    // Pincushion: the corners have no source pixel and become "no prediction" / background.
    assert_eq!(prior.get(0, 0), 0.0);
    assert_ne!(prior.data, raw);
    match f.semantic.unwrap() {
        crate::io::frame::SemanticInput::Regions { region_ids, .. } => {
            assert_eq!(region_ids[0], crate::io::frame::SemanticInput::BACKGROUND);
            for (o, p) in region_ids.iter().zip(&prior.data) {
                // Same nearest remap for both: id + 1 == prior value wherever there is a source.
                if *p > 0.0 {
                    assert_eq!(f32::from(*o) + 1.0, *p);
                }
            }
        }
        other => panic!("{other:?}"),
    }
}
