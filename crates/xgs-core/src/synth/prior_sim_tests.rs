//! Simulated priors: statistics of one frame, the write → `open_sequence(prior_dir)` round trip
//! on every layout and on the real fr1/xyz excerpt (distorted camera), and bad input.

use std::path::PathBuf;

use super::*;
use crate::synth::{SynthConfig, write_scene_as};

fn scene(dir: &Path, layout: Layout) {
    let cfg = SynthConfig {
        frames: 4,
        ..SynthConfig::with_size(32, 24)
    };
    write_scene_as(dir, &cfg, layout).unwrap();
}

fn frames(seq: &Path, opts: &OpenOptions) -> Vec<Frame> {
    open_sequence(seq, opts)
        .unwrap()
        .map(|f| f.unwrap())
        .collect()
}

fn with_prior(dir: &Path) -> OpenOptions {
    OpenOptions {
        prior_dir: Some(dir.to_path_buf()),
        ..OpenOptions::default()
    }
}

fn fr1() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/tum_fr1_xyz")
}

#[test]
fn depth_has_the_configured_scale_and_noise() {
    let n = 20_000;
    let frame = Frame {
        index: 0,
        timestamp: 1.0,
        rgb: image::RgbImage::new(200, 100),
        depth: Some(DepthImage {
            width: 200,
            height: 100,
            data: (0..n)
                .map(|i| {
                    if i % 10 == 0 {
                        0.0
                    } else {
                        1.0 + (i % 7) as f32
                    }
                })
                .collect(),
        }),
        gt_pose: None,
        prior: None,
        semantic: None,
        source: PathBuf::from("x.png"),
        observed: None,
    };
    let cfg = SimPriorConfig {
        scale: 1.1,
        noise: 0.03,
        ..SimPriorConfig::default()
    };
    let p = simulate_prior(&frame, &cfg, &mut StdRng::seed_from_u64(1)).unwrap();
    assert!(p.pose.is_none() && p.confidence.is_none());
    let (src, got) = (&frame.depth.unwrap().data, p.depth.unwrap().data);
    let ratios: Vec<f64> = src
        .iter()
        .zip(&got)
        .filter_map(|(&s, &g)| {
            if s == 0.0 {
                assert_eq!(g, 0.0, "invalid stays invalid");
                None
            } else {
                Some(g as f64 / s as f64)
            }
        })
        .collect();
    let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
    let sd = (ratios.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / ratios.len() as f64).sqrt();
    assert!((mean - 1.1).abs() < 0.002, "mean ratio {mean}");
    assert!((sd / 1.1 - 0.03).abs() < 0.002, "relative sd {}", sd / 1.1);
}

#[test]
fn pose_is_scaled_ground_truth_plus_noise() {
    let gt = Pose::from_parts(
        nalgebra::Translation3::new(1.0, -2.0, 0.5),
        nalgebra::UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
    );
    let frame = Frame {
        index: 0,
        timestamp: 0.0,
        rgb: image::RgbImage::new(1, 1),
        depth: None,
        gt_pose: Some(gt),
        prior: None,
        semantic: None,
        source: PathBuf::from("x.png"),
        observed: None,
    };
    let exact = SimPriorConfig {
        scale: 2.0,
        ..SimPriorConfig::default()
    };
    let mut rng = StdRng::seed_from_u64(3);
    let p = simulate_prior(&frame, &exact, &mut rng)
        .unwrap()
        .pose
        .unwrap();
    assert!((p.translation.vector - 2.0 * gt.translation.vector).norm() < 1e-12);
    assert!(p.rotation.angle_to(&gt.rotation) < 1e-12);
    let noisy = SimPriorConfig {
        scale: 1.0,
        pose_noise_m: 0.01,
        pose_noise_rad: 0.02,
        ..SimPriorConfig::default()
    };
    let (mut dt, mut dr) = (0.0, 0.0);
    let k = 2000;
    for _ in 0..k {
        let p = simulate_prior(&frame, &noisy, &mut rng)
            .unwrap()
            .pose
            .unwrap();
        dt += (p.translation.vector - gt.translation.vector).norm_squared();
        dr += p.rotation.angle_to(&gt.rotation).powi(2);
    }
    // Three axes of variance σ² each.
    let (rt, rr) = ((dt / k as f64 / 3.0).sqrt(), (dr / k as f64 / 3.0).sqrt());
    assert!((rt - 0.01).abs() < 0.001, "translation σ {rt}");
    assert!((rr - 0.02).abs() < 0.002, "rotation σ {rr}");
    let none = Frame {
        gt_pose: None,
        ..frame
    };
    assert!(simulate_prior(&none, &noisy, &mut rng).is_none());
}

