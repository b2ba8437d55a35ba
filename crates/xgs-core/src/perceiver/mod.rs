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
//!
//! The rooms: [`frame_loop`] (the [`Perceiver`]: one frame at a time, the trajectory),
//! [`scheduler`] (where mapping runs, when its map may be tracked against), [`tracker`],
//! [`mapper`], the semantic phase ([`semantic`], with its targets and evaluation), held-out
//! evaluation ([`heldout`]) and [`shared`], what they all use. Exposure, CPU maths, lives in
//! [`crate::slam::exposure`].
//!
//! One loop, two halves: this module is the GPU half (everything that holds a wgpu device or
//! GPU buffers: [`tracker`], [`mapper`], the mapping thread, held-out rendering, semantic
//! distillation); [`crate::slam`] is the CPU half it calls for policy (keyframes, insertion,
//! pruning), configuration and the files a run writes. A frame's way through:
//! [`crate::io::Frame`] → [`PreparedFrame`] (linear colour, the depth this mode uses) →
//! [`Tracker::track`] → [`Mapper::add_keyframe`] when it is a keyframe.

// The loop's parts are public for xgs-cli's benchmarks and the integration tests, not as an
// API: `Perceiver` and `run` are the entry points.
mod finish;
pub mod frame_loop;
#[doc(hidden)]
pub mod heldout;
#[doc(hidden)]
pub mod mapper;
#[doc(hidden)]
pub mod prepared_frame;
pub mod probe;
pub mod run;
#[doc(hidden)]
pub mod scheduler;
mod score_pool;
#[doc(hidden)]
pub mod semantic;
#[doc(hidden)]
pub mod semantic_eval;
#[doc(hidden)]
pub mod semantic_run;
mod semantic_targets;
pub mod shared;
pub mod status;
#[doc(hidden)]
pub mod tracker;
mod vq_seeding;

#[cfg(test)]
mod prepared_frame_tests;

pub use crate::slam::exposure::Exposure;
pub use frame_loop::{Finished, FrameResult, Perceiver, Resumed};
pub use heldout::HeldOut;
pub use mapper::{Mapper, StoredKeyframe};
pub use prepared_frame::PreparedFrame;
pub use shared::{FAR, MapSnapshot, NEAR, gpu_camera};
pub use tracker::{Tracked, Tracker};
