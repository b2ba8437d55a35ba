//! evo agreement on the shared TUM trajectories, exact recovery of known transforms, and bad
//! inputs for the trajectory evaluation.

use super::*;
use nalgebra::{Translation3, UnitQuaternion};
use std::path::PathBuf;

fn data(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel)
}

fn close(got: f64, want: f64, tol: f64, what: &str) {
    assert!((got - want).abs() < tol, "{what}: got {got}, want {want}");
}

fn assert_stats(s: &Stats, want: [f64; 7], tol: f64) {
    let [rmse, mean, median, std, min, max, sse] = want;
    close(s.rmse, rmse, tol, "rmse");
    close(s.mean, mean, tol, "mean");
    close(s.median, median, tol, "median");
    close(s.std, std, tol, "std");
    close(s.min, min, tol, "min");
    close(s.max, max, tol, "max");
    close(s.sse, sse, tol, "sse");
}

/// The README's headline number: `evo_ape tum groundtruth.txt freiburg1_xyz-rgbdslam.txt -a`
/// prints rmse 0.013470 (evo 1.38.1).
#[test]
fn fr1_xyz_rgbdslam_matches_evo_se3() {
    let r = evaluate_files(
        &data("tum_fr1_xyz/groundtruth.txt"),
        &data("trajectories/freiburg1_xyz-rgbdslam.txt"),
        Alignment::Se3,
        DEFAULT_MAX_DIFF,
    )
    .unwrap();
    assert!((r.ate.rmse - 0.013470).abs() < 5e-7, "rmse {}", r.ate.rmse);
    // Full-precision values from evo 1.38.1 (Python 3.11, numpy 2.4.6) through its API, the
    // same steps as `evo_ape tum GT EST -a` / `evo_rpe tum GT EST -a [-r angle_deg]`:
    //   ref, est = sync.associate_trajectories(ref, est, max_diff=0.01)
    //   est.align(ref, correct_scale=False); APE(translation_part) / RPE(delta=1 frames)
    //   .get_all_statistics()
    assert_eq!(r.matched, 785);
    assert_stats(
        &r.ate,
        [
            0.013470088849733695,
            0.012024498709110232,
            0.011183186775061079,
            0.006070809205890624,
            0.0009550461813178077,
            0.03475954589500904,
            0.14243298549148023,
        ],
        1e-9,
    );
    let rpe_t = r.rpe_trans.unwrap();
    assert_eq!(rpe_t.count, 784);
    assert_stats(
        &rpe_t,
        [
            0.005764370848928318,
            0.004815609470203963,
            0.0041388577993644255,
            0.003168260834346895,
            0.00017106115346215636,
            0.020865814532330103,
            0.02605072948663607,
        ],
        1e-9,
    );
    assert_stats(
        &r.rpe_rot_deg.unwrap(),
        [
            0.3536131610447985,
            0.3003065811400405,
            0.2621389996694454,
            0.1867035751882509,
            0.01693714352371137,
            1.6332960623334538,
            98.03313784865017,
        ],
        1e-7,
    );
}

/// evo 1.38.1: `evo_ape tum tum_fr1_xyz/groundtruth.txt freiburg1_xyz-rgbdslam.txt` (no
/// alignment), full precision through the API as above.
#[test]
fn fr1_xyz_rgbdslam_matches_evo_unaligned() {
    let r = evaluate_files(
        &data("tum_fr1_xyz/groundtruth.txt"),
        &data("trajectories/freiburg1_xyz-rgbdslam.txt"),
        Alignment::None,
        DEFAULT_MAX_DIFF,
    )
    .unwrap();
    assert_stats(
        &r.ate,
        [
            0.020079418378506592,
            0.01806251843069654,
            0.016517756173282168,
            0.008770887660884508,
            0.0012561023047507462,
            0.04328943388403233,
            0.31649868829899996,
        ],
        1e-9,
    );
}

