//! Dense RGB-D odometry against a render: the tracker's fast path.
//!
//! Instead of differentiating the rasterizer at every pose step, the map is rendered once at a
//! predicted pose (the *reference*) and the observed frame is aligned to that render by
//! Gauss–Newton / Levenberg–Marquardt on the 6-DoF pose, coarse to fine over image pyramids:
//! photometric residuals (DVO) plus point-to-plane residuals against the observed depth
//! (KinectFusion), robust (Huber) weights, analytic Jacobians. Every step — the pyramid, each
//! level's linearisations (`odometry_system`) and LM updates (`odometry_solve`) — is recorded
//! into **one submission**, and one readback returns the pose (plus whatever the caller asked
//! to copy along, e.g. the render's touched counts). After the first call at a size, nothing
//! is allocated: buffers, uniform slots and bind groups are reused.
//!
//! The files: `config` (what an alignment is asked and what it answers), `levels` (the
//! pyramid), `align` (the kernels, buffers and the one submission), `readback` (the one
//! readback and the pose matrices' layouts between host and GPU).

mod align;
mod config;
mod levels;
mod readback;

pub use align::Odometry;
pub use config::{OdometryConfig, OdometryResult};
pub use levels::{MIN_LEVEL_SIDE, level_count};
pub use readback::{column_major, row_major};
