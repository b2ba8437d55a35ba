//! Readers: every dataset layout becomes a stream of [`Frame`]s, never the whole sequence in
//! memory.
//!
//! [`open_sequence`] detects the layout; each reader lists its frames (paths and timestamps
//! only), then `loader` decodes them on the `prefetch` worker a few frames ahead. Priors
//! (`prior/`) and semantic inputs (`semantic/`) beside any layout are attached per frame.

pub mod camera_toml;
pub mod cdr;
pub mod detect;
pub mod frame;
pub mod generic;
pub mod images;
pub mod loader;
pub mod matrix;
pub mod mcap;
pub mod prefetch;
pub mod prior;
pub mod replica;
pub mod scannet;
pub mod semantic;
pub mod trajectory;
pub mod tum;

pub use detect::{OpenOptions, detect_layout, open_sequence};
pub use frame::{DepthImage, Frame, Layout, Sequence};

#[cfg(test)]
mod layout_tests;
