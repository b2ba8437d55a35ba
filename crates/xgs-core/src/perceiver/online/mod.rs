//! The online loop: the [`Perceiver`](frame_loop::Perceiver) takes one frame at a time
//! ([`frame_loop`]), the [`scheduler`] decides where mapping runs and when its map may be
//! tracked against, and [`run`] wraps it into a whole run over a sequence with outputs,
//! checkpoints, resume and held-out evaluation ([`heldout`]); [`status`] is what a run reports
//! while it goes.

mod finish;
pub mod frame_loop;
#[doc(hidden)]
pub mod heldout;
mod pose_book;
pub mod results;
mod resume;
pub mod run;
#[doc(hidden)]
pub mod scheduler;
mod score_pool;
#[doc(hidden)]
pub mod semantic_run;
pub mod status;
