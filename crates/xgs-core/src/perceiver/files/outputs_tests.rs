use std::path::PathBuf;

use nalgebra::{Translation3, UnitQuaternion};

use super::metrics::*;
use super::outputs::*;
use super::svg::{escape, timeline_svg, trajectory_svg};
use crate::io::trajectory::Trajectory;
use crate::se3::Pose;

fn traj(n: usize, offset: f64) -> Trajectory {
    let mut t = Trajectory::default();
    for i in 0..n {
        let a = i as f64 * 0.3;
        t.stamps.push(100.0 + i as f64 * 0.1);
        t.poses.push(Pose::from_parts(
            Translation3::new(a.cos() + offset, 0.1 * a, a.sin()),
            UnitQuaternion::from_euler_angles(0.0, a, 0.0),
        ));
    }
    t
}

fn outputs() -> RunOutputs {
    let est = traj(20, 0.0);
    let mut gt = traj(20, 0.0);
    // A known error on one pose, so ATE is non-zero.
    gt.poses[5].translation.vector.x += 0.05;
    let mut m = Metrics {
        psnr: Some(27.5),
        ssim: Some(0.91),
        fps: 31.0,
        frames: 20,
        keyframes: 3,
        gaussians: 1234,
        lost_frames: vec![7],
        ..Default::default()
    };
    m.add_time("tracking_fwd", 2.0);
    m.add_time("tracking_fwd", 4.0);
    m.add_time("semantic", 1.0);
    RunOutputs {
        keyframes: [0usize, 8, 16]
            .iter()
            .map(|&f| KeyframeRecord {
                frame: f,
                stamp: est.stamps[f],
                pose: est.poses[f],
            })
            .collect(),
        trajectory: est,
        ground_truth: Some(gt),
        metrics: m,
        renders: vec![
            PathBuf::from("renders/kf_0000.png"),
            PathBuf::from("renders/kf_0016.png"),
        ],
        render_depth_m: vec![Some((0.5, 3.0)), None],
        heldout_render: None,
        sim3: false,
    }
}

#[test]
fn sim3_ate_only_when_asked_and_it_removes_scale() {
    let tmp = tempfile::tempdir().unwrap();
    let mut out = outputs();
    // A monocular estimate: the right shape at half the scale.
    let gt = out.trajectory.clone();
    for p in &mut out.trajectory.poses {
        p.translation.vector *= 0.5;
    }
    out.ground_truth = Some(gt);
    let m = write_outputs(&tmp.path().join("se3"), &out).unwrap();
    assert_eq!(m.ate_sim3_m, None, "an RGB-D run reports SE(3) only");
    assert!(m.ate_rmse_m.unwrap() > 0.1, "{:?}", m.ate_rmse_m);
    out.sim3 = true;
    let m = write_outputs(&tmp.path().join("sim3"), &out).unwrap();
    let sim3 = m.ate_sim3_m.expect("Sim(3) ATE");
    assert!(
        sim3 < 1e-6,
        "scale is all the error, Sim(3) removes it: {sim3}"
    );
    assert!(m.ate_rmse_m.unwrap() > 0.1);
    let back = read_metrics(&tmp.path().join("sim3").join(METRICS_NAME)).unwrap();
    assert_eq!(back.ate_sim3_m, Some(sim3));
}

