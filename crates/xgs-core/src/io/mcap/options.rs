//! What a caller chooses of an MCAP recording (topics, association, stride, side folders) and
//! the stem that keys a frame's side files; apart from the reader so that its parts need not
//! reach back into it.

use std::path::PathBuf;

/// Which topics to read; `None` chooses automatically where that is unambiguous.
#[derive(Clone, Debug, PartialEq)]
pub struct McapOptions {
    /// The colour image topic (`Image` or `CompressedImage`).
    pub rgb_topic: Option<String>,
    /// The depth image topic.
    pub depth_topic: Option<String>,
    /// The `CameraInfo` topic of the colour camera.
    pub camera_info_topic: Option<String>,
    /// A `PoseStamped` or `TFMessage` topic with ground truth.
    pub pose_topic: Option<String>,
    /// For TF ground truth: the child frame whose transform is the camera pose.
    pub tf_child_frame: Option<String>,
    /// Largest stamp difference (seconds) for associating depth and ground truth to colour.
    pub max_dt: f64,
    /// Undistort colour (bilinear) and depth (nearest) when CameraInfo has distortion; the
    /// sequence then reports the pinhole camera. Off: frames and intrinsics keep the distortion.
    pub undistort: bool,
    /// Read every k-th colour frame (≥ 1), in stamp order.
    pub stride: usize,
    /// Stop after this many frames (after `stride`).
    pub max_frames: Option<usize>,
    /// A prior folder (laid out like `io/prior.rs`'s `prior/`) whose files are keyed by
    /// [`frame_stem`]; it must exist.
    pub prior_dir: Option<PathBuf>,
    /// A folder laid out like `io/semantic.rs`'s `semantic/`, keyed by [`frame_stem`]; it must
    /// exist.
    pub semantic_dir: Option<PathBuf>,
}

/// The file stem a frame's prior and semantic files have beside an MCAP recording (which has
/// no file per frame): its colour stamp with 6 decimals, as in TUM file names.
pub fn frame_stem(stamp: f64) -> String {
    format!("{stamp:.6}")
}

impl Default for McapOptions {
    fn default() -> Self {
        McapOptions {
            rgb_topic: None,
            depth_topic: None,
            camera_info_topic: None,
            pose_topic: None,
            tf_child_frame: None,
            max_dt: 0.02,
            undistort: true,
            stride: 1,
            max_frames: None,
            prior_dir: None,
            semantic_dir: None,
        }
    }
}

/// Topic choices [`crate::io::OpenOptions`] passes on to the MCAP reader (see [`McapOptions`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct McapTopics {
    /// See [`McapOptions::rgb_topic`].
    pub rgb_topic: Option<String>,
    /// See [`McapOptions::depth_topic`].
    pub depth_topic: Option<String>,
    /// See [`McapOptions::camera_info_topic`].
    pub camera_info_topic: Option<String>,
    /// See [`McapOptions::pose_topic`].
    pub pose_topic: Option<String>,
    /// See [`McapOptions::tf_child_frame`].
    pub tf_child_frame: Option<String>,
}