/// evo 1.38.1: `evo_ape tum fr2_desk_groundtruth.txt fr2_desk_ORB.txt -a --correct_scale`
/// prints rmse 0.006123, and `evo_rpe ... -a --correct_scale` (translation); full precision
/// through the API as above with `correct_scale=True`.
#[test]
fn fr2_desk_orb_matches_evo_sim3() {
    let r = evaluate_files(
        &data("trajectories/fr2_desk_groundtruth.txt"),
        &data("trajectories/fr2_desk_ORB.txt"),
        Alignment::Sim3,
        DEFAULT_MAX_DIFF,
    )
    .unwrap();
    assert_eq!(r.matched, 2174);
    assert!((r.ate.rmse - 0.006123).abs() < 5e-7);
    assert_stats(
        &r.ate,
        [
            0.006123163030157291,
            0.005586197318706158,
            0.005305225075852879,
            0.0025074937707530087,
            0.0001897958096084112,
            0.021476785562787627,
            0.08151005482370602,
        ],
        1e-9,
    );
    assert_stats(
        &r.rpe_trans.unwrap(),
        [
            0.0034850168908881897,
            0.003030382999787305,
            0.002745520871261639,
            0.0017210815217112991,
            0.00013944393314187028,
            0.020907743940872473,
            0.026391829751803215,
        ],
        1e-9,
    );
    // SE(3) on the same pair (evo 1.38.1 `-a`): rmse 0.008118977562045396.
    let se3 = evaluate_files(
        &data("trajectories/fr2_desk_groundtruth.txt"),
        &data("trajectories/fr2_desk_ORB.txt"),
        Alignment::Se3,
        DEFAULT_MAX_DIFF,
    )
    .unwrap();
    close(se3.ate.rmse, 0.008118977562045396, 1e-9, "se3 rmse");
}

/// A wiggly synthetic path with rotations, so alignment has a well-posed answer.
fn synthetic(n: usize) -> Trajectory {
    let mut t = Trajectory::default();
    for i in 0..n {
        let a = i as f64 * 0.1;
        t.stamps.push(1.0 + i as f64 * 0.033);
        t.poses.push(Pose::from_parts(
            Translation3::new(
                a.cos() * 2.0,
                (2.0 * a).sin(),
                0.3 * a + 0.1 * (3.0 * a).cos(),
            ),
            UnitQuaternion::from_euler_angles(0.1 * a, 0.2 * a.sin(), a),
        ));
    }
    t
}

fn transformed(t: &Trajectory, g: &Sim3) -> Trajectory {
    // The inverse of what evaluation applies, so the estimate must be mapped back by `g`.
    let rinv = g.rotation.transpose();
    let mut out = t.clone();
    for p in &mut out.poses {
        let tr = rinv * (p.translation.vector - g.translation) / g.scale;
        let rot = nalgebra::UnitQuaternion::from_matrix(&rinv) * p.rotation;
        *p = Pose::from_parts(tr.into(), rot);
    }
    out
}

#[test]
fn known_transforms_are_recovered_exactly() {
    let gt = synthetic(60);
    let r = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.9).into_inner();
    let g = Sim3 {
        rotation: r,
        translation: Vector3::new(1.0, -2.0, 0.5),
        scale: 2.5,
    };
    let est = transformed(&gt, &g);
    let sim = evaluate(&gt, &est, Alignment::Sim3, 0.01, Path::new("e")).unwrap();
    assert!(sim.ate.max < 1e-9, "{:?}", sim.ate);
    assert!((sim.transform.scale - 2.5).abs() < 1e-9);
    assert!((sim.transform.rotation - r).norm() < 1e-9);
    assert!(sim.rpe_trans.unwrap().max < 1e-9);
    assert!(sim.rpe_rot_deg.unwrap().max < 1e-6);
    // SE(3) cannot absorb the scale; a rigid transform alone it recovers exactly.
    let se3 = evaluate(&gt, &est, Alignment::Se3, 0.01, Path::new("e")).unwrap();
    assert!(se3.ate.rmse > 0.1);
    let rigid = transformed(&gt, &Sim3 { scale: 1.0, ..g });
    let se3 = evaluate(&gt, &rigid, Alignment::Se3, 0.01, Path::new("e")).unwrap();
    assert!(se3.ate.max < 1e-9 && (se3.transform.scale - 1.0).abs() == 0.0);
    // Unaligned, the error is exactly the distance the transform moved each point.
    let none = evaluate(&gt, &rigid, Alignment::None, 0.01, Path::new("e")).unwrap();
    let want = (rigid.poses[7].translation.vector - gt.poses[7].translation.vector).norm();
    assert!((none.ate_errors[7] - want).abs() < 1e-12);
}

