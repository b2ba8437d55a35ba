//! Readers: every dataset layout becomes a stream of [`Frame`]s, never the whole sequence in
//! memory.

pub mod cdr;
pub mod frame;
pub mod mcap;
pub mod trajectory;

pub use frame::{DepthImage, Frame, Layout, Sequence};
