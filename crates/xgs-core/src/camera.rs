//! Pinhole intrinsics with OpenCV radial-tangential distortion (k1, k2, p1, p2, k3).

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
    /// OpenCV order (k1, k2, p1, p2, k3); `None` for an undistorted pinhole.
    #[serde(default)]
    pub distortion: Option<[f64; 5]>,
}
