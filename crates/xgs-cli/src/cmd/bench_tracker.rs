//! `xgs bench tracker SEQ`: where each tracker's minimum sits against the ground truth
//! ([`xgs_core::perceiver::tracking::probe`]). The first frame is mapped at its true pose; every next
//! frame is tracked from its true pose (or from a known offset) by Gauss–Newton alone,
//! Gauss–Newton with the configuration's Adam refinement and the Adam tracker, and the distance
//! of each answer from the truth is printed per tracker (median, 90th percentile, worst) with
//! its time.

use std::path::PathBuf;

use xgs_core::perceiver::config::SlamConfig;
use xgs_core::perceiver::config::{TrackingConfig, TrackingMethod};
use xgs_core::perceiver::tracking::probe::{
    Observed, ProbeOptions, ProbeRow, ProbeTracker, mixed_offset, probe_trackers,
};
use xgs_core::{OpenOptions, open_sequence};
use xgs_raster::GpuContext;

#[derive(clap::Args)]
pub struct TrackerArgs {
    /// Sequence folder with ground truth (TUM, Replica, ScanNet, generic, .mcap).
    pub seq: PathBuf,
    /// TOML configuration (see `xgs config`); default: the defaults.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Frames tracked after the first.
    #[arg(long, default_value_t = 20, value_parser = super::values::at_least_1::<usize>)]
    pub frames: usize,
    /// Also map every k-th frame at its true pose (0: only the first frame).
    #[arg(long, default_value_t = 0)]
    pub keyframe_every: usize,
    /// Shrink frames by this integer factor (overrides the config's `downscale`).
    #[arg(long, value_name = "FACTOR", value_parser = super::values::downscale)]
    pub downscale: Option<u32>,
    /// Start every frame this far from its true pose: centimetres, degrees (e.g. 2,1);
    /// default: at the truth.
    #[arg(long, value_name = "CM,DEG", value_parser = parse_offset, allow_hyphen_values = true)]
    pub offset: Option<(f64, f64)>,
    /// Hand each tracker the map's own render at the true pose instead of the frame
    /// (self-consistency: every tracker must then return the truth).
    #[arg(long)]
    pub render: bool,
    /// Start each frame from the tracker's own last two answers (constant velocity, as a run
    /// does) instead of from the truth; the map still comes from the true poses.
    #[arg(long, conflicts_with = "offset")]
    pub chained: bool,
    /// Black out this many pixels at every edge of each handed-in frame and mark them
    /// unobserved (as an undistorted frame's border): the trackers must leave them out.
    #[arg(long, value_name = "PIXELS", default_value_t = 0)]
    pub border: u32,
    /// Also track each mapped frame against the map just built from it.
    #[arg(long)]
    pub track_mapped: bool,
    /// The trackers to compare, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [Which::Gn, Which::Refined, Which::Adam])]
    pub trackers: Vec<Which>,
    /// One line per frame and tracker, not only the summary.
    #[arg(long)]
    pub per_frame: bool,
    #[command(flatten)]
    pub gpu: super::GpuArgs,
}

/// Which trackers `--trackers` names.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Which {
    /// Gauss–Newton alone (`refine_iterations = 0`).
    Gn,
    /// Gauss–Newton and the configuration's Adam refinement (15 steps if it has none).
    Refined,
    /// The Adam tracker.
    Adam,
}

/// The trackers asked for, configured from `cfg`.
fn trackers(cfg: &SlamConfig, which: &[Which]) -> Vec<ProbeTracker> {
    let mut gn = cfg.tracking.clone();
    gn.method = TrackingMethod::GaussNewton;
    let refine = match gn.refine_iterations {
        0 => 15,
        k => k,
    };
    gn.refine_iterations = 0;
    which
        .iter()
        .map(|w| match w {
            Which::Gn => ProbeTracker {
                name: "gauss-newton".into(),
                cfg: gn.clone(),
            },
            Which::Refined => ProbeTracker {
                name: format!("gn+adam{refine}"),
                cfg: TrackingConfig {
                    refine_iterations: refine,
                    ..gn.clone()
                },
            },
            Which::Adam => ProbeTracker {
                name: "adam".into(),
                cfg: TrackingConfig {
                    method: TrackingMethod::Adam,
                    ..cfg.tracking.clone()
                },
            },
        })
        .collect()
}