#[test]
fn files_exist_and_parse_back() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run/out"); // missing: created
    let out = outputs();
    let written = write_outputs(&dir, &out).unwrap();
    let t = Trajectory::read_tum(&dir.join(TRAJECTORY_NAME)).unwrap();
    assert_eq!(t.len(), 20);
    for (a, b) in t.poses.iter().zip(&out.trajectory.poses) {
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-8);
    }
    let kfs = read_keyframes(&dir.join(KEYFRAMES_NAME)).unwrap();
    assert_eq!(kfs.len(), 3);
    assert_eq!(kfs[1].frame, 8);
    assert!(
        (kfs[2].pose.translation.vector - out.keyframes[2].pose.translation.vector).norm() < 1e-8
    );
    assert!(
        kfs[2]
            .pose
            .rotation
            .angle_to(&out.keyframes[2].pose.rotation)
            < 1e-8
    );

    let m = read_metrics(&dir.join(METRICS_NAME)).unwrap();
    assert_eq!(m, written);
    let ate = ate_rmse(out.ground_truth.as_ref().unwrap(), &out.trajectory).unwrap();
    assert!(ate > 1e-3, "the perturbed pose shows: {ate}");
    assert_eq!(m.ate_rmse_m, Some(ate));
    assert_eq!(m.lost_frames, vec![7]);
    let tf = m.timings_ms["tracking_fwd"];
    assert_eq!((tf.total_ms, tf.calls), (6.0, 2));
    assert!(dir.join(REPORT_NAME).is_file());
}

#[test]
fn report_has_plot_tables_and_every_render() {
    let tmp = tempfile::tempdir().unwrap();
    let out = outputs();
    write_outputs(tmp.path(), &out).unwrap();
    let html = std::fs::read_to_string(tmp.path().join(REPORT_NAME)).unwrap();
    // The trajectory plot and the depth colour scale of the one render with a depth range.
    assert_eq!(html.matches("<svg").count(), 2);
    assert_eq!(html.matches("<polyline").count(), 2);
    assert!(html.contains("ground truth") && html.contains("estimate"));
    assert!(html.contains("x (m)") && html.contains("z (m)"));
    for r in &out.renders {
        assert!(
            html.contains(&format!("<img src=\"{}\"", r.display())),
            "{}",
            r.display()
        );
    }
    for c in COMPONENTS {
        assert!(html.contains(c), "{c}");
    }
    assert!(html.contains("semantic"));
    assert!(html.contains("27.50 dB") && html.contains("1234"));
    // No external resources.
    assert!(!html.contains("src=\"http"));
    assert!(!html.contains("https://") && !html.contains("<script"));
}

#[test]
fn without_ground_truth_one_polyline_and_no_ate() {
    let tmp = tempfile::tempdir().unwrap();
    let mut out = outputs();
    out.ground_truth = None;
    out.metrics.fps = f64::NAN; // sanitised to 0, still parses back
    let m = write_outputs(tmp.path(), &out).unwrap();
    assert_eq!(m.ate_rmse_m, None);
    assert_eq!(
        read_metrics(&tmp.path().join(METRICS_NAME)).unwrap().fps,
        0.0
    );
    let html = std::fs::read_to_string(tmp.path().join(REPORT_NAME)).unwrap();
    assert_eq!(html.matches("<polyline").count(), 1);
}

#[test]
fn plot_points_stay_inside_the_svg() {
    let svg = trajectory_svg(&traj(30, 5.0), Some(&traj(30, -5.0)));
    let pts = svg.split("points=\"").skip(1).flat_map(|s| {
        s.split('"')
            .next()
            .unwrap_or("")
            .split_whitespace()
            .map(str::to_string)
            .collect::<Vec<_>>()
    });
    let mut n = 0;
    for p in pts {
        let (x, y) = p.split_once(',').unwrap();
        let (x, y): (f64, f64) = (x.parse().unwrap(), y.parse().unwrap());
        assert!(
            (0.0..=640.0).contains(&x) && (0.0..=480.0).contains(&y),
            "{p}"
        );
        n += 1;
    }
    assert_eq!(n, 60);
    // A single static pose still renders.
    assert!(trajectory_svg(&traj(1, 0.0), None).contains("<polyline"));
}

