//! The frame type every reader produces.

use std::path::PathBuf;

use crate::Result;
use crate::camera::Intrinsics;
use crate::se3::Pose;

/// A depth map in metres, row-major; 0 marks an invalid pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthImage {
    pub width: u32,
    pub height: u32,
    pub data: Vec<f32>,
}

impl DepthImage {
    pub fn get(&self, x: u32, y: u32) -> f32 {
        self.data[(y * self.width + x) as usize]
    }
}

/// Depth (and optionally pose) predicted by a vision foundation model for one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Prior {
    /// Metres, possibly up to an unknown global scale; 0 = no prediction.
    pub depth: Option<DepthImage>,
    /// Per-pixel confidence, same size as `depth`, larger = more trusted.
    pub confidence: Option<DepthImage>,
    /// Camera-to-world, possibly up to scale.
    pub pose: Option<Pose>,
}

/// Semantic supervision for one frame, in either of the paper's two pathways.
#[derive(Clone, Debug, PartialEq)]
pub enum SemanticInput {
    /// Region ids per pixel (`region_ids[y·w + x]`, [`SemanticInput::BACKGROUND`] = no label)
    /// and a feature table `features[r·dim .. (r+1)·dim]` for region `r`.
    Regions {
        width: u32,
        height: u32,
        region_ids: Vec<u16>,
        dim: usize,
        features: Vec<f32>,
    },
    /// A dense `dim × height × width` feature map (usually lower resolution than the image).
    Dense {
        width: u32,
        height: u32,
        dim: usize,
        features: Vec<f32>,
    },
}

impl SemanticInput {
    /// Region id that marks unlabelled pixels.
    pub const BACKGROUND: u16 = u16::MAX;
}

/// One frame of a sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Position in the sequence, from 0.
    pub index: usize,
    /// Seconds (dataset clock).
    pub timestamp: f64,
    /// 8-bit RGB, undistorted when the camera has distortion.
    pub rgb: image::RgbImage,
    /// Sensor depth, registered to `rgb`.
    pub depth: Option<DepthImage>,
    /// Ground-truth camera-to-world pose, when the dataset has one for this frame.
    pub gt_pose: Option<Pose>,
    pub prior: Option<Prior>,
    pub semantic: Option<SemanticInput>,
    /// The RGB file (or container) the frame came from, for messages.
    pub source: PathBuf,
}

/// Which dataset layout a sequence folder was detected as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    Tum,
    Replica,
    ScanNet,
    Mcap,
    Generic,
    Synthetic,
}

impl std::fmt::Display for Layout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Layout::Tum => "TUM RGB-D",
            Layout::Replica => "Replica (NICE-SLAM layout)",
            Layout::ScanNet => "ScanNet export",
            Layout::Mcap => "MCAP (ROS 2)",
            Layout::Generic => "generic image folder",
            Layout::Synthetic => "xgs synthetic scene",
        })
    }
}

/// A stream of frames with its camera. Readers prefetch a little ahead; they never hold the
/// whole sequence.
pub trait Sequence: Iterator<Item = Result<Frame>> + Send {
    fn intrinsics(&self) -> &Intrinsics;
    fn layout(&self) -> Layout;
    /// Number of frames, when known up front.
    fn len_hint(&self) -> Option<usize>;
}
