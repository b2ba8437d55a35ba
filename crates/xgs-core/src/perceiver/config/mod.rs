//! `SlamConfig`: every knob of the Perceiver's SLAM loop, with the defaults of the X-GS paper
//! (§ implementation details) and, where the paper is silent, MonoGS's `base_config.yaml`.
//!
//! The TOML form is what `xgs config` prints and what `xgs run --config` reads. Unknown keys are
//! rejected (a typo must not silently fall back to a default) and every value is range-checked,
//! the error naming the key, so a bad config fails before any GPU work starts.
//!
//! The sections: [`slam`] (the whole [`SlamConfig`], its mode, schedule and outputs),
//! [`tracking`], [`mapping`] (keyframes and mapping), [`semantic`]; [`profile`] scales the
//! counts for a CPU adapter.

mod checks;
// The TOML reference (`xgs config --doc`) is an internal of xgs-cli.
#[doc(hidden)]
pub mod doc;
pub mod mapping;
pub mod profile;
pub mod semantic;
pub mod slam;
pub mod tracking;

#[cfg(test)]
mod range_tests;
#[cfg(test)]
mod tests;

pub use mapping::{KeyframeConfig, MappingConfig, Sampling};
pub use semantic::SemanticConfig;
pub use slam::{Mode, OutputConfig, ScheduleConfig, SlamConfig};
pub use tracking::{TrackingConfig, TrackingMethod};
