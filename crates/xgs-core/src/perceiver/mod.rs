//! The Perceiver: online Gaussian-splatting SLAM on the GPU.
//!
//! [`Perceiver::process`] takes one frame at a time: it tracks the frame against the newest map
//! snapshot ([`tracker`]), decides whether it is a keyframe, and hands keyframes to mapping
//! ([`mapper`]), which grows, prunes and optimises the map and publishes a new snapshot. With
//! `parallel`, mapping runs on its own thread sharing the one wgpu device: keyframes go to it
//! over a channel, snapshots come back over another, and tracking picks up the newest snapshot
//! at the start of each frame — the map crosses threads as a GPU-side copy, never through the
//! host. While a keyframe is being mapped, tracking keeps using the previous snapshot and
//! takes no new keyframe. [`run`] wraps this into a whole run over a sequence with outputs,
//! checkpoints and resume.

pub mod frame;
pub mod heldout;
pub mod mapper;
pub mod run;
pub mod semantic;
pub mod semantic_eval;
pub mod semantic_run;
mod semantic_targets;
pub mod status;
pub mod tracker;

#[cfg(test)]
mod frame_tests;

use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;
use std::time::Instant;

use xgs_raster::{Camera, GpuContext, GpuGaussians};

pub use frame::{Exposure, PreparedFrame};
pub use heldout::HeldOut;
pub use mapper::{Mapper, StoredKeyframe};
pub use tracker::{Tracked, Tracker};

use crate::camera::Intrinsics;
use crate::io::Frame;
use crate::io::trajectory::Trajectory;
use crate::se3::{Pose, to_gpu_camera};
use crate::slam::SlamConfig;
use crate::slam::keyframes::KeyframeWindow;
use crate::slam::outputs::{KeyframeRecord, Metrics};
use crate::{Error, Result};

/// Clip planes of every render (metres).
pub const NEAR: f32 = 0.01;
pub const FAR: f32 = 100.0;

/// The GPU camera of a camera-to-world pose.
pub fn gpu_camera(pose: &Pose, intrinsics: &Intrinsics) -> Camera {
    to_gpu_camera(pose, intrinsics, NEAR, FAR)
}

/// A frozen map for tracking: a GPU copy of the Gaussians and the keyframe window as mapping
/// left it (touched counts refer to this copy's indices).
pub struct MapSnapshot {
    pub gaussians: GpuGaussians,
    /// Increases with every map edit; tracking re-sizes its buffers when it changes.
    pub version: u64,
    pub window: KeyframeWindow,
}

impl MapSnapshot {
    pub fn newest(&self) -> &crate::slam::keyframes::Keyframe {
        self.window
            .newest()
            .expect("snapshots are made after the first keyframe")
    }
}

/// What happened to one frame.
#[derive(Clone, Debug)]
pub struct FrameResult {
    /// Position in the stream (0-based).
    pub index: usize,
    pub stamp: f64,
    pub pose: Pose,
    pub keyframe: bool,
    pub lost: bool,
    pub lost_reason: String,
    pub iterations: u32,
    pub converged: bool,
    /// Gaussians in the map tracking used.
    pub gaussians: usize,
    pub keyframes: usize,
}

enum Msg {
    Keyframe(Box<StoredKeyframe>),
    Finish,
}

enum Mapping {
    Inline(Box<Mapper>),
    Thread {
        to: Sender<Msg>,
        from: Receiver<Result<Arc<MapSnapshot>>>,
        join: JoinHandle<Mapper>,
    },
    /// Transient, while switching states.
    Gone,
}

