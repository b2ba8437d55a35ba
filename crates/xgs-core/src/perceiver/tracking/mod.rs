//! Tracking: a frame's SE(3) pose aligned to a render of the newest map snapshot
//! ([`tracker`]: Gauss–Newton odometry, then Adam refinement steps), and [`probe`], which
//! starts a tracker from a known pose to see where its minimum sits.

mod adam;
mod gauss_newton;
mod lost;
pub mod probe;
#[doc(hidden)]
pub mod tracker;