fn parse_offset(s: &str) -> Result<(f64, f64), String> {
    let bad = || format!("offset {s:?}: want CM,DEG with finite numbers, e.g. 2,1");
    let (cm, deg) = s.split_once(',').ok_or_else(bad)?;
    let (cm, deg): (f64, f64) = (
        cm.trim().parse().map_err(|_| bad())?,
        deg.trim().parse().map_err(|_| bad())?,
    );
    if !(cm.is_finite() && deg.is_finite()) {
        return Err(bad());
    }
    Ok((cm, deg))
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn print_row(r: &ProbeRow) {
    println!(
        "frame {:4}  {:<14} {:7.3} mm {:7.4}°  (from {:6.2} mm {:6.3}°)  {:3} it  {:7.1} ms{}",
        r.frame,
        r.tracker,
        r.translation_m * 1e3,
        r.rotation_deg,
        r.start_translation_m * 1e3,
        r.start_rotation_deg,
        r.iterations,
        r.ms,
        if r.lost { "  LOST" } else { "" }
    );
}

fn print_summary(trackers: &[ProbeTracker], rows: &[ProbeRow]) {
    println!(
        "{:<14} {:>6} {:>20} {:>24} {:>10} {:>5}",
        "tracker", "frames", "mm p50 / p90 / max", "degrees p50 / p90 / max", "ms p50", "lost"
    );
    for t in trackers {
        let mine: Vec<&ProbeRow> = rows.iter().filter(|r| r.tracker == t.name).collect();
        if mine.is_empty() {
            continue;
        }
        let mut mm: Vec<f64> = mine.iter().map(|r| r.translation_m * 1e3).collect();
        let mut deg: Vec<f64> = mine.iter().map(|r| r.rotation_deg).collect();
        let mut ms: Vec<f64> = mine.iter().map(|r| r.ms).collect();
        let lost = mine.iter().filter(|r| r.lost).count();
        println!(
            "{:<14} {:>6} {:>6.3} / {:>5.3} / {:>5.3} {:>7.4} / {:>6.4} / {:>6.4} {:>10.1} {:>5}",
            t.name,
            mine.len(),
            percentile(&mut mm, 0.5),
            percentile(&mut mm, 0.9),
            percentile(&mut mm, 1.0),
            percentile(&mut deg, 0.5),
            percentile(&mut deg, 0.9),
            percentile(&mut deg, 1.0),
            percentile(&mut ms, 0.5),
            lost
        );
    }
}

pub fn run(a: &TrackerArgs) -> anyhow::Result<()> {
    let mut cfg = match &a.config {
        Some(p) => SlamConfig::read(p)?,
        None => SlamConfig::default(),
    };
    if let Some(f) = a.downscale {
        cfg.downscale = f;
    }
    cfg.validate()?;
    let open = OpenOptions {
        max_frames: Some(a.frames + 1),
        load_semantics: false,
        ..OpenOptions::default()
    };
    let seq = open_sequence(&a.seq, &open)?;
    let gpu = GpuContext::new(a.gpu.adapter())?;
    let k = seq.intrinsics();
    let f = cfg.downscale.max(1);
    let offset = match a.offset {
        Some((cm, deg)) => mixed_offset(cm, deg),
        None => xgs_core::Pose::identity(),
    };
    println!("adapter: {}", gpu.describe());
    println!(
        "sequence: {} ({}×{}), {} frames after the first, keyframes {}, observed: {}, start offset {}",
        a.seq.display(),
        k.width / f,
        k.height / f,
        a.frames,
        if a.keyframe_every == 0 {
            "the first frame only".to_string()
        } else {
            format!("every {} frames", a.keyframe_every)
        },
        if a.render {
            "the map's render"
        } else {
            "the frames"
        },
        match a.offset {
            Some((cm, deg)) => format!("{cm} cm, {deg}°"),
            None => "none (from the truth)".into(),
        }
    );
    let trackers = trackers(&cfg, &a.trackers);
    let opts = ProbeOptions {
        frames: a.frames,
        keyframe_every: a.keyframe_every,
        offset,
        observed: if a.render {
            Observed::Render
        } else {
            Observed::Frame
        },
        track_mapped: a.track_mapped,
        chained: a.chained,
        unobserved_border: a.border,
    };
    let per_frame = a.per_frame;
    let rows = probe_trackers(&gpu, seq, &cfg, &trackers, &opts, &mut |r| {
        if per_frame {
            print_row(r)
        }
    })?;
    print_summary(&trackers, &rows);
    Ok(())
}
