//! What every room of the Perceiver shares: the frozen map mapping hands tracking, and the
//! render camera of a pose (one near and far plane for every render).

use xgs_raster::{Camera, GpuGaussians};

use crate::camera::Intrinsics;
use crate::camera::to_gpu_camera;
use crate::perceiver::frame::keyframes::{Keyframe, KeyframeWindow};
use crate::perceiver::semantic::phase::SemanticState;
use crate::se3::Pose;

/// Near clip plane of every render (metres).
pub const NEAR: f32 = 0.01;
/// Far clip plane of every render (metres).
pub const FAR: f32 = 100.0;

/// The GPU camera of a camera-to-world pose.
pub fn gpu_camera(pose: &Pose, intrinsics: &Intrinsics) -> Camera {
    to_gpu_camera(pose, intrinsics, NEAR, FAR)
}

/// A frozen map for tracking: a GPU copy of the Gaussians and the keyframe window as mapping
/// left it (touched counts refer to this copy's indices).
pub struct MapSnapshot {
    /// The GPU copy tracking renders.
    pub gaussians: GpuGaussians,
    /// Increases with every map edit; tracking re-sizes its buffers when it changes.
    pub version: u64,
    /// The keyframe window as mapping left it.
    pub window: KeyframeWindow,
    /// The semantic state matching `gaussians` (checkpoints), when semantics ran.
    pub semantic: Option<SemanticState>,
}

impl MapSnapshot {
    /// The newest keyframe of the window.
    pub fn newest(&self) -> &Keyframe {
        self.window
            .newest()
            .expect("snapshots are made after the first keyframe")
    }
}