#[test]
fn render_names_are_escaped() {
    assert_eq!(escape("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c&#39;");
    let mut out = outputs();
    out.renders = vec![PathBuf::from("renders/x\"<y>.png")];
    let tmp = tempfile::tempdir().unwrap();
    write_outputs(tmp.path(), &out).unwrap();
    let html = std::fs::read_to_string(tmp.path().join(REPORT_NAME)).unwrap();
    assert!(html.contains("renders/x&quot;&lt;y&gt;.png") && !html.contains("x\"<y>"));
}

#[test]
fn failed_write_leaves_no_partial_file() {
    let tmp = tempfile::tempdir().unwrap();
    // metrics.json is a non-empty folder: the rename onto it fails.
    std::fs::create_dir_all(tmp.path().join(METRICS_NAME).join("x")).unwrap();
    let e = write_outputs(tmp.path(), &outputs()).unwrap_err();
    assert_eq!(e.path(), Some(tmp.path().join(METRICS_NAME).as_path()));
    let names: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "{names:?}");
    assert!(!tmp.path().join(REPORT_NAME).exists());
}

#[test]
fn bad_keyframes_and_metrics_files_name_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, text) in [
        ("short.txt", "0 1.0 0 0 0 0 0 0\n"),
        ("nan.txt", "0 1.0 nan 0 0 0 0 0 1\n"),
        ("frame.txt", "x 1.0 0 0 0 0 0 0 1\n"),
        ("zeroq.txt", "0 1.0 0 0 0 0 0 0 0\n"),
    ] {
        let p = tmp.path().join(name);
        std::fs::write(&p, text).unwrap();
        let e = read_keyframes(&p).unwrap_err();
        assert_eq!(e.path(), Some(p.as_path()), "{name}");
    }
    let p = tmp.path().join("m.json");
    std::fs::write(&p, "{\"fps\": 3").unwrap();
    assert_eq!(read_metrics(&p).unwrap_err().path(), Some(p.as_path()));
    let missing = tmp.path().join("none.json");
    assert!(matches!(
        read_metrics(&missing),
        Err(crate::Error::Missing { .. })
    ));
}

#[test]
fn report_shows_the_metrics_notes_escaped() {
    let mut m = Metrics::default();
    m.notes
        .push("prior: SIMULATED <from sensor depth>".to_string());
    let html = super::report::report_html(&traj(3, 0.0), None, &m, &[]);
    assert!(
        html.contains("<li>prior: SIMULATED &lt;from sensor depth&gt;</li>"),
        "{html}"
    );
}

#[test]
fn timeline_has_a_lane_per_thread_and_a_bar_per_event() {
    use crate::perceiver::files::metrics::TimelineEvent;
    assert_eq!(timeline_svg(&[]), None);
    let ev = |thread: &str, what: &str, a: f64, b: f64| TimelineEvent {
        thread: thread.into(),
        what: what.into(),
        start_ms: a,
        end_ms: b,
    };
    let svg = timeline_svg(&[
        ev("tracking", "frame 1", 0.0, 10.0),
        ev("tracking", "frame <2>", 12.0, 20.0),
        ev("mapping", "keyframe 0: 50 iterations", 5.0, 900.0),
        ev("mapping", "bad", f64::NAN, 1.0),
    ])
    .unwrap();
    assert_eq!(svg.matches("<title>").count(), 3, "{svg}");
    assert!(svg.contains("frame &lt;2&gt;"));
    assert!(svg.contains(">tracking<") && svg.contains(">mapping<"));
}

/// Metrics read back equal the metrics written, to the last bit (serde_json's default float
/// parser is not correctly rounded: 0.0038659271302812197 came back one ulp off).
#[test]
fn metrics_round_trip_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("metrics.json");
    let mut rng = 0x9e37_79b9_7f4a_7c15u64;
    for v in [0.0038659271302812197, 0.1 + 0.2, 1e-300, 22.099840371308836]
        .into_iter()
        .chain((0..200).map(|_| {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64 * 0.05
        }))
    {
        let m = Metrics {
            ate_rmse_m: Some(v),
            psnr: Some(v * 1000.0),
            ..Default::default()
        };
        std::fs::write(&path, serde_json::to_string(&m).unwrap()).unwrap();
        let back = read_metrics(&path).unwrap();
        assert_eq!(back.ate_rmse_m, Some(v));
        assert_eq!(back.psnr, Some(v * 1000.0));
    }
}
