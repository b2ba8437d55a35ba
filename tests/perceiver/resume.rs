//! Checkpoints and `resume`: a run stopped after 3 frames leaves `checkpoint/` and no
//! outputs; resuming under another config is refused; resuming under the same config finishes
//! the sequence, keeps the poses tracked before the stop, and removes the checkpoint; resuming
//! again, with no checkpoint left, is an error naming it.

mod common;

use common::*;
use xgs_core::Error;
use xgs_core::io::Layout;
use xgs_core::io::trajectory::Trajectory;
use xgs_core::perceiver::run::RunOptions;
use xgs_core::slam::Mode;
use xgs_core::slam::checkpoint::{CHECKPOINT_DIR, read_checkpoint};

const FRAMES: usize = 6;
const STOP: usize = 3;

#[test]
fn stop_resume_and_refusals() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("seq"), &small_scene(), Layout::Tum);
    let out = tmp.path().join("out");
    let open = open_opts(FRAMES);
    let mut cfg = fast_config(Mode::Rgbd);
    cfg.output.checkpoint_every = 1;

    let stop = RunOptions {
        stop_after: Some(STOP),
        ..run_opts(&out)
    };
    run_seq(&gpu, &seq, &open, &cfg, &stop).unwrap();
    assert!(
        out.join(CHECKPOINT_DIR).is_dir(),
        "no checkpoint/ after the stop"
    );
    assert!(
        !out.join("trajectory.txt").exists(),
        "outputs written by a stopped run"
    );
    assert!(
        !out.join("metrics.json").exists(),
        "outputs written by a stopped run"
    );
    let ck = read_checkpoint(&out).unwrap();
    assert_eq!(ck.next_frame, STOP);
    assert_eq!(ck.trajectory.poses.len(), STOP);

    let resume = RunOptions {
        resume: true,
        ..run_opts(&out)
    };
    let mut other = cfg.clone();
    other.tracking.iterations += 1;
    match run_seq(&gpu, &seq, &open, &other, &resume) {
        Err(e @ Error::Mismatch { .. }) => {
            assert!(e.to_string().contains(CHECKPOINT_DIR), "{e}")
        }
        r => panic!("resume under another config: {:?}", r.map(|m| m.frames)),
    }
    assert!(
        out.join(CHECKPOINT_DIR).is_dir(),
        "a refused resume removed the checkpoint"
    );

    let m = run_seq(&gpu, &seq, &open, &cfg, &resume).unwrap();
    assert_eq!(check_outputs(&out), FRAMES);
    assert_eq!(m.frames, FRAMES);
    assert!(
        !out.join(CHECKPOINT_DIR).exists(),
        "checkpoint/ left after the run finished"
    );
    let traj = Trajectory::read_tum(&out.join("trajectory.txt")).unwrap();
    for (i, (a, b)) in ck.trajectory.poses.iter().zip(&traj.poses).enumerate() {
        // The checkpoint's text round trip rounds the poses; tracking after it must not move them.
        let d = (a.translation.vector - b.translation.vector).norm();
        assert!(d < 1e-6, "pose {i} moved by {d} m across the resume");
    }
    assert_eq!(&traj.stamps[..STOP], &ck.trajectory.stamps[..]);
    let ate = m.ate_rmse_m.expect("ground truth");
    // The same run without the stop: resuming loses only the optimisers' moments and the
    // exposure estimate, so the trajectory error stays close to it (measured: 2.52 vs 2.59 cm).
    let whole = run_seq(
        &gpu,
        &seq,
        &open,
        &cfg,
        &run_opts(&tmp.path().join("whole")),
    )
    .unwrap();
    let whole_ate = whole.ate_rmse_m.expect("ground truth");
    assert!(
        ate.is_finite() && (ate - whole_ate).abs() <= 0.005,
        "resumed ATE {ate} m, uninterrupted {whole_ate} m"
    );

    let e = run_seq(&gpu, &seq, &open, &cfg, &resume).unwrap_err();
    assert!(e.to_string().contains(CHECKPOINT_DIR), "{e}");
}