/// The state a checkpoint restores.
pub struct Resumed {
    /// Restored with [`Mapper::restore`].
    pub mapper: Mapper,
    pub snapshot: Arc<MapSnapshot>,
    pub trajectory: Trajectory,
    pub keyframes: Vec<KeyframeRecord>,
    pub lost: Vec<usize>,
    /// The prior's pose of every frame so far (re-read from the sequence), for the next
    /// frame's initial pose.
    pub prior_poses: Vec<Option<Pose>>,
    /// [`Tracker::recent_losses`] at the checkpoint.
    pub tracking_losses: Vec<f32>,
    /// Tracking iterations so far.
    pub tracking_iterations: u64,
    /// Non-keyframes before the checkpoint (re-read), for the end-of-run evaluation.
    pub held_out: HeldOut,
}

/// Everything a finished run hands back.
pub struct Finished {
    pub mapper: Mapper,
    pub trajectory: Trajectory,
    pub keyframes: Vec<KeyframeRecord>,
    pub lost: Vec<usize>,
    /// Tracking's timers (mapping's are in `mapper.timings`).
    pub timings: Metrics,
    /// Non-keyframes for the end-of-run evaluation.
    pub held_out: HeldOut,
}

pub struct Perceiver {
    gpu: GpuContext,
    cfg: SlamConfig,
    intrinsics: Intrinsics,
    tracker: Tracker,
    mapping: Mapping,
    map: Option<Arc<MapSnapshot>>,
    pending: bool,
    trajectory: Trajectory,
    prior_poses: Vec<Option<Pose>>,
    keyframes: Vec<KeyframeRecord>,
    lost: Vec<usize>,
    exposure: Exposure,
    timings: Metrics,
    held_out: HeldOut,
}

impl Perceiver {
    pub fn new(gpu: &GpuContext, intrinsics: &Intrinsics, cfg: &SlamConfig) -> Result<Perceiver> {
        cfg.validate()?;
        let mapper = Mapper::new(gpu, intrinsics, cfg);
        Ok(Self::with_mapper(gpu, intrinsics, cfg, mapper))
    }

    fn with_mapper(
        gpu: &GpuContext,
        intrinsics: &Intrinsics,
        cfg: &SlamConfig,
        mapper: Mapper,
    ) -> Perceiver {
        let mapping = if cfg.parallel {
            spawn_mapping(mapper)
        } else {
            Mapping::Inline(Box::new(mapper))
        };
        Perceiver {
            gpu: gpu.clone(),
            cfg: cfg.clone(),
            intrinsics: *intrinsics,
            tracker: Tracker::new(gpu, intrinsics, &cfg.tracking, cfg.mode),
            mapping,
            map: None,
            pending: false,
            trajectory: Trajectory {
                stamps: Vec::new(),
                poses: Vec::new(),
            },
            prior_poses: Vec::new(),
            keyframes: Vec::new(),
            lost: Vec::new(),
            exposure: Exposure::default(),
            timings: Metrics::default(),
            held_out: HeldOut::default(),
        }
    }

    /// Continues a run from a checkpoint's state.
    pub fn resume(
        gpu: &GpuContext,
        intrinsics: &Intrinsics,
        cfg: &SlamConfig,
        state: Resumed,
    ) -> Result<Perceiver> {
        cfg.validate()?;
        let Resumed {
            mut mapper,
            snapshot,
            trajectory,
            keyframes,
            lost,
            mut prior_poses,
            tracking_losses,
            tracking_iterations,
            held_out,
        } = state;
        mapper.timings = Metrics::default();
        let mut p = Self::with_mapper(gpu, intrinsics, cfg, mapper);
        p.map = Some(snapshot);
        prior_poses.resize(trajectory.poses.len(), None);
        p.prior_poses = prior_poses;
        p.tracker.restore_losses(&tracking_losses);
        p.held_out = held_out;
        p.timings.tracking_iterations = tracking_iterations;
        p.trajectory = trajectory;
        p.keyframes = keyframes;
        p.lost = lost;
        Ok(p)
    }

    pub fn gpu(&self) -> &GpuContext {
        &self.gpu
    }

    /// Frames processed so far.
    pub fn frames(&self) -> usize {
        self.trajectory.poses.len()
    }

