//! Bad frames never end a run. A frame with NaN depth, a blank frame (black, no depth) and a
//! 10-frame gap (the camera jumps) each run to the end with every output written, the bad
//! frames marked lost and the frames after them tracked again. An error in the middle of a run
//! (a frame that cannot be read) leaves a checkpoint and the outputs of the frames before it,
//! and resuming finishes the run. Tiny scenes (48×36): seconds each on lavapipe.

mod common;

use std::path::Path;

use common::*;
use xgs_core::Error;
use xgs_core::io::{Frame, Layout, OpenOptions, Sequence, open_sequence};
use xgs_core::perceiver::config::{Mode, SlamConfig};
use xgs_core::perceiver::files::checkpoint::{CHECKPOINT_DIR, RunSource};
use xgs_core::perceiver::files::metrics::Metrics;
use xgs_core::perceiver::files::outputs::read_metrics;
use xgs_core::perceiver::online::run::{RunOptions, run};

const FRAMES: usize = 16;
const BAD: usize = 8;

/// A sequence with an edit applied to each frame (`None`: the frame is dropped).
struct Edited {
    inner: Box<dyn Sequence>,
    edit: Box<dyn FnMut(Frame) -> Option<xgs_core::Result<Frame>> + Send>,
}

impl Iterator for Edited {
    type Item = xgs_core::Result<Frame>;
    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let f = match self.inner.next()? {
                Ok(f) => f,
                Err(e) => return Some(Err(e)),
            };
            if let Some(r) = (self.edit)(f) {
                return Some(r);
            }
        }
    }
}

impl Sequence for Edited {
    fn intrinsics(&self) -> &xgs_core::camera::Intrinsics {
        self.inner.intrinsics()
    }
    fn layout(&self) -> Layout {
        self.inner.layout()
    }
    fn len_hint(&self) -> Option<usize> {
        None
    }
}

fn config() -> SlamConfig {
    let mut cfg = fast_config(Mode::Rgbd);
    cfg.color_refinement_iterations = 0;
    cfg
}

fn run_edited(
    seq: &Path,
    out: &Path,
    opts: RunOptions,
    edit: impl FnMut(Frame) -> Option<xgs_core::Result<Frame>> + Send + 'static,
) -> xgs_core::Result<Metrics> {
    let gpu = gpu();
    let open: OpenOptions = open_opts(FRAMES);
    let s = Edited {
        inner: open_sequence(seq, &open).expect("sequence opens"),
        edit: Box::new(edit),
    };
    let opts = RunOptions {
        out: out.to_path_buf(),
        source: RunSource::new(seq, &open),
        ..opts
    };
    let r = run(&gpu, Box::new(s), &config(), &opts, &mut |_| {});
    if let Ok(m) = &r {
        eprintln!(
            "{}: ATE {:?} m, lost {:?}",
            out.display(),
            m.ate_rmse_m,
            m.lost_frames
        );
        let name = out.file_name().unwrap().to_string_lossy();
        if let Some(ate) = m.ate_rmse_m {
            metric(&format!("{name}/ate_cm"), ate * 100.0);
        }
    }
    r
}

fn scene(dir: &Path) -> std::path::PathBuf {
    write_layout(&dir.join("seq"), &small_scene(), Layout::Tum)
}

/// The frames after a bad one are tracked again, and no worse than the run without it.
fn check_recovered(m: &Metrics, bad: &[usize], clean_ate: f64) {
    for f in &m.lost_frames {
        assert!(
            bad.contains(f) || bad.iter().any(|b| f > b && f - b <= 2),
            "frame {f} lost, the bad frames are {bad:?} (lost {:?})",
            m.lost_frames
        );
    }
    let ate = m.ate_rmse_m.expect("ground truth");
    assert!(
        ate < 3.0 * clean_ate + 0.01,
        "ATE {ate} m, {clean_ate} m without the bad frames"
    );
}

fn clean_ate(seq: &Path, out: &Path) -> f64 {
    let m = run_edited(seq, out, RunOptions::default(), |f| Some(Ok(f))).unwrap();
    assert!(
        m.lost_frames.is_empty(),
        "clean run lost {:?}",
        m.lost_frames
    );
    m.ate_rmse_m.expect("ground truth")
}

#[test]
fn nan_depth_and_a_blank_frame_are_lost_and_the_run_goes_on() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = scene(tmp.path());
    let clean = clean_ate(&seq, &tmp.path().join("clean"));

    let out = tmp.path().join("nan");
    let m = run_edited(&seq, &out, RunOptions::default(), |mut f| {
        if f.index == BAD {
            let d = f.depth.as_mut().expect("RGB-D");
            let mid = d.data.len() / 2;
            d.data[mid] = f32::NAN;
        }
        Some(Ok(f))
    })
    .unwrap();
    assert_eq!(check_outputs(&out), FRAMES);
    assert!(m.lost_frames.contains(&BAD), "lost {:?}", m.lost_frames);
    check_recovered(&m, &[BAD], clean);

    let out = tmp.path().join("blank");
    let m = run_edited(&seq, &out, RunOptions::default(), |mut f| {
        if f.index == BAD {
            f.rgb.pixels_mut().for_each(|p| p.0 = [0; 3]);
            f.depth.as_mut().expect("RGB-D").data.fill(0.0);
        }
        Some(Ok(f))
    })
    .unwrap();
    assert_eq!(check_outputs(&out), FRAMES);
    assert!(m.lost_frames.contains(&BAD), "lost {:?}", m.lost_frames);
    check_recovered(&m, &[BAD], clean);
}

