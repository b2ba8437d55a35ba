//! The depth map type. It sits below both the camera model (which undistorts depth) and the
//! readers (which decode it), so neither has to import the other.

/// A depth map in metres, row-major; 0 marks an invalid pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthImage {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// `width × height` depths, row-major.
    pub data: Vec<f32>,
}

impl DepthImage {
    /// The depth at pixel `(x, y)`; panics outside the image like slice indexing.
    pub fn get(&self, x: u32, y: u32) -> f32 {
        self.data[(y * self.width + x) as usize]
    }
}