#[test]
fn association_follows_evo() {
    let mk = |stamps: &[f64]| Trajectory {
        stamps: stamps.to_vec(),
        poses: vec![Pose::identity(); stamps.len()],
    };
    let gt = mk(&[1.0, 1.01, 1.02, 1.03, 1.04, 1.05, 1.06]);
    // 1.004 → 1.0; 1.025 is a tie between 1.02 and 1.03 → earlier; 1.2 too far.
    let est = mk(&[0.5, 1.004, 1.025, 1.2]);
    let a = associate(&gt, &est, 0.01);
    assert_eq!(a.estimate, vec![1, 2]);
    assert_eq!(a.reference, vec![0, 2]);
    // Swapping roles gives the same pairs (the shorter one drives the search).
    let b = associate(&est, &gt, 0.01);
    assert_eq!(b.reference, a.estimate);
    assert_eq!(b.estimate, a.reference);
    let far = mk(&[10.0, 11.0, 12.0]);
    let e = evaluate(&gt, &far, Alignment::Se3, 0.01, Path::new("est.txt")).unwrap_err();
    assert!(
        e.to_string().contains("est.txt") && e.to_string().contains("no timestamps"),
        "{e}"
    );
    // Identity poses cannot be aligned: degenerate, an error and no panic.
    let e = evaluate(&gt, &gt, Alignment::Sim3, 0.01, Path::new("est.txt")).unwrap_err();
    assert!(e.to_string().contains("degenerate"), "{e}");
    assert!(evaluate(&gt, &gt, Alignment::None, f64::NAN, Path::new("e")).is_err());
    let mut unsorted = gt.clone();
    unsorted.stamps.swap(0, 3);
    assert!(evaluate(&gt, &unsorted, Alignment::None, 0.01, Path::new("e")).is_err());
}

#[test]
fn stats_match_numpy_definitions() {
    let s = Stats::from_errors(&[3.0, 1.0, 4.0, 2.0]).unwrap();
    assert_eq!(
        (s.median, s.min, s.max, s.sse, s.mean),
        (2.5, 1.0, 4.0, 30.0, 2.5)
    );
    assert!((s.std - 1.25f64.sqrt()).abs() < 1e-15);
    assert!((s.rmse - 7.5f64.sqrt()).abs() < 1e-15);
    assert_eq!(Stats::from_errors(&[2.0, 9.0, 1.0]).unwrap().median, 2.0);
    assert!(Stats::from_errors(&[]).is_none());
}

#[test]
fn eval_reader_accepts_repeats_rejects_bad() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.txt");
    std::fs::write(&p, "1 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n").unwrap();
    assert_eq!(read_tum_for_eval(&p).unwrap().len(), 3);
    for (bad, needle) in [
        ("2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n", "line 2"),
        ("# c\n1 0 0 0 0 0 0 1\n2 0 0 0 0 0 x 1\n", "line 3"),
        ("# only a comment\n", "no poses"),
        ("1 0 0 0 0 0 0 1\n2 0 0 nan 0 0 0 1\n", "line 2"),
    ] {
        std::fs::write(&p, bad).unwrap();
        let e = read_tum_for_eval(&p).unwrap_err().to_string();
        assert!(e.contains("t.txt") && e.contains(needle), "{e}");
    }
}

#[test]
fn missing_files_are_named() {
    let e = evaluate_files(
        Path::new("/nonexistent/gt.txt"),
        Path::new("x"),
        Alignment::Se3,
        0.01,
    )
    .unwrap_err();
    assert!(e.to_string().contains("/nonexistent/gt.txt"));
}
