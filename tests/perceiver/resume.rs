//! Checkpoints and `resume`: a run stopped after 3 frames leaves `checkpoint/` and no
//! outputs; resuming under another config is refused; resuming under the same config finishes
//! the sequence, keeps the poses tracked before the stop, and removes the checkpoint; resuming
//! again, with no checkpoint left, is an error naming it. Resuming checks the source (stride,
//! frame limit, prior folder, re-read stamps), finishes a run killed after its last
//! checkpoint, and works with mapping on its own thread and a checkpoint every 2 keyframes.

mod common;

use common::*;
use xgs_core::Error;
use xgs_core::io::Layout;
use xgs_core::io::trajectory::Trajectory;
use xgs_core::perceiver::config::Mode;
use xgs_core::perceiver::files::checkpoint::{CHECKPOINT_DIR, RunSource, read_checkpoint};
use xgs_core::perceiver::online::run::RunOptions;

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
    // exposure estimate, so it may not be worse than the uninterrupted run by more than their
    // run-to-run spread (two runs of one configuration differ: float atomics on the GPU).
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
        ate.is_finite() && ate <= whole_ate + RESUME_ATE_MARGIN_M,
        "resumed ATE {ate} m, uninterrupted {whole_ate} m (margin {RESUME_ATE_MARGIN_M} m)"
    );

    let e = run_seq(&gpu, &seq, &open, &cfg, &resume).unwrap_err();
    assert!(e.to_string().contains(CHECKPOINT_DIR), "{e}");
}

/// A resume must read what the checkpointed run read: another stride, frame limit or prior
/// folder is refused naming the difference, and so is a sequence whose re-read frames carry
/// other stamps than the checkpoint's trajectory.
#[test]
fn resume_checks_the_source_and_the_stamps() {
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
    let ck = read_checkpoint(&out).unwrap();
    // Frames 1.. were tracked, none lost: their final losses are the divergence test's history.
    assert_eq!(
        ck.tracking_losses.len(),
        STOP - 1,
        "{:?}",
        ck.tracking_losses
    );
    assert!(ck.tracking_losses.iter().all(|l| l.is_finite() && *l > 0.0));
    let resume = RunOptions {
        resume: true,
        ..run_opts(&out)
    };
    let prior = tmp.path().join("prior");
    std::fs::create_dir(&prior).unwrap();
    let others = [
        (
            "stride",
            xgs_core::io::OpenOptions {
                stride: 2,
                ..open.clone()
            },
        ),
        ("max frames", open_opts(FRAMES + 1)),
        (
            "prior folder",
            xgs_core::io::OpenOptions {
                prior_dir: Some(prior),
                ..open.clone()
            },
        ),
    ];
    for (what, other) in others {
        match run_seq(&gpu, &seq, &other, &cfg, &resume) {
            Err(e @ Error::Mismatch { .. }) => assert!(
                e.to_string().contains(what) && e.to_string().contains("state.json"),
                "{what}: {e}"
            ),
            r => panic!("resume with another {what}: {:?}", r.map(|m| m.frames)),
        }
    }
    // The same files with every stamp moved by 1 ms (depth and ground truth still associate).
    let list = seq.join("rgb.txt");
    let good = std::fs::read_to_string(&list).unwrap();
    let shifted: String = good
        .lines()
        .map(|l| match l.split_once(' ') {
            Some((t, rest)) if !l.starts_with('#') => {
                format!("{:.6} {rest}\n", t.parse::<f64>().unwrap() + 1e-3)
            }
            _ => format!("{l}\n"),
        })
        .collect();
    std::fs::write(&list, shifted).unwrap();
    match run_seq(&gpu, &seq, &open, &cfg, &resume) {
        Err(e @ Error::Mismatch { .. }) => {
            assert!(e.to_string().contains("stamp"), "{e}")
        }
        r => panic!("resume over re-stamped frames: {:?}", r.map(|m| m.frames)),
    }
    std::fs::write(&list, good).unwrap();
    assert!(
        out.join(CHECKPOINT_DIR).is_dir(),
        "a refused resume removed the checkpoint"
    );
    let m = run_seq(&gpu, &seq, &open, &cfg, &resume).unwrap();
    assert_eq!(check_outputs(&out), FRAMES);
    assert_eq!(m.frames, FRAMES);
}

