//! The Perceiver: online Gaussian-splatting SLAM on the GPU.
//!
//! [`Perceiver::process`] takes one frame at a time: it tracks the frame against the newest map
//! snapshot, decides whether it is a keyframe, and hands keyframes to mapping, which grows,
//! prunes and optimises the map and publishes a new snapshot. With `parallel`, mapping runs on
//! its own thread sharing the one wgpu device: keyframes go to it over a channel, snapshots come
//! back over another, and tracking picks up the newest snapshot at the start of each frame — the
//! map crosses threads as a GPU-side copy, never through the host. While a keyframe is being
//! mapped, tracking keeps using the previous snapshot and takes no new keyframe. [`run`] wraps
//! this into a whole run over a sequence with outputs, checkpoints and resume.
//!
//! The rooms, in the order a frame meets them (each imports only rooms above it in this list
//! or beside it, never the one after it; `tests/house.rs` checks it):
//!
//! - [`config`]: [`SlamConfig`], every knob of the loop, and the CPU profile;
//! - [`frame`]: a frame made ready for the optimisers ([`PreparedFrame`]), its exposure, the
//!   keyframe policy and window;
//! - [`files`]: what a run measures and writes (metrics, outputs, report, checkpoints);
//! - [`semantic`]: the semantic phase (codeword logits distilled with geometry frozen);
//! - [`mapping`]: the [`Mapper`] (insertion, optimisation over the window, pruning) and the
//!   [`MapSnapshot`] it publishes;
//! - [`tracking`]: the [`Tracker`], which aligns a frame to a render of that snapshot;
//! - [`online`]: the loop itself — the [`Perceiver`], the scheduler that places mapping, a
//!   whole [`run`] with held-out views and semantic outputs.
//!
//! A frame's way through: [`crate::io::Frame`] → [`PreparedFrame`] (linear colour, the depth
//! this mode uses) → [`Tracker::track`] → [`Mapper::add_keyframe`] when it is a keyframe.
//! Everything that holds a wgpu device or GPU buffers lives in `tracking`, `mapping`,
//! `semantic` and `online`; `config`, `frame` and `files` are CPU only and testable without a
//! device.

// The rooms' parts are public for xgs-cli, xgs-py, the benchmarks and the integration tests,
// not as an API: `Perceiver` and `run` are the entry points.
pub mod config;
pub mod files;
pub mod frame;
pub mod mapping;
pub mod online;
pub mod semantic;
pub mod tracking;

pub use config::{Mode, Sampling, SlamConfig};
pub use frame::exposure::Exposure;
pub use frame::prepared_frame::PreparedFrame;
pub use mapping::mapper::{Mapper, StoredKeyframe};
pub use mapping::snapshot::{FAR, MapSnapshot, NEAR, gpu_camera};
pub use online::frame_loop::Perceiver;
pub use online::heldout::HeldOut;
pub use online::results::{Finished, FrameResult, Resumed};
pub use online::{run, status};
pub use tracking::tracker::{Tracked, Tracker};
