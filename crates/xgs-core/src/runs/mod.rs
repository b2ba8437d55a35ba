//! Whole runs as users ask for them: [`RunRequest`], the one description of `xgs run SEQ --out
//! OUT [flags]` that the command line and Python's `xgs.run` both build, turned here into what
//! [`crate::perceiver::online::run::run`] takes; and [`outdir`], the output folder policy
//! (`--force`, `--resume`) both front ends apply. It sits above the Perceiver and holds no
//! algorithm: checks, the folder policy, and option assembly only.

pub mod outdir;
mod request;

pub use request::{ConfigOverrides, RunRequest};