/// A run killed after its last checkpoint (every frame tracked: during colour refinement or
/// output writing) resumes straight into refinement and the outputs.
#[test]
fn kill_after_the_last_checkpoint_finishes_from_it() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("seq"), &small_scene(), Layout::Tum);
    let out = tmp.path().join("out");
    let open = open_opts(FRAMES);
    let mut cfg = fast_config(Mode::Rgbd);
    cfg.output.checkpoint_every = 1;
    // Stopping after the last frame leaves what a kill during refinement leaves: the final
    // checkpoint and no outputs.
    let stop = RunOptions {
        stop_after: Some(FRAMES),
        ..run_opts(&out)
    };
    run_seq(&gpu, &seq, &open, &cfg, &stop).unwrap();
    let ck = read_checkpoint(&out).unwrap();
    assert_eq!(ck.next_frame, FRAMES);
    assert!(!out.join("metrics.json").exists());
    let resume = RunOptions {
        resume: true,
        ..run_opts(&out)
    };
    let m = run_seq(&gpu, &seq, &open, &cfg, &resume).unwrap();
    assert_eq!(check_outputs(&out), FRAMES);
    assert_eq!((m.frames, m.keyframes), (FRAMES, ck.keyframes.len()));
    assert_eq!(m.nonkeyframes_evaluated, FRAMES - ck.keyframes.len());
    let traj = Trajectory::read_tum(&out.join("trajectory.txt")).unwrap();
    for (i, (a, b)) in ck.trajectory.poses.iter().zip(&traj.poses).enumerate() {
        let d = (a.translation.vector - b.translation.vector).norm();
        assert!(d < 1e-6, "pose {i} moved by {d} m");
    }
    assert!(!out.join(CHECKPOINT_DIR).exists());
}

/// Mapping on its own thread, a checkpoint every 2 keyframes, the run killed (a panic in the
/// progress callback) at the last frame: the checkpoint sits after an even keyframe count, and
/// resuming from it finishes the sequence near the uninterrupted run's error.
#[test]
fn parallel_resume_with_checkpoints_every_two_keyframes() {
    let gpu = gpu();
    let tmp = tempfile::tempdir().unwrap();
    let seq = write_layout(&tmp.path().join("seq"), &small_scene(), Layout::Tum);
    let out = tmp.path().join("out");
    let open = open_opts(FRAMES);
    let mut cfg = fast_config(Mode::Rgbd);
    cfg.parallel = true;
    cfg.output.checkpoint_every = 2;
    // A keyframe whenever mapping is free (the defaults take one in 6 frames of this scene,
    // whose every frame sees every Gaussian, so only a full window's translation test fires).
    cfg.keyframes.min_interval = 1;
    cfg.keyframes.window = 1;
    cfg.keyframes.protected = 1;
    cfg.keyframes.translation_factor = 1e-6;
    cfg.keyframes.min_translation_factor = 1e-7;
    let killed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let s = xgs_core::io::open_sequence(&seq, &open).unwrap();
        let opts = RunOptions {
            source: RunSource::new(&seq, &open),
            ..run_opts(&out)
        };
        let r = xgs_core::perceiver::online::run::run(&gpu, s, &cfg, &opts, &mut |p| {
            if p.frame.index == FRAMES - 1 {
                panic!("killed at frame {}", p.frame.index);
            }
        });
        // Reaching here means the run ended before the kill: say how.
        eprintln!("run returned: {:?}", r.map(|m| m.frames));
    }));
    assert!(killed.is_err(), "the run was not killed");
    assert!(!out.join("metrics.json").exists());
    let ck = read_checkpoint(&out).expect("a checkpoint before the kill");
    let kfs = ck.keyframes.len();
    assert!(
        kfs >= 2 && kfs.is_multiple_of(2),
        "{kfs} keyframes at the checkpoint"
    );
    assert_eq!(ck.next_frame, ck.keyframes[kfs - 1].frame + 1);
    assert_eq!(ck.trajectory.poses.len(), ck.next_frame);

    let resume = RunOptions {
        resume: true,
        ..run_opts(&out)
    };
    let m = run_seq(&gpu, &seq, &open, &cfg, &resume).unwrap();
    assert_eq!(check_outputs(&out), FRAMES);
    let traj = Trajectory::read_tum(&out.join("trajectory.txt")).unwrap();
    for (i, (a, b)) in ck.trajectory.poses.iter().zip(&traj.poses).enumerate() {
        let d = (a.translation.vector - b.translation.vector).norm();
        assert!(d < 1e-6, "pose {i} moved by {d} m across the resume");
    }
    let whole = run_seq(
        &gpu,
        &seq,
        &open,
        &cfg,
        &run_opts(&tmp.path().join("whole")),
    )
    .unwrap();
    let (ate, whole_ate) = (m.ate_rmse_m.unwrap(), whole.ate_rmse_m.unwrap());
    eprintln!("parallel resume: ATE {ate} m, uninterrupted {whole_ate} m");
    // One-sided, as above; the parallel schedule adds thread timing to the spread.
    assert!(
        ate.is_finite() && ate <= whole_ate + PARALLEL_RESUME_ATE_MARGIN_M,
        "resumed ATE {ate} m, uninterrupted {whole_ate} m (margin {PARALLEL_RESUME_ATE_MARGIN_M} m)"
    );
}

// How much worse than the uninterrupted run a resumed one may end: the mean of the difference of
// two runs plus 3× its spread, measured with scripts/ci-repeat.sh over 20 runs on lavapipe
// (docs/development.md, "Run-to-run spread"), rounded up. A resume that lost the map or the
// trajectory ends centimetres worse.
// Sequential stop and resume: resumed − uninterrupted 0.00 ± 0.08 cm (max 0.23 cm).
const RESUME_ATE_MARGIN_M: f64 = 0.004;
// Parallel, checkpoints every two keyframes: −0.03 ± 0.04 cm (max 0.03 cm).
const PARALLEL_RESUME_ATE_MARGIN_M: f64 = 0.0015;
