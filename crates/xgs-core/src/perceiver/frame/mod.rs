//! A frame as the Perceiver sees it, before tracking and mapping take it: linear colour and
//! the depth this mode uses ([`prepared_frame`]), its brightness change against the map
//! ([`exposure`]), and whether it becomes a keyframe ([`keyframes`]: the policy and the
//! window of keyframes mapping optimises). CPU only.

#[doc(hidden)]
pub mod exposure;
#[doc(hidden)]
pub mod keyframes;
#[doc(hidden)]
pub mod prepared_frame;

#[cfg(test)]
mod keyframes_tests;
#[cfg(test)]
mod prepared_frame_tests;
