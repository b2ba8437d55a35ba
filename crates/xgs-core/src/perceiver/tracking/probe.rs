//! The tracker against the truth: where each tracker's minimum sits when drift cannot hide it.
//!
//! A map is built from a sequence's first frame at its ground-truth pose (and, with
//! `keyframe_every`, from later frames at theirs); then every later frame is tracked starting
//! *at its ground-truth pose* (or at a known offset from it), and the answer's distance from
//! the truth is the tracker's bias there (from the truth) or how well it finds its way back
//! (from the offset). A whole run mixes that bias with drift, keyframe choices and the map's
//! growth; here it stands alone, frame by frame.
//!
//! With [`Observed::Render`] the frame the tracker sees is the map's own render at the true
//! pose (colour, and as depth the rendered depth the mapping loss fits to the sensor's): the
//! tracker's objective is then zero at the truth, and a minimum anywhere else is a bug in the
//! tracker, not a map to blame.

use std::sync::Arc;
use std::time::Instant;

use xgs_raster::{RenderOptions, Renderer};

use super::tracker::Tracker;
use crate::error::Source;
use crate::io::{Frame, Sequence};
use crate::perceiver::config::SlamConfig;
use crate::perceiver::config::TrackingConfig;
use crate::perceiver::frame::exposure::Exposure;
use crate::perceiver::frame::prepared_frame::{PreparedFrame, downscale};
use crate::perceiver::mapping::mapper::{Mapper, StoredKeyframe};
use crate::perceiver::mapping::snapshot::{MapSnapshot, gpu_camera};
use crate::se3::{Pose, distance as pose_distance};
use crate::{DepthImage, Error, Result};

/// What the tracker is handed as the frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Observed {
    /// The sequence's own frame (colour and sensor depth).
    Frame,
    /// The map rendered at the frame's true pose (self-consistency).
    Render,
}

/// What to probe.
#[derive(Clone, Debug)]
pub struct ProbeOptions {
    /// Frames tracked (after the first, which is mapped).
    pub frames: usize,
    /// Also map every k-th frame at its true pose (0: the first frame only).
    pub keyframe_every: usize,
    /// Each frame starts here relative to its true pose (camera frame: `truth · offset`);
    /// identity asks whether the minimum sits at the truth.
    pub offset: Pose,
    /// Pixels at every edge of the handed-in frame blacked out and marked unobserved, as an
    /// undistorted frame's border is (0: none): the tracker must leave them out.
    pub unobserved_border: u32,
    /// Instead, each tracker starts every frame from its own last two answers (constant
    /// velocity, as a run does) after the first tracked frame: the map stays the truth's, so
    /// what grows is the tracker's own error.
    pub chained: bool,
    /// The sequence's frames, or the map's renders at the true poses.
    pub observed: Observed,
    /// Also track each mapped frame against the map just built from it (whose minimum must
    /// then sit at that frame's own pose).
    pub track_mapped: bool,
}

/// One tracker under test: a name and its configuration.
#[derive(Clone, Debug)]
pub struct ProbeTracker {
    /// The name its rows carry.
    pub name: String,
    /// Its configuration (method, refinement, weights).
    pub cfg: TrackingConfig,
}

/// One frame tracked by one tracker.
#[derive(Clone, Debug)]
pub struct ProbeRow {
    /// The frame's position in the sequence.
    pub frame: usize,
    /// [`ProbeTracker::name`].
    pub tracker: String,
    /// Distance of the answer from the true pose: translation (metres), rotation (degrees).
    pub translation_m: f64,
    /// See `translation_m`.
    pub rotation_deg: f64,
    /// The same for the start, so a row says how far the tracker came.
    pub start_translation_m: f64,
    /// See `start_translation_m`.
    pub start_rotation_deg: f64,
    /// The tracker's iterations (steps) on this frame.
    pub iterations: u32,
    /// The tracker gave the frame up.
    pub lost: bool,
    /// Wall milliseconds of the tracking call.
    pub ms: f64,
}

/// `cm` centimetres along (1, −1, 1)/√3 and `deg` degrees about (−1, 1, 1)/√3 (camera
/// frame): an offset that moves every axis, the same for every frame.
pub fn mixed_offset(cm: f64, deg: f64) -> Pose {
    let s = 1.0 / 3f64.sqrt();
    let (t, r) = (cm * 0.01 * s, deg.to_radians() * s);
    crate::se3::exp(&nalgebra::Vector6::new(t, -t, t, -r, r, r))
}