#[test]
fn round_trip_through_prior_dir_on_every_layout() {
    let cfg = SimPriorConfig {
        pose_noise_m: 0.01,
        pose_noise_rad: 0.01,
        seed: 7,
        ..SimPriorConfig::default()
    };
    for layout in [
        Layout::Tum,
        Layout::Replica,
        Layout::ScanNet,
        Layout::Generic,
    ] {
        let root = tempfile::tempdir().unwrap();
        let (seq, pdir) = (root.path().join("seq"), root.path().join("elsewhere/prior"));
        scene(&seq, layout);
        let s = write_simulated_prior(&seq, &pdir, &cfg).unwrap();
        assert_eq!((s.frames, s.depth_maps, s.poses), (4, 4, 4), "{layout}");
        let marker = std::fs::read_to_string(pdir.join(MARKER)).unwrap();
        assert!(marker.starts_with("SIMULATED") && marker.contains("scale = 1.05"));
        // The same draws, in the same order, as the writer made.
        let mut rng = StdRng::seed_from_u64(cfg.seed);
        let plain = frames(&seq, &OpenOptions::default());
        assert!(
            plain.iter().all(|f| f.prior.is_none()),
            "nothing in <root>/prior"
        );
        for f in frames(&seq, &with_prior(&pdir)) {
            let want = simulate_prior(&f, &cfg, &mut rng).unwrap();
            let got = f.prior.as_ref().expect("prior attached");
            assert_eq!(
                got.depth, want.depth,
                "{layout} frame {}: EXR is f32",
                f.index
            );
            let (g, w) = (got.pose.unwrap(), want.pose.unwrap());
            assert!((g.translation.vector - w.translation.vector).norm() < 1e-8);
            assert!(g.rotation.angle_to(&w.rotation) < 1e-8);
            let gt = f.gt_pose.unwrap();
            assert!((g.translation.vector - gt.translation.vector).norm() > 1e-4);
        }
        // Turning priors off wins over a named folder.
        let off = OpenOptions {
            load_priors: false,
            ..with_prior(&pdir)
        };
        assert!(frames(&seq, &off).iter().all(|f| f.prior.is_none()));
    }
}

#[test]
fn distorted_real_sequence_gets_priors_remapped_like_its_depth() {
    let root = tempfile::tempdir().unwrap();
    let pdir = root.path().join("prior");
    let cfg = SimPriorConfig {
        scale: 1.25,
        noise: 0.0,
        ..SimPriorConfig::default()
    };
    let sel = OpenOptions {
        max_frames: Some(3),
        ..OpenOptions::default()
    };
    let s = write_simulated_prior_with(&fr1(), &pdir, &cfg, &sel).unwrap();
    assert_eq!((s.frames, s.depth_maps, s.poses), (3, 3, 3));
    let opts = OpenOptions {
        prior_dir: Some(pdir.clone()),
        ..sel
    };
    let got = frames(&fr1(), &opts);
    assert_eq!(got.len(), 3);
    for f in got {
        // Undistorted on reading, like the sensor depth: simulating from undistorted depth
        // would have undistorted twice and moved every edge.
        let (d, p) = (f.depth.unwrap(), f.prior.unwrap().depth.unwrap());
        assert_eq!((p.width, p.height), (640, 480));
        let mut valid = 0;
        for (&a, &b) in d.data.iter().zip(&p.data) {
            assert!(
                (b as f64 - a as f64 * 1.25).abs() <= 1e-5 * a as f64,
                "{a} {b}"
            );
            valid += (a > 0.0) as usize;
        }
        assert!(valid > 100_000);
    }
}

#[test]
fn bad_prior_dir_and_bad_inputs_name_the_problem() {
    let root = tempfile::tempdir().unwrap();
    let seq = root.path().join("seq");
    scene(&seq, Layout::Tum);
    let missing = root.path().join("no/such/prior");
    let e = open_sequence(&seq, &with_prior(&missing)).err().unwrap();
    assert!(matches!(e, Error::Missing { .. }), "{e}");
    assert!(e.to_string().contains("no/such/prior"), "{e}");
    let bad = root.path().join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::write(bad.join("poses.txt"), "1.0 2 3\n").unwrap();
    let e = open_sequence(&seq, &with_prior(&bad)).err().unwrap();
    assert!(e.to_string().contains("bad/poses.txt"), "{e}");
    for cfg in [
        SimPriorConfig {
            scale: 0.0,
            ..SimPriorConfig::default()
        },
        SimPriorConfig {
            noise: f64::NAN,
            ..SimPriorConfig::default()
        },
        SimPriorConfig {
            pose_noise_rad: -1.0,
            ..SimPriorConfig::default()
        },
    ] {
        let e = write_simulated_prior(&seq, &root.path().join("p"), &cfg).unwrap_err();
        assert!(matches!(e, Error::Config(_)), "{e}");
    }
    let mcap = root.path().join("mcap");
    scene(&mcap, Layout::Mcap);
    let e = open_sequence(&mcap, &with_prior(&missing)).err().unwrap();
    assert!(matches!(e, Error::Missing { .. }), "{e}");
    assert!(e.to_string().contains("no/such/prior"), "{e}");
    let e = open_sequence(&mcap, &with_prior(&bad)).err().unwrap();
    assert!(e.to_string().contains("bad/poses.txt"), "{e}");
    let e = write_simulated_prior(&missing, &root.path().join("p"), &SimPriorConfig::default())
        .unwrap_err();
    assert!(e.to_string().contains("no/such/prior"), "{e}");
    let d = DepthImage {
        width: 3,
        height: 2,
        data: vec![1.0; 5],
    };
    let e = exr_bytes(&d, Path::new("out/x.exr")).unwrap_err();
    assert!(matches!(e, Error::Mismatch { .. }) && e.to_string().contains("x.exr"));
}
