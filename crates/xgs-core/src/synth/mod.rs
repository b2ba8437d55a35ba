//! Procedural indoor scenes with ground truth, rendered by an independent CPU ray caster.
//!
//! [`write_scene`] renders a [`room::Room`] along a smooth camera arc and writes it in the TUM
//! RGB-D layout (so every TUM reader can open it) plus semantic inputs: instance maps, region
//! maps (region id = instance id) and a per-frame feature table whose row `r` is the embedding
//! of instance `r`'s class.

pub mod embed;
pub mod export;
mod files;
pub mod prior_sim;
// The ray-cast room behind `write_scene`; public for xgs-cli, not an API.
#[doc(hidden)]
pub mod room;
mod semantics;
mod tum;

use std::path::PathBuf;

use crate::camera::Intrinsics;
use crate::io::trajectory::Trajectory;
use crate::{Error, Result};

pub use embed::ClassEmbeddings;
pub use export::{write_scene_as, write_scene_as_with};
pub use room::{NO_INSTANCE, Room, View};
pub use tum::write_scene;

/// Depth PNG units per metre (TUM's convention).
pub const DEPTH_SCALE: f64 = 5000.0;

/// What to render. Defaults are small so a scene renders in well under a second in debug.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthConfig {
    /// Image width (pixels).
    pub width: u32,
    /// Image height (pixels).
    pub height: u32,
    /// Frames along the camera arc.
    pub frames: usize,
    /// Seeds the layout, textures and random class embeddings.
    pub seed: u64,
    /// Focal length along x (pixels).
    pub fx: f64,
    /// Focal length along y (pixels).
    pub fy: f64,
    /// Principal point x (pixels).
    pub cx: f64,
    /// Principal point y (pixels).
    pub cy: f64,
    /// Radius of the camera arc around the room's vertical axis, metres.
    pub arc_radius: f64,
    /// Angle the arc spans, degrees.
    pub arc_degrees: f64,
    /// Camera height above the floor, metres.
    pub camera_height: f64,
    /// Close the room with a ceiling.
    pub ceiling: bool,
    /// Dimension of the random class embeddings (ignored with a user table).
    pub feature_dim: usize,
    /// Seconds between frames; the first frame is at 1.0 s.
    pub frame_interval: f64,
    /// How the camera moves along its path.
    pub motion: Motion,
}

/// The camera's motion along the arc.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Motion {
    /// A gentle arc looking at the room's middle (about 2° of rotation per frame).
    #[default]
    Arc,
    /// Rotation-heavy: the same arc travelled slowly, with yaw and roll sweeps on top (peaks
    /// near 85°/s and 60°/s at 30 FPS, like a handheld camera panning), the case where
    /// tracking's coarse levels and motion prior matter most.
    Sweep,
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig::with_size(96, 72)
    }
}

impl SynthConfig {
    /// Defaults for a given image size: a ~62° horizontal field of view, centred principal
    /// point.
    pub fn with_size(width: u32, height: u32) -> Self {
        // Whole-pixel focal lengths keep camera.toml readable.
        let f = (0.83 * width as f64).round().max(1.0);
        SynthConfig {
            width,
            height,
            frames: 24,
            seed: 0,
            fx: f,
            fy: f,
            // OpenCV's convention (integer pixel centres): the image centre is (w − 1) / 2.
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            arc_radius: 1.8,
            arc_degrees: 50.0,
            camera_height: 1.4,
            ceiling: true,
            feature_dim: 16,
            frame_interval: 0.033,
            motion: Motion::Arc,
        }
    }

    /// The pinhole camera of the rendered images.
    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics {
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            width: self.width,
            height: self.height,
            distortion: None,
        }
    }

    fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Config(format!("synth: {m}")));
        if self.width == 0 || self.height == 0 || self.width > 8192 || self.height > 8192 {
            return bad(format!(
                "image size {}×{} must be 1..8192",
                self.width, self.height
            ));
        }
        if self.frames == 0 || self.frames > 100_000 {
            return bad(format!("frames = {} must be 1..100000", self.frames));
        }
        let f = [
            self.fx,
            self.fy,
            self.cx,
            self.cy,
            self.arc_radius,
            self.arc_degrees,
            self.camera_height,
        ];
        if f.iter().any(|v| !v.is_finite()) || self.fx <= 0.0 || self.fy <= 0.0 {
            return bad("intrinsics and path parameters must be finite, focal lengths > 0".into());
        }
        let inside = (0.0..2.4).contains(&self.arc_radius) && self.arc_radius > 0.0;
        if !inside || !(0.1..2.5).contains(&self.camera_height) {
            return bad(
                "the camera path must stay inside the room (arc_radius < 2.4, height 0.1..2.5)"
                    .into(),
            );
        }
        if self.feature_dim == 0 || !(self.frame_interval > 0.0 && self.frame_interval.is_finite())
        {
            return bad("feature_dim must be ≥ 1 and frame_interval > 0".into());
        }
        Ok(())
    }

    /// Timestamp of frame `i`, as written (6 decimals).
    pub fn stamp(&self, i: usize) -> String {
        format!("{:.6}", 1.0 + i as f64 * self.frame_interval)
    }
}

/// What [`write_scene`] produced.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneInfo {
    /// The folder written.
    pub dir: PathBuf,
    /// The camera.
    pub intrinsics: Intrinsics,
    /// Frames written.
    pub frames: usize,
    /// Ground truth, camera-to-world, with the written timestamps.
    pub trajectory: Trajectory,
    /// Class of each instance id (index = id).
    pub instance_classes: Vec<String>,
    /// Distinct class names, sorted.
    pub classes: Vec<String>,
    /// Dimension of the per-frame semantic features.
    pub feature_dim: usize,
}

/// Depth in metres → TUM 16-bit units (0 stays 0 = invalid; beyond 13.1 m saturates).
pub fn depth_to_u16(z: f64) -> u16 {
    if z > 0.0 {
        (z * DEPTH_SCALE).round().clamp(1.0, 65535.0) as u16
    } else {
        0
    }
}

#[cfg(test)]
mod tests;