/// Maps `seq`'s first frame at its true pose and tracks the next `opts.frames` frames with
/// every tracker, each from its true pose times `opts.offset` (with `track_mapped`, the mapped
/// frames too); `report` sees each row as it is made. Frames need ground truth;
/// `cfg.downscale` applies as in a run.
pub fn probe_trackers(
    gpu: &xgs_raster::GpuContext,
    seq: Box<dyn Sequence>,
    cfg: &SlamConfig,
    trackers: &[ProbeTracker],
    opts: &ProbeOptions,
    report: &mut dyn FnMut(&ProbeRow),
) -> Result<Vec<ProbeRow>> {
    cfg.validate()?;
    let intrinsics = seq
        .intrinsics()
        .downscaled(cfg.downscale, std::path::Path::new("the probed sequence"))?;
    // The map must stay where the truth put it: no bundle adjustment moves its keyframes.
    let mut map_cfg = cfg.clone();
    map_cfg.mapping.refine_poses = false;
    map_cfg.semantic.enabled = false;
    let mut mapper = Mapper::new(gpu, &intrinsics, &map_cfg);
    let mut snapshot: Option<Arc<MapSnapshot>> = None;
    let mut renderer = Renderer::new(gpu);
    let mut tracked: Vec<Tracker> = trackers
        .iter()
        .map(|t| Tracker::new(gpu, &intrinsics, &t.cfg, cfg.mode))
        .collect();
    // Each tracker's answers so far (chained starts).
    let mut answers: Vec<Vec<Pose>> = vec![Vec::new(); trackers.len()];
    let mut rows = Vec::new();
    for (i, frame) in seq.enumerate().take(opts.frames + 1) {
        let frame = downscale(frame?, cfg.downscale);
        let truth = frame.gt_pose.ok_or_else(|| no_truth(&frame))?;
        let mut prepared =
            PreparedFrame::new(frame, intrinsics.width, intrinsics.height, cfg.mode)?;
        let maps_it = i == 0 || (opts.keyframe_every > 0 && i % opts.keyframe_every == 0);
        if maps_it {
            let kf = keyframe_at(&prepared, truth);
            snapshot = Some(mapper.add_keyframe(kf)?);
            if !opts.track_mapped {
                continue;
            }
        }
        let Some(map) = &snapshot else { continue };
        if opts.observed == Observed::Render {
            rendered_frame(&mut renderer, map, &truth, &intrinsics, &mut prepared)?;
        }
        if opts.unobserved_border > 0 {
            black_border(&mut prepared, intrinsics.width, opts.unobserved_border);
        }
        for ((t, tracker), past) in trackers.iter().zip(&mut tracked).zip(&mut answers) {
            let start = match (opts.chained, past.as_slice()) {
                (true, [.., a, b]) => b * (a.inverse() * b),
                (true, [b]) => *b,
                _ => truth * opts.offset,
            };
            let (st, sr) = pose_distance(&truth, &start);
            let t0 = Instant::now();
            let r = tracker.track(map, &prepared, &start, None, Exposure::default())?;
            past.push(r.pose);
            let (dt, dr) = pose_distance(&truth, &r.pose);
            let row = ProbeRow {
                frame: i,
                tracker: t.name.clone(),
                translation_m: dt,
                rotation_deg: dr,
                start_translation_m: st,
                start_rotation_deg: sr,
                iterations: r.iterations,
                lost: r.lost,
                ms: t0.elapsed().as_secs_f64() * 1e3,
            };
            report(&row);
            rows.push(row);
        }
    }
    Ok(rows)
}

fn no_truth(frame: &Frame) -> Error {
    Error::Config(format!(
        "{}: the tracker probe needs a ground-truth pose for every frame",
        frame.source.display()
    ))
}

fn keyframe_at(f: &PreparedFrame, pose: Pose) -> StoredKeyframe {
    StoredKeyframe {
        frame: f.index,
        stamp: f.stamp,
        pose,
        rgb: f.rgb.clone(),
        depth: f.depth.clone(),
        exposure: Exposure::default(),
        touched: Vec::new(),
        source: Source::Frame(f.index),
        semantic: None,
        observed: f.observed.clone(),
    }
}

/// Blacks out the frame's outer `border` pixels (colour and depth) and marks them unobserved,
/// on top of any mask it has.
fn black_border(f: &mut PreparedFrame, width: u32, border: u32) {
    let (w, n) = (width as usize, f.colour.len());
    let h = n / w;
    let b = border as usize;
    let inner = |i: usize| {
        let (x, y) = (i % w, i / w);
        x >= b && y >= b && x + b < w && y + b < h
    };
    let seen: std::sync::Arc<[bool]> = (0..n)
        .map(|i| inner(i) && f.observed.as_ref().is_none_or(|m| m[i]))
        .collect();
    for i in (0..n).filter(|&i| !seen[i]) {
        f.colour[i] = [0.0; 3];
        if let Some(d) = &mut f.depth {
            d.data[i] = 0.0;
        }
    }
    f.observed = Some(seen);
}

/// Replaces the frame's colour and depth by the map's render at `pose`: colour everywhere,
/// depth the rendered (alpha-weighted) depth where the render is nearly opaque, the quantity
/// the mapping loss makes equal to a sensor's. Every pixel counts as observed.
fn rendered_frame(
    renderer: &mut Renderer,
    map: &MapSnapshot,
    pose: &Pose,
    intrinsics: &crate::camera::Intrinsics,
    f: &mut PreparedFrame,
) -> Result<()> {
    let out = renderer.render_exact(
        &map.gaussians,
        &gpu_camera(pose, intrinsics),
        &RenderOptions::default(),
    )?;
    f.colour = out.rgb.clone();
    let depth = out
        .depth
        .iter()
        .zip(&out.alpha)
        .map(|(&d, &a)| if a > 0.5 { d } else { 0.0 })
        .collect();
    f.depth = f.depth.as_ref().map(|d| DepthImage {
        width: d.width,
        height: d.height,
        data: depth,
    });
    f.observed = None;
    Ok(())
}
