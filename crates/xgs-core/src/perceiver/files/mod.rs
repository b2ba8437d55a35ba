//! The files of a run: what it measured ([`metrics`]), the names and readers of a run folder
//! ([`run_files`]), the outputs it leaves ([`outputs`]: trajectory, keyframes, metrics, the
//! HTML [`report`] with its keyframe [`renders`]), its [`checkpoint`]s for `--resume`, and what
//! `xgs view` reads back ([`view_source`]). CPU only: nothing here holds a GPU buffer.

pub mod checkpoint;
pub mod metrics;
pub mod outputs;
#[doc(hidden)]
pub mod renders;
#[doc(hidden)]
pub mod report;
pub mod run_files;
#[doc(hidden)]
pub mod svg;
pub mod view_source;

#[cfg(test)]
mod checkpoint_tests;
#[cfg(test)]
mod outputs_tests;
#[cfg(test)]
mod report_browser_tests;
