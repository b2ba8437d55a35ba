//! Shared helpers of the Perceiver tests: the GPU (a test FAILS without an adapter, CI must
//! never pass by skipping the GPU), the fast smoke-test configuration, synthetic scenes and a
//! run wrapper that reports its wall time.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::time::Instant;

use xgs_core::io::{Layout, OpenOptions, open_sequence};
use xgs_core::perceiver::config::{Mode, ScheduleConfig, SlamConfig};
use xgs_core::perceiver::files::checkpoint::RunSource;
use xgs_core::perceiver::files::metrics::Metrics;
use xgs_core::perceiver::online::run::{RunOptions, run};
use xgs_core::synth::export::write_scene_as;
use xgs_core::synth::{SynthConfig, write_scene};
use xgs_raster::GpuContext;

pub fn gpu() -> GpuContext {
    match GpuContext::new(None) {
        Ok(g) => {
            eprintln!("adapter: {}", g.describe());
            g
        }
        Err(e) => panic!("GPU tests need an adapter (lavapipe on CI): {e}"),
    }
}

/// `<repo>/../shared/data`, where tests read real data (never copied into the repo).
pub fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
}

/// Few iterations everywhere: a 6-frame 48×36 run takes seconds on lavapipe. Sequential, so
/// tracking and mapping never interleave (float atomics still vary the last bits); a test
/// that turns `parallel` on gets settled maps only, the CPU profile's schedule, unless it
/// sets another.
pub fn fast_config(mode: Mode) -> SlamConfig {
    let mut cfg = SlamConfig {
        mode,
        parallel: false,
        color_refinement_iterations: 20,
        schedule: ScheduleConfig::settled(),
        ..SlamConfig::default()
    };
    cfg.tracking.iterations = 30;
    cfg.mapping.iterations = 30;
    cfg.mapping.initial_iterations = 100;
    cfg
}

/// The small smoke-test scene: 48×36, 24 frames over the default arc (fewer frames would make
/// the per-frame motion too large to track).
pub fn small_scene() -> SynthConfig {
    SynthConfig {
        frames: 24,
        ..SynthConfig::with_size(48, 36)
    }
}

/// Writes `synth` in `layout` into `dir`; returns the path `open_sequence` takes.
pub fn write_layout(dir: &Path, synth: &SynthConfig, layout: Layout) -> PathBuf {
    match layout {
        Layout::Tum => write_scene(dir, synth, None).expect("synthetic TUM scene"),
        other => write_scene_as(dir, synth, other).expect("synthetic scene"),
    };
    dir.to_path_buf()
}

pub fn open_opts(max_frames: usize) -> OpenOptions {
    OpenOptions {
        max_frames: Some(max_frames),
        load_semantics: false,
        ..OpenOptions::default()
    }
}

/// Runs the Perceiver over `seq` into `out`, printing the wall time and the metrics.
pub fn run_seq(
    gpu: &GpuContext,
    seq: &Path,
    open: &OpenOptions,
    cfg: &SlamConfig,
    opts: &RunOptions,
) -> xgs_core::Result<Metrics> {
    let t = Instant::now();
    let s = open_sequence(seq, open)?;
    let opts = RunOptions {
        source: RunSource::new(seq, open),
        ..opts.clone()
    };
    let r = run(gpu, s, cfg, &opts, &mut |_| {});
    if let Ok(m) = &r {
        let run = opts
            .out
            .file_name()
            .map_or("run".into(), |n| n.to_string_lossy());
        if let Some(ate) = m.ate_rmse_m {
            metric(&format!("{run}/ate_cm"), ate * 100.0);
        }
        if let Some(ate) = m.ate_sim3_m {
            metric(&format!("{run}/ate_sim3_cm"), ate * 100.0);
        }
        if let Some(p) = m.psnr {
            metric(&format!("{run}/psnr_db"), p);
        }
        if let Some(miou) = m.semantic_miou {
            metric(&format!("{run}/semantic_miou"), miou);
        }
        if m.frames > 0 {
            metric(&format!("{run}/lost"), m.lost_frames.len() as f64);
        }
    }
    match &r {
        Ok(m) => eprintln!(
            "{}: {:.1} s, {} frames, {} keyframes, {} Gaussians, ATE {:?} m, PSNR {:?} dB, lost {:?}",
            seq.display(),
            t.elapsed().as_secs_f64(),
            m.frames,
            m.keyframes,
            m.gaussians,
            m.ate_rmse_m,
            m.psnr,
            m.lost_frames
        ),
        Err(e) => eprintln!(
            "{}: error after {:.1} s: {e}",
            seq.display(),
            t.elapsed().as_secs_f64()
        ),
    }
    r
}

/// Prints `metric: <test>/<name> = <value>`, the line `scripts/ci-repeat.sh` collects to
/// measure each bounded metric's run-to-run spread (libtest names a test's thread after it).
pub fn metric(name: &str, value: f64) {
    let thread = std::thread::current();
    let test = thread.name().unwrap_or("main");
    eprintln!("metric: {test}/{name} = {value}");
}

pub fn run_opts(out: &Path) -> RunOptions {
    RunOptions {
        out: out.to_path_buf(),
        ..RunOptions::default()
    }
}

/// Every output of a finished run exists and parses; returns the trajectory's pose count.
pub fn check_outputs(out: &Path) -> usize {
    use xgs_core::io::trajectory::Trajectory;
    use xgs_core::perceiver::files::outputs::{read_keyframes, read_metrics};
    let traj = Trajectory::read_tum(&out.join("trajectory.txt")).expect("trajectory.txt");
    let kfs = read_keyframes(&out.join("keyframes.txt")).expect("keyframes.txt");
    assert!(!kfs.is_empty(), "no keyframes");
    let map = xgs_core::map::read_map(&out.join("map")).expect("map/");
    assert!(!map.gaussians.is_empty(), "empty map");
    let m = read_metrics(&out.join("metrics.json")).expect("metrics.json");
    assert_eq!(m.frames, traj.poses.len());
    assert_eq!(m.keyframes, kfs.len());
    assert_eq!(m.gaussians, map.gaussians.len());
    let html = std::fs::read_to_string(out.join("report.html")).expect("report.html");
    assert!(
        html.starts_with("<!DOCTYPE html>"),
        "report.html is not HTML"
    );
    let renders = std::fs::read_dir(out.join("renders"))
        .expect("renders/")
        .count();
    assert!(renders > 0, "no renders");
    traj.poses.len()
}

/// The ATE of a tracker that never moves: every estimate at one point, which at best aligns to
/// the centroid of the ground-truth positions (SE(3) alignment itself is degenerate for it), so
/// the RMS spread of those positions. A yardstick for the smoke-test configurations, whose few
/// iterations leave centimetre-level errors.
pub fn standing_still_ate(seq: &Path, open: &OpenOptions) -> f64 {
    let mut pos = Vec::new();
    for f in open_sequence(seq, open).expect("sequence opens") {
        let f = f.expect("frame reads");
        pos.push(f.gt_pose.expect("ground truth").translation.vector);
    }
    let n = pos.len() as f64;
    let mean = pos.iter().sum::<nalgebra::Vector3<f64>>() / n;
    (pos.iter().map(|p| (p - mean).norm_squared()).sum::<f64>() / n).sqrt()
}
