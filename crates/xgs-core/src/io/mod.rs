//! Readers: every dataset layout becomes a stream of [`Frame`]s, never the whole sequence in
//! memory.
//!
//! [`open`] (default options) and [`open_sequence`] (with [`OpenOptions`]) detect the layout
//! and return a [`Sequence`]; each reader lists its frames (paths and timestamps only), then
//! the loader decodes them on a prefetch worker a few frames ahead. Priors (`prior/`) and
//! semantic inputs (`semantic/`) beside any layout are attached per frame.

pub mod arrays;
mod atomic;
pub mod camera_toml;
// Byte-level decoders the fuzz targets drive directly; not an API.
#[doc(hidden)]
pub mod cdr;
mod detect;
pub(crate) mod frame;
pub(crate) mod generic;
pub(crate) mod images;
pub(crate) mod loader;
pub(crate) mod matrix;
pub mod mcap;
pub mod npy;
mod options;
pub(crate) mod prefetch;
pub(crate) mod prior;
pub(crate) mod replica;
pub(crate) mod scannet;
pub(crate) mod semantic;
pub mod trajectory;
// Readers are reached through `open`/`open_sequence`; `tum` stays reachable for the fuzz
// target of its list parser.
#[doc(hidden)]
pub mod tum;

pub use crate::depth::DepthImage;
pub use arrays::{FrameArrays, RgbData};
pub use atomic::write_atomic;
pub use detect::{detect_layout, open, open_sequence};
pub use frame::{Frame, Layout, Prior, SemanticInput, Sequence};
pub use options::OpenOptions;

#[cfg(test)]
mod layout_tests;
