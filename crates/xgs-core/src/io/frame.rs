//! The frame type every reader produces.

use std::path::PathBuf;
use std::sync::Arc;

use crate::Result;
use crate::camera::Intrinsics;
use crate::depth::DepthImage;
use crate::se3::Pose;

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
        /// Columns of the region map.
        width: u32,
        /// Rows of the region map.
        height: u32,
        /// Region id per pixel, row-major.
        region_ids: Vec<u16>,
        /// Feature dimension D.
        dim: usize,
        /// One D-vector per region, row-major.
        features: Vec<f32>,
    },
    /// A dense `dim × height × width` feature map (usually lower resolution than the image).
    Dense {
        /// Columns of the feature map.
        width: u32,
        /// Rows of the feature map.
        height: u32,
        /// Feature dimension D.
        dim: usize,
        /// `dim × height × width`, channel-major.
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
    /// The VFM prior for this frame, when the sequence has priors (`prior/` or a prior folder).
    pub prior: Option<Prior>,
    /// Semantic supervision for this frame, when the sequence has semantic inputs.
    pub semantic: Option<SemanticInput>,
    /// The RGB file (or container) the frame came from, for messages.
    pub source: PathBuf,
    /// Row-major, one entry per pixel: `false` where the image holds no observation (an
    /// undistorted frame's borders, which map outside the sensor and are black). Losses and
    /// evaluation skip those pixels. `None`: every pixel is observed.
    pub observed: Option<Arc<[bool]>>,
}

/// Which dataset layout a sequence folder was detected as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// TUM RGB-D: `rgb.txt`, `depth.txt`, `groundtruth.txt`.
    Tum,
    /// Replica as NICE-SLAM ships it: `results/`, `traj.txt`.
    Replica,
    /// A ScanNet `SensReader` export: `color/`, `depth/`, `pose/`, `intrinsic/`.
    ScanNet,
    /// A ROS 2 recording (`.mcap`).
    Mcap,
    /// Any image folder with a `camera.toml`.
    Generic,
    /// xgs's built-in synthetic scene (what `xgs run` renders without a sequence); not a
    /// layout on disk.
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
    /// The camera of every frame (without distortion once frames are undistorted).
    fn intrinsics(&self) -> &Intrinsics;
    /// The layout the sequence was read as.
    fn layout(&self) -> Layout;
    /// Number of frames, when known up front.
    fn len_hint(&self) -> Option<usize>;
}
