//! A run's checkpoints: writing one as the run goes ([`write_run_checkpoint`]) and picking a
//! run up from one (`xgs run --resume`: [`resume`] restores the map, the trajectory, the
//! keyframes and the semantic state, and checks the run is the same one).

use super::frame_loop::Perceiver;
use super::heldout::HeldOut;
use super::results::Resumed;
use crate::error::Source;
use crate::map::MapData;
use crate::perceiver::config::SlamConfig;
use crate::perceiver::files::checkpoint::{
    CHECKPOINT_DIR, Checkpoint, RunSource, read_checkpoint, write_checkpoint,
};
use crate::perceiver::files::metrics::Metrics;
use crate::perceiver::frame::prepared_frame::PreparedFrame;
use crate::perceiver::mapping::mapper::{Mapper, StoredKeyframe};
use crate::{Error, Result};
use std::path::Path;
use std::sync::Arc;
use xgs_raster::GpuContext;

/// With `resume`, the checkpoint in `out`, checked against this configuration and source.
pub(super) fn open_checkpoint(
    out: &Path,
    cfg: &SlamConfig,
    source: &RunSource,
    resume: bool,
) -> Result<Option<Checkpoint>> {
    if !resume {
        return Ok(None);
    }
    let ck = read_checkpoint(out)?;
    ck.check_config(out, cfg)?;
    ck.check_source(out, source)?;
    Ok(Some(ck))
}

pub(super) fn restored_keyframe(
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
        source: Source::Frame(index),
        semantic: f.semantic,
        observed: f.observed,
    })
}

/// Errors when a frame re-read for a resume is not the frame the checkpoint tracked.
pub(super) fn check_restamp(
    out: &Path,
    ck: &Checkpoint,
    frame: &crate::io::Frame,
    index: usize,
) -> Result<()> {
    let stored = ck.trajectory.stamps.get(index).copied();
    // The checkpoint's trajectory stores stamps with 6 decimals.
    if stored.is_none_or(|s| (s - frame.timestamp).abs() > 2e-6) {
        return Err(Error::mismatch(
            out.join(CHECKPOINT_DIR),
            format!(
                "frame {index} ({}) has stamp {:.6}, the checkpoint {}: not the sequence it was written from",
                frame.source.display(),
                frame.timestamp,
                stored.map_or("has no such frame".into(), |s| format!("{s:.6}"))
            ),
        ));
    }
    Ok(())
}

/// What resuming re-read from the frames before the checkpoint.
#[derive(Default)]
pub(super) struct Restored {
    pub(super) keyframes: Vec<StoredKeyframe>,
    pub(super) prior_poses: Vec<Option<crate::se3::Pose>>,
    pub(super) held_out: HeldOut,
}

pub(super) fn resume(
    gpu: &GpuContext,
    ck: &Checkpoint,
    cfg: &SlamConfig,
    intrinsics: &crate::camera::Intrinsics,
    restored: Restored,
) -> Result<Perceiver> {
    let mut mapper = Mapper::new(gpu, intrinsics, cfg);
    let snapshot = mapper.restore(
        &ck.map.gaussians,
        ck.keyframe_window(&cfg.keyframes),
        restored.keyframes,
        restored_semantics(ck).as_ref(),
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
            prior_poses: restored.prior_poses,
            tracking_losses: ck.tracking_losses.clone(),
            tracking_iterations: ck.metrics.tracking_iterations,
            held_out: restored.held_out,
        },
    )
}

pub(super) fn write_run_checkpoint(
    out: &Path,
    p: &Perceiver,
    cfg: &SlamConfig,
    source: &RunSource,
    next_frame: usize,
    fps: f64,
) -> Result<()> {
    let Some(map) = p.settled_map() else {
        return Ok(());
    };
    let gpu_map = &map.gaussians;
    let gaussians = gpu_map.download(p.gpu())?;
    let (map_data, semantic) = semantic_checkpoint(gaussians, map.semantic.as_ref());
    let ck = Checkpoint {
        map: map_data,
        semantic,
        trajectory: p.trajectory().clone(),
        window: map.window.keyframes().to_vec(),
        keyframes: p.keyframes().to_vec(),
        next_frame,
        config_hash: cfg.hash_hex(),
        source: source.clone(),
        tracking_losses: p.tracking_losses(),
        metrics: Metrics {
            fps,
            tracking_iterations: p.tracking_iterations(),
            frames: p.frames(),
            keyframes: p.keyframes().len(),
            lost_frames: p.lost_frames().to_vec(),
            ..Default::default()
        },
    };
    write_checkpoint(out, &ck)
}

/// The checkpoint's map (logits as features, codebook, supervision) and semantic section
/// (N, M, reservoir) from a snapshot's geometry and semantic state.
pub(super) fn semantic_checkpoint(
    mut gaussians: xgs_raster::Gaussians,
    state: Option<&crate::perceiver::semantic::phase::SemanticState>,
) -> (
    MapData,
    Option<crate::perceiver::files::checkpoint::SemanticCheckpoint>,
) {
    let Some(st) = state.filter(|s| s.logits.len() == gaussians.len() * s.codewords as usize)
    else {
        return (
            MapData {
                gaussians,
                semantic: None,
            },
            None,
        );
    };
    gaussians.channels = st.codewords;
    gaussians.features = st.logits.to_vec();
    let section = crate::perceiver::files::checkpoint::SemanticCheckpoint {
        counts: st.vq.counts.clone(),
        sums: st.vq.sums.clone(),
        reservoir: st.reservoir.to_vec(),
    };
    let map = MapData {
        gaussians,
        semantic: Some(st.to_map("checkpoint", None)),
    };
    (map, Some(section))
}

/// The semantic state a checkpoint restores (its map's logits, codebook and supervision with
/// its semantic section), when it has one.
pub(super) fn restored_semantics(
    ck: &Checkpoint,
) -> Option<crate::perceiver::semantic::phase::SemanticState> {
    use crate::perceiver::semantic::phase::{SemanticState, VqHost};
    let (sem, section) = (ck.map.semantic.as_ref()?, ck.semantic.as_ref()?);
    let g = &ck.map.gaussians;
    Some(SemanticState {
        logits: Arc::new(g.features.clone()),
        supervision: Arc::new(
            sem.supervision
                .clone()
                .unwrap_or_else(|| vec![1.0; g.len()]),
        ),
        codewords: g.channels,
        dim: sem.dim,
        vq: Arc::new(VqHost {
            codebook: sem.codebook.clone(),
            counts: section.counts.clone(),
            sums: section.sums.clone(),
        }),
        reservoir: Arc::new(section.reservoir.clone()),
    })
}