    pub fn keyframes(&self) -> &[KeyframeRecord] {
        &self.keyframes
    }

    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    pub fn lost_frames(&self) -> &[usize] {
        &self.lost
    }

    /// Tracking iterations over every frame so far.
    pub fn tracking_iterations(&self) -> u64 {
        self.timings.tracking_iterations
    }

    /// The tracker's recent final losses (checkpoints keep them).
    pub fn tracking_losses(&self) -> Vec<f32> {
        self.tracker.recent_losses()
    }

    /// The newest snapshot, if mapping has caught up with every keyframe (what a consistent
    /// checkpoint needs).
    pub fn settled_map(&self) -> Option<&Arc<MapSnapshot>> {
        if self.pending {
            None
        } else {
            self.map.as_ref()
        }
    }

    /// Waits for mapping to finish the pending keyframe, if any.
    pub fn settle(&mut self) -> Result<()> {
        if let Mapping::Thread { from, .. } = &self.mapping
            && self.pending
        {
            let snap = from
                .recv()
                .map_err(|_| Error::Config("the mapping thread stopped".into()))??;
            self.map = Some(snap);
            self.pending = false;
        }
        Ok(())
    }

    fn poll_mapping(&mut self) -> Result<()> {
        if let Mapping::Thread { from, .. } = &self.mapping {
            while let Ok(snap) = from.try_recv() {
                self.map = Some(snap?);
                self.pending = false;
            }
        }
        Ok(())
    }

    /// The initial pose of the next frame: the prior's relative motion when this and the
    /// previous frame have prior poses, else constant velocity (the first frame: below).
    fn initial_pose(&self, prior: Option<&Pose>, gt: Option<&Pose>) -> Pose {
        let poses = &self.trajectory.poses;
        let Some(last) = poses.last() else {
            // As MonoGS: the first frame anchors the map in the ground truth's frame when there
            // is one (so the trajectory plots over it unaligned), else at the origin.
            return gt.copied().unwrap_or_else(Pose::identity);
        };
        if let (Some(p), Some(Some(prev_p))) = (prior, self.prior_poses.last()) {
            return last * (prev_p.inverse() * p);
        }
        match poses.len() {
            1 => *last,
            n => last * (poses[n - 2].inverse() * last),
        }
    }

    /// Tracks one frame, and maps it if it becomes a keyframe.
    pub fn process(&mut self, frame: Frame) -> Result<FrameResult> {
        let f = PreparedFrame::new(
            frame,
            self.intrinsics.width,
            self.intrinsics.height,
            self.cfg.mode,
        )?;
        let index = self.frames();
        self.poll_mapping()?;
        if self.map.is_none() {
            // Nothing to track against until the first keyframe is mapped.
            self.settle()?;
        }
        let init = self.initial_pose(f.prior_pose.as_ref(), f.gt_pose.as_ref());
        let t0 = Instant::now();
        let tracked = match &self.map {
            Some(map) => Some(self.tracker.track(map, &f, &init, self.exposure)?),
            None => None,
        };
        let track_ms = t0.elapsed().as_secs_f64() * 1e3;
        self.timings.add_time("tracking", track_ms);
        if let Some(t) = &tracked {
            self.timings.tracking_iterations += t.iterations as u64;
            if let Some(ms) = t.fwd_ms {
                self.timings.add_time("tracking_fwd", ms);
            }
            if let Some(ms) = t.bwd_ms {
                self.timings.add_time("tracking_bwd", ms);
            }
        }
        let (pose, lost, lost_reason, iterations, converged) = match &tracked {
            Some(t) => (
                t.pose,
                t.lost,
                t.lost_reason.clone(),
                t.iterations,
                t.converged,
            ),
            None => (init, false, String::new(), 0, false),
        };
        let keyframe = match (&tracked, &self.map) {
            (None, _) => true,
            (Some(t), Some(map)) => {
                !self.pending
                    && !t.lost
                    && map.window.should_add(
                        index,
                        &t.pose,
                        t.median_depth,
                        &t.touched,
                        &self.cfg.keyframes,
                    )
            }
            (Some(_), None) => false,
        };
        if let Some(t) = &tracked
            && !t.lost
        {
            self.exposure = t.exposure;
        }
        let frame_exposure = tracked.as_ref().map_or(self.exposure, |t| t.exposure);
        if lost {
            self.lost.push(index);
        }
        let gaussians = self.map.as_ref().map_or(0, |m| m.gaussians.len as usize);
        self.trajectory.stamps.push(f.stamp);
        self.trajectory.poses.push(pose);
        self.prior_poses.push(f.prior_pose);
        if keyframe {
            self.keyframes.push(KeyframeRecord {
                frame: index,
                stamp: f.stamp,
                pose,
            });
            let kf = StoredKeyframe {
                frame: index,
                stamp: f.stamp,
                pose,
                touched: tracked.map(|t| t.touched).unwrap_or_default(),
                exposure: self.exposure,
                depth: f.depth,
                rgb: f.rgb,
                source: std::path::PathBuf::from(format!("frame {index}")),
                semantic: f.semantic,
            };
            self.send_keyframe(kf)?;
        } else {
            self.held_out.offer(index, f.rgb, Some(frame_exposure));
        }
        Ok(FrameResult {
            index,
            stamp: self.trajectory.stamps[index],
            pose,
            keyframe,
            lost,
            lost_reason,
            iterations,
            converged,
            gaussians,
            keyframes: self.keyframes.len(),
        })
    }

