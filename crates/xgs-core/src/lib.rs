//! xgs-core: everything the Perceiver reads, computes with and writes, except the rasterizer.
//!
//! Its job is the geometry (SE(3), cameras), the dataset and prior readers, evaluation (ATE,
//! RPE, PSNR, SSIM), map files, synthetic scenes and, on top of xgs-raster, SLAM itself. Data
//! flows one way: reader ([`io`]) → perceiver ([`perceiver`]) → map ([`map`]) → thinker
//! ([`thinker`]). It must not print, parse command lines or own a
//! terminal (that is xgs-cli), and must not panic on user data: every reader returns a typed
//! [`Error`] naming the file (or frame) and the problem.
//!
//! # Use from Rust
//!
//! Four short paths, each re-exported here:
//!
//! - **Open a sequence**: [`open`] detects the layout (TUM RGB-D, Replica, ScanNet, ROS 2
//!   MCAP, a generic image folder) and streams [`Frame`]s; [`open_sequence`] takes
//!   [`OpenOptions`] (stride, frame limit, priors, semantic inputs).
//! - **Run the Perceiver frame by frame**: [`Perceiver::new`], then [`Perceiver::process`] per
//!   frame (a [`FrameResult`]: pose, keyframe or not, lost or not), then
//!   [`Perceiver::finish`] for the trajectory and the map. [`perceiver::online::run::run`] does a
//!   whole run with the files `xgs run` writes (map, metrics, report, checkpoints).
//! - **Read and write maps**: [`read_map`] / [`write_map`] for a map folder, [`read_ply`] /
//!   [`write_ply`] for a standard 3DGS PLY ([`MapData`]).
//! - **Evaluate a trajectory**: [`evaluate_files`] on two TUM files, or [`evaluate`] on two
//!   [`Trajectory`]s: ATE and RPE after SE(3) or Sim(3) alignment ([`TrajEval`]).
//!
//! A whole loop on a tiny built-in synthetic scene (runs on any Vulkan, Metal or DX12 adapter,
//! lavapipe included):
//!
//! ```
//! use std::path::Path;
//!
//! use xgs_core::synth::{SynthConfig, write_scene};
//! use xgs_core::{Alignment, GpuContext, OpenOptions, Perceiver, SlamConfig, Trajectory};
//!
//! # fn main() -> xgs_core::Result<()> {
//! // A 48×36 room in the TUM layout: RGB, depth and ground truth.
//! let dir = tempfile::tempdir().unwrap();
//! write_scene(dir.path(), &SynthConfig::with_size(48, 36), None)?;
//!
//! let opts = OpenOptions { max_frames: Some(3), ..OpenOptions::default() };
//! let seq = xgs_core::open_sequence(dir.path(), &opts)?;
//! let gpu = GpuContext::new(None)?;
//! let mut cfg = SlamConfig { parallel: false, ..SlamConfig::default() };
//! cfg.tracking.iterations = 20; // a doctest, not a benchmark
//! cfg.mapping.iterations = 20;
//! cfg.mapping.initial_iterations = 50;
//! cfg.color_refinement_iterations = 0;
//!
//! let mut perceiver = Perceiver::new(&gpu, seq.intrinsics(), &cfg)?;
//! for frame in seq {
//!     let r = perceiver.process(frame?)?;
//!     println!("frame {}: keyframe {}, {} Gaussians", r.index, r.keyframe, r.gaussians);
//! }
//! let finished = perceiver.finish()?;
//! let map = finished.map()?;
//! assert!(!map.gaussians.is_empty());
//!
//! let ply = dir.path().join("map.ply");
//! xgs_core::write_ply(&ply, &map)?;
//! assert_eq!(xgs_core::read_ply(&ply)?.gaussians.len(), map.gaussians.len());
//!
//! let gt = Trajectory::read_tum(&dir.path().join("groundtruth.txt"))?;
//! let eval = xgs_core::evaluate(
//!     &gt,
//!     &finished.trajectory,
//!     Alignment::Se3,
//!     xgs_core::eval::traj::DEFAULT_MAX_DIFF,
//!     Path::new("estimate"),
//! )?;
//! assert_eq!(eval.matched, 3);
//! println!("ATE RMSE {:.4} m", eval.ate.rmse);
//! # Ok(())
//! # }
//! ```
//!
//! Evaluating two trajectory files, as `evo_ape tum gt.txt est.txt -a` does:
//!
//! ```no_run
//! use xgs_core::eval::traj::DEFAULT_MAX_DIFF;
//! use xgs_core::{Alignment, evaluate_files};
//!
//! let e = evaluate_files("gt.txt".as_ref(), "est.txt".as_ref(), Alignment::Se3, DEFAULT_MAX_DIFF)?;
//! println!("ATE RMSE {:.4} m over {} poses", e.ate.rmse, e.matched);
//! if let Some(rpe) = &e.rpe_trans {
//!     println!("RPE {:.4} m", rpe.rmse);
//! }
//! # Ok::<(), xgs_core::Error>(())
//! ```

#![warn(missing_docs)]

pub mod camera;
pub mod depth;
pub mod error;
pub mod eval;
pub mod io;
pub mod map;
pub mod perceiver;
pub mod runs;
pub mod se3;
pub mod synth;
pub mod thinker;
pub mod view;

pub use camera::Intrinsics;
pub use depth::DepthImage;
pub use error::{Error, Result, Source};
pub use eval::{Alignment, TrajEval, evaluate, evaluate_files};
pub use io::trajectory::Trajectory;
pub use io::{Frame, Layout, OpenOptions, Sequence, open, open_sequence};
pub use map::{MapData, read_map, read_ply, write_map, write_ply};
pub use perceiver::{Finished, FrameResult, Mode, Perceiver, SlamConfig};
pub use se3::Pose;
/// The GPU device every GPU entry point takes (from xgs-raster, so one dependency suffices).
pub use xgs_raster::GpuContext;
