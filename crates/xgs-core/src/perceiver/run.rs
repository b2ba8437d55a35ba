//! A whole run over a sequence: the Perceiver frame by frame, checkpoints every K keyframes,
//! `--resume`, and the outputs (trajectory, keyframes, map, metrics, renders, report).
//!
//! Resuming re-reads the frames before the checkpoint (cheap next to tracking them) to recover
//! the keyframe images mapping keeps optimising, and continues from `next_frame`. Everything
//! lands in the output folder atomically; the checkpoint is removed once the outputs are
//! written.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::SeedableRng;
use rand::rngs::StdRng;
use xgs_raster::GpuContext;

use super::frame::PreparedFrame;
use super::{FrameResult, Mapper, Perceiver, Resumed, StoredKeyframe};
use crate::eval::image::{psnr, ssim};
use crate::io::Sequence;
use crate::io::trajectory::Trajectory;
use crate::map::{MapData, write_map};
use crate::slam::SlamConfig;
use crate::slam::checkpoint::{CHECKPOINT_DIR, Checkpoint, read_checkpoint, write_checkpoint};
use crate::slam::outputs::{Metrics, RunOutputs, write_outputs};
use crate::slam::renders::write_keyframe_render;
use crate::synth::prior_sim::{SimPriorConfig, simulate_prior};
use crate::{Error, Result};

/// The map's folder inside the output folder.
pub const MAP_DIR: &str = "map";

/// How to run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub out: PathBuf,
    /// Continue from `out/checkpoint/`.
    pub resume: bool,
    /// Stop after this many processed frames (tests of resume; `None` = the whole sequence).
    pub stop_after: Option<usize>,
    /// Replace every frame's prior by one simulated from its sensor depth and ground truth
    /// (benchmarks of RGB + prior mode without a VFM; labelled as simulated in the metrics).
    pub simulate_prior: Option<SimPriorConfig>,
    /// `classes.json` of the semantic inputs (ground-truth classes: mIoU, class colours).
    pub semantic_classes: Option<PathBuf>,
}

/// One progress report, after every frame.
pub struct Progress<'a> {
    pub frame: &'a FrameResult,
    pub total: Option<usize>,
    /// Frames per second since the run (or resume) started.
    pub fps: f64,
}

