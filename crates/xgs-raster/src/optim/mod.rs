//! Optimisation on the GPU: iterations of render → loss → backward → Adam with no CPU readback
//! in between (the loss lands in a history ring the caller reads every few iterations).
//!
//! Two kinds of step, the two halves of SLAM:
//! - [`Optimizer::step_gaussians`]: the Gaussians' parameters, camera fixed (mapping);
//! - [`Optimizer::step_pose`]: the camera pose in a GPU
//!   [`CameraPose`](crate::kernels::layout::CameraPose) buffer, Gaussians fixed (tracking):
//!   pose-only backward, Adam on τ, then `pose_update` composes `exp(τ)` in place.
//!
//! Renders run GPU-driven (see [`Renderer::set_gpu_driven`](crate::Renderer::set_gpu_driven));
//! the capacity is sized from one exact render at construction and re-checked by
//! [`Optimizer::sync`].
//!
//! The files: `inputs` (the target and the learning rates a step is given), `optimizer` (what
//! both kinds of step share: the buffers, the loss, the history), `mapping` and `tracking`
//! (the steps).

mod inputs;
mod mapping;
mod optimizer;
mod tracking;

pub use inputs::{LearningRates, Target};
pub use mapping::PoseVariable;
pub use optimizer::Optimizer;