/// Frames of another place in the middle (a cut in the video: TUM fr1/xyz's desk, shrunk to
/// the scene's size): they are lost, never mapped, and the run ends with an error within 2× of
/// the run without them — the poses of the unrelated frames stay at the last tracked one, and
/// tracking picks the room up again after them.
#[test]
fn unrelated_frames_in_the_middle_are_survived() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = scene(tmp.path());
    let clean = clean_ate(&seq, &tmp.path().join("clean"));
    let desk = open_sequence(&data_dir().join("tum_fr1_xyz"), &open_opts(UNRELATED.len()))
        .unwrap()
        .map(|f| f.unwrap());
    let size = small_scene();
    let mut foreign: Vec<Frame> = desk.map(|f| shrunk(f, size.width, size.height)).collect();
    let out = tmp.path().join("unrelated");
    let m = run_edited(&seq, &out, RunOptions::default(), move |mut f| {
        if UNRELATED.contains(&f.index) {
            let o = foreign.remove(0);
            (f.rgb, f.depth, f.observed) = (o.rgb, o.depth, o.observed);
        }
        Some(Ok(f))
    })
    .unwrap();
    assert_eq!(check_outputs(&out), FRAMES);
    let kfs =
        xgs_core::perceiver::files::outputs::read_keyframes(&out.join("keyframes.txt")).unwrap();
    assert!(
        kfs.iter().all(|k| !UNRELATED.contains(&k.frame)),
        "an unrelated frame was mapped: keyframes {:?}",
        kfs.iter().map(|k| k.frame).collect::<Vec<_>>()
    );
    for f in &m.lost_frames {
        assert!(
            UNRELATED.contains(f) || UNRELATED.contains(&(f - 1)),
            "frame {f} lost (lost {:?})",
            m.lost_frames
        );
    }
    let ate = m.ate_rmse_m.expect("ground truth");
    metric("unrelated/ate_over_clean", ate / clean);
    assert!(
        ate <= 2.0 * clean,
        "ATE {ate} m, {clean} m without the unrelated frames"
    );
}

/// `f` resized to `w × h` (colour by area averaging, depth by nearest neighbour).
fn shrunk(mut f: Frame, w: u32, h: u32) -> Frame {
    f.rgb = image::imageops::resize(&f.rgb, w, h, image::imageops::FilterType::Triangle);
    f.depth = f.depth.map(|d| {
        let data = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) * d.width / w, (i / w) * d.height / h);
                d.data[(y * d.width + x) as usize]
            })
            .collect();
        xgs_core::DepthImage {
            width: w,
            height: h,
            data,
        }
    });
    f.observed = None;
    f
}

/// The frames of [`unrelated_frames_in_the_middle_are_survived`] replaced by another room's.
const UNRELATED: std::ops::Range<usize> = 6..10;

#[test]
fn a_ten_frame_gap_is_survived() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = scene(tmp.path());
    let clean = clean_ate(&seq, &tmp.path().join("clean"));
    let out = tmp.path().join("gap");
    // Frames 4..14 never arrive: the camera jumps by ten frames' motion.
    let m = run_edited(&seq, &out, RunOptions::default(), |f| {
        (!(4..14).contains(&f.index)).then_some(Ok(f))
    })
    .unwrap();
    assert_eq!(check_outputs(&out), FRAMES - 10);
    // Stream positions: the gap follows position 3.
    check_recovered(&m, &[4], clean);
}

#[test]
fn an_error_mid_run_leaves_a_checkpoint_and_the_outputs_so_far() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = scene(tmp.path());
    let out = tmp.path().join("out");
    let e = run_edited(&seq, &out, RunOptions::default(), |f| {
        Some(if f.index == BAD {
            Err(Error::corrupt(&f.source, "truncated PNG"))
        } else {
            Ok(f)
        })
    })
    .unwrap_err();
    match &e {
        Error::Stopped { frame, cause, .. } => {
            assert_eq!(*frame, BAD);
            assert!(matches!(**cause, Error::Corrupt { .. }), "{cause}");
        }
        other => panic!("expected a stopped run, got {other}"),
    }
    let msg = e.to_string();
    assert!(
        msg.contains("truncated PNG") && msg.contains(&out.display().to_string()),
        "{msg}"
    );
    assert!(out.join(CHECKPOINT_DIR).is_dir(), "no checkpoint/");
    assert_eq!(check_outputs(&out), BAD);
    let m = read_metrics(&out.join("metrics.json")).unwrap();
    assert!(m.partial, "metrics.json does not say partial");

    let resume = RunOptions {
        resume: true,
        ..RunOptions::default()
    };
    let m = run_edited(&seq, &out, resume, |f| Some(Ok(f))).unwrap();
    assert_eq!(m.frames, FRAMES);
    assert!(!m.partial);
    assert!(!out.join(CHECKPOINT_DIR).exists(), "checkpoint/ left");
}