/// Runs `seq` under `cfg` and writes the outputs into `opts.out`; returns the metrics written.
pub fn run(
    gpu: &GpuContext,
    mut seq: Box<dyn Sequence>,
    cfg: &SlamConfig,
    opts: &RunOptions,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Metrics> {
    cfg.validate()?;
    let intrinsics = *seq.intrinsics();
    if intrinsics.distortion.is_some() {
        return Err(Error::Config(
            "the sequence's camera has distortion: open it with undistortion on".into(),
        ));
    }
    let f = cfg.downscale;
    if !intrinsics.width.is_multiple_of(f) || !intrinsics.height.is_multiple_of(f) {
        return Err(Error::Config(format!(
            "downscale = {f} does not divide the {}×{} images",
            intrinsics.width, intrinsics.height
        )));
    }
    let intrinsics = intrinsics.scaled_to(intrinsics.width / f, intrinsics.height / f);
    let total = seq.len_hint();
    let out = &opts.out;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let ck = if opts.resume {
        let ck = read_checkpoint(out)?;
        ck.check_config(out, cfg)?;
        Some(ck)
    } else {
        None
    };
    let next_frame = ck.as_ref().map_or(0, |c| c.next_frame);
    let kf_frames: BTreeSet<usize> = ck
        .as_ref()
        .map(|c| c.keyframes.iter().map(|k| k.frame).collect())
        .unwrap_or_default();
    let mut restored: Vec<StoredKeyframe> = Vec::new();
    let mut gt = Trajectory {
        stamps: Vec::new(),
        poses: Vec::new(),
    };
    let mut perceiver: Option<Perceiver> = None;
    let mut since_checkpoint = 0usize;
    let mut processed = 0usize;
    let mut t_start = Instant::now();
    let mut index = 0usize;
    let mut simulated = opts
        .simulate_prior
        .as_ref()
        .map(|c| (c.clone(), StdRng::seed_from_u64(c.seed)));
    let mut semantic_eval: Vec<(usize, crate::io::frame::SemanticInput)> = Vec::new();
    for frame in seq.by_ref() {
        let mut frame = super::frame::downscale(frame?, f);
        if let Some((sim, rng)) = &mut simulated {
            frame.prior = simulate_prior(&frame, sim, rng);
        }
        if let Some(p) = frame.gt_pose {
            gt.stamps.push(frame.timestamp);
            gt.poses.push(p);
        }
        if index < next_frame {
            if kf_frames.contains(&index)
                && let Some(c) = &ck
            {
                restored.push(restored_keyframe(c, frame, index, cfg, &intrinsics)?);
            }
            index += 1;
            continue;
        }
        if perceiver.is_none() {
            perceiver = Some(match &ck {
                Some(c) => resume(gpu, c, cfg, &intrinsics, std::mem::take(&mut restored))?,
                None => Perceiver::new(gpu, &intrinsics, cfg)?,
            });
            t_start = Instant::now();
        }
        let p = perceiver.as_mut().expect("created above");
        let eval_input = super::semantic_run::wanted(index, semantic_eval.len())
            .then(|| frame.semantic.clone())
            .flatten();
        let res = p.process(frame)?;
        if let Some(input) = eval_input
            && !res.keyframe
        {
            semantic_eval.push((res.index, input));
        }
        processed += 1;
        let fps = processed as f64 / t_start.elapsed().as_secs_f64().max(1e-9);
        progress(&Progress {
            frame: &res,
            total,
            fps,
        });
        if res.keyframe {
            since_checkpoint += 1;
        }
        let every = cfg.output.checkpoint_every;
        if every > 0 && since_checkpoint >= every {
            p.settle()?;
            write_run_checkpoint(out, p, cfg, index + 1)?;
            since_checkpoint = 0;
        }
        index += 1;
        if opts.stop_after.is_some_and(|n| processed >= n) {
            // A deliberate stop (tests of resume): leave a checkpoint, write no outputs.
            p.settle()?;
            write_run_checkpoint(out, p, cfg, index)?;
            return Ok(Metrics::default());
        }
    }
    let loop_s = t_start.elapsed().as_secs_f64();
    let Some(p) = perceiver else {
        return Err(Error::Config(if index == 0 {
            "the sequence has no frames".into()
        } else {
            format!("the checkpoint resumes at frame {next_frame}, the sequence has {index}")
        }));
    };
    let prior_metrics = ck.map(|c| c.metrics).unwrap_or_default();
    let finished = p.finish()?;
    let mut mapper = finished.mapper;

    let mut metrics = Metrics {
        fps: processed as f64 / loop_s.max(1e-9),
        frames: finished.trajectory.poses.len(),
        keyframes: finished.keyframes.len(),
        lost_frames: finished.lost.clone(),
        device: Some(xgs_raster::gpu::describe(&gpu.info)),
        timings_ms: prior_metrics.timings_ms,
        ..Default::default()
    };
    for (k, v) in finished
        .timings
        .timings_ms
        .iter()
        .chain(&mapper.timings.timings_ms)
        .chain(mapper.semantic.iter().flat_map(|s| &s.timings.timings_ms))
    {
        let t = metrics.timings_ms.entry(k.clone()).or_default();
        t.total_ms += v.total_ms;
        t.calls += v.calls;
    }
    if let Some(s) = &opts.simulate_prior {
        metrics.notes.push(format!(
            "prior: SIMULATED from sensor depth and ground truth (depth scale {}, noise {}, pose noise {} m / {} rad), not a VFM",
            s.scale, s.noise, s.pose_noise_m, s.pose_noise_rad
        ));
    }
    metrics.notes.push(format!(
        "mode {:?}, {} frames at {}×{}; mapping inserted {} and pruned {} Gaussians",
        cfg.mode,
        metrics.frames,
        intrinsics.width,
        intrinsics.height,
        mapper.gaussians_inserted,
        mapper.gaussians_pruned
    ));
    let (psnr_v, ssim_v, renders) = evaluate_keyframes(&mut mapper, out, cfg.output.renders)?;
    metrics.psnr = psnr_v;
    metrics.ssim = ssim_v;
    let classes = match &opts.semantic_classes {
        Some(p) if p.is_file() => Some(super::semantic_eval::ClassList::read(p)?),
        _ => None,
    };
    let (miou, panels) = super::semantic_run::semantic_outputs(
        &mut mapper,
        out,
        &intrinsics,
        &finished.trajectory,
        &semantic_eval,
        classes.as_ref(),
        &keyframe_picks(&finished.keyframes, cfg.output.renders),
    )?;
    metrics.semantic_miou = miou;
    let mut renders = renders;
    renders.extend(panels);
    let g = mapper.gaussians()?;
    metrics.gaussians = g.len();
    write_map(&out.join(MAP_DIR), &mapper.map_data(g)?)?;
    let written = write_outputs(
        out,
        &RunOutputs {
            trajectory: finished.trajectory,
            keyframes: finished.keyframes,
            ground_truth: (!gt.poses.is_empty()).then_some(gt),
            metrics,
            renders,
        },
    )?;
    let ck_dir = out.join(CHECKPOINT_DIR);
    if ck_dir.exists() {
        std::fs::remove_dir_all(&ck_dir).map_err(|e| Error::io(&ck_dir, e))?;
    }
    Ok(written)
}

/// `count` keyframes evenly spread from the first to the last (as `evaluate_keyframes`).
fn keyframe_picks(records: &[crate::slam::outputs::KeyframeRecord], count: usize) -> Vec<usize> {
    let frames: Vec<usize> = records.iter().map(|k| k.frame).collect();
    let k = count.min(frames.len());
    let picked: BTreeSet<usize> = (0..k)
        .map(|i| frames[i * (frames.len() - 1) / (k - 1).max(1)])
        .collect();
    picked.into_iter().collect()
}

fn restored_keyframe(
    ck: &Checkpoint,
    frame: crate::io::Frame,
    index: usize,
    cfg: &SlamConfig,
    intrinsics: &crate::camera::Intrinsics,
) -> Result<StoredKeyframe> {
    let record = ck
        .keyframes
        .iter()
        .find(|k| k.frame == index)
        .expect("index taken from these records");
    let f = PreparedFrame::new(frame, intrinsics.width, intrinsics.height, cfg.mode)?;
    Ok(StoredKeyframe {
        frame: index,
        stamp: record.stamp,
        pose: record.pose,
        rgb: f.rgb,
        depth: f.depth,
        exposure: Default::default(),
        touched: Vec::new(),
        source: PathBuf::from(format!("frame {index}")),
        semantic: f.semantic,
    })
}

fn resume(
    gpu: &GpuContext,
    ck: &Checkpoint,
    cfg: &SlamConfig,
    intrinsics: &crate::camera::Intrinsics,
    keyframes: Vec<StoredKeyframe>,
) -> Result<Perceiver> {
    let mut mapper = Mapper::new(gpu, intrinsics, cfg);
    let snapshot = mapper.restore(
        &ck.map.gaussians,
        ck.keyframe_window(&cfg.keyframes),
        keyframes,
    )?;
    Perceiver::resume(
        gpu,
        intrinsics,
        cfg,
        Resumed {
            mapper,
            snapshot,
            trajectory: ck.trajectory.clone(),
            keyframes: ck.keyframes.clone(),
            lost: ck.metrics.lost_frames.clone(),
        },
    )
}

fn write_run_checkpoint(
    out: &Path,
    p: &Perceiver,
    cfg: &SlamConfig,
    next_frame: usize,
) -> Result<()> {
    let Some(map) = p.settled_map() else {
        return Ok(());
    };
    let gpu_map = &map.gaussians;
    let gaussians = gpu_map.download(p.gpu())?;
    let ck = Checkpoint {
        map: MapData {
            gaussians,
            semantic: None,
        },
        trajectory: p.trajectory().clone(),
        window: map.window.keyframes().to_vec(),
        keyframes: p.keyframes().to_vec(),
        next_frame,
        config_hash: cfg.hash_hex(),
        metrics: Metrics {
            frames: p.frames(),
            keyframes: p.keyframes().len(),
            lost_frames: p.lost_frames().to_vec(),
            ..Default::default()
        },
    };
    write_checkpoint(out, &ck)
}

/// PSNR/SSIM over every keyframe (render with the keyframe's exposure against its image) and
/// `renders/` images of `count` keyframes spread over the run.
fn evaluate_keyframes(
    mapper: &mut Mapper,
    out: &Path,
    count: usize,
) -> Result<(Option<f64>, Option<f64>, Vec<PathBuf>)> {
    let frames: Vec<usize> = mapper.keyframes().keys().copied().collect();
    let (mut sum_p, mut sum_s, mut n) = (0.0, 0.0, 0usize);
    // `count` keyframes evenly spread from the first to the last.
    let k = count.min(frames.len());
    let picked: BTreeSet<usize> = (0..k)
        .map(|i| frames[i * (frames.len() - 1) / (k - 1).max(1)])
        .collect();
    let mut renders = Vec::new();
    for &f in &frames {
        let Some(r) = mapper.render_keyframe(f)? else {
            continue;
        };
        let kf = &mapper.keyframes()[&f];
        let e = kf.exposure;
        let rendered: Vec<[f32; 3]> = r
            .rgb
            .iter()
            .map(|c| c.map(|v| (e.a * v + e.b).clamp(0.0, 1.0)))
            .collect();
        let gt: Vec<[f32; 3]> = kf
            .rgb
            .pixels()
            .map(|p| p.0.map(|c| c as f32 / 255.0))
            .collect();
        let (w, h) = (r.width, r.height);
        let p = psnr(&rendered, &gt, w, h, None)?;
        if p.is_finite() {
            sum_p += p;
        }
        sum_s += ssim(&rendered, &gt, w, h)?;
        n += 1;
        if picked.contains(&f) {
            let rel = PathBuf::from("renders").join(format!("kf_{f:05}.png"));
            write_keyframe_render(&out.join(&rel), &kf.rgb, &rendered, &r.depth, &r.alpha)?;
            renders.push(rel);
        }
    }
    if n == 0 {
        return Ok((None, None, renders));
    }
    Ok((Some(sum_p / n as f64), Some(sum_s / n as f64), renders))
}