    fn send_keyframe(&mut self, kf: StoredKeyframe) -> Result<()> {
        match &mut self.mapping {
            Mapping::Inline(m) => {
                self.map = Some(m.add_keyframe(kf)?);
            }
            Mapping::Thread { to, .. } => {
                to.send(Msg::Keyframe(Box::new(kf)))
                    .map_err(|_| Error::Config("the mapping thread stopped".into()))?;
                self.pending = true;
            }
            Mapping::Gone => unreachable!("mapping is only gone inside finish"),
        }
        Ok(())
    }

    /// As [`Perceiver::finish`] without the colour refinement (a run stopped early).
    pub fn finish_unrefined(mut self) -> Result<Finished> {
        self.cfg.color_refinement_iterations = 0;
        self.finish()
    }

    /// Waits for mapping, runs the end-of-run colour refinement and hands everything back.
    pub fn finish(mut self) -> Result<Finished> {
        self.settle()?;
        let mut mapper = match std::mem::replace(&mut self.mapping, Mapping::Gone) {
            Mapping::Inline(m) => *m,
            Mapping::Thread { to, join, .. } => {
                let _ = to.send(Msg::Finish);
                join.join()
                    .map_err(|_| Error::Config("the mapping thread panicked".into()))?
            }
            Mapping::Gone => unreachable!("finish runs once"),
        };
        let t0 = Instant::now();
        mapper.refine_colour(self.cfg.color_refinement_iterations)?;
        if self.cfg.color_refinement_iterations > 0 {
            mapper
                .timings
                .add_time("color_refinement", t0.elapsed().as_secs_f64() * 1e3);
        }
        Ok(Finished {
            mapper,
            trajectory: self.trajectory,
            keyframes: self.keyframes,
            lost: self.lost,
            timings: self.timings,
            held_out: self.held_out,
        })
    }
}

fn spawn_mapping(mut mapper: Mapper) -> Mapping {
    let (to, rx) = channel::<Msg>();
    let (tx, from) = channel();
    let join = std::thread::Builder::new()
        .name("xgs-mapping".into())
        .spawn(move || {
            while let Ok(Msg::Keyframe(kf)) = rx.recv() {
                if tx.send(mapper.add_keyframe(*kf)).is_err() {
                    break;
                }
            }
            mapper
        })
        .expect("spawning a thread only fails when the OS is out of resources");
    Mapping::Thread { to, from, join }
}
