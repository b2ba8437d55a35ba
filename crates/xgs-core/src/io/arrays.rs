//! Frames from raw arrays: what a camera driver, a ROS 2 message or a NumPy caller (the Python
//! wheel) hands over instead of a dataset folder. [`FrameArrays::into_frame`] checks every
//! array against the frame's size and for values the Perceiver cannot use, and names the
//! frame and the array in its error.

use std::path::PathBuf;

use crate::depth::DepthImage;
use crate::io::frame::{Frame, Prior, SemanticInput};
use crate::se3::Pose;
use crate::{Error, Result};

/// A frame's colour, row-major `height × width × 3`.
#[derive(Clone, Debug, PartialEq)]
pub enum RgbData {
    /// 8-bit RGB.
    U8(Vec<u8>),
    /// RGB in [0, 1] (rounded to 8 bits, as images from files are).
    F32(Vec<f32>),
}

/// One frame as arrays (row-major, `width × height` pixels each).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameArrays {
    /// Position in the stream (0-based).
    pub index: usize,
    /// Seconds.
    pub timestamp: f64,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// The colour image.
    pub rgb: Option<RgbData>,
    /// Sensor depth in metres, registered to the colour image; 0 = no measurement.
    pub depth: Option<Vec<f32>>,
    /// A VFM's depth in metres (RGB + prior mode); 0 = no prediction.
    pub prior_depth: Option<Vec<f32>>,
    /// A VFM's camera-to-world pose (RGB + prior mode).
    pub prior_pose: Option<Pose>,
    /// Ground-truth camera-to-world pose (the first frame anchors the map in its frame).
    pub gt_pose: Option<Pose>,
    /// Semantic supervision (checked here: region ids against the table, finite features).
    pub semantic: Option<SemanticInput>,
}

fn check_depth(at: &PathBuf, name: &str, d: &[f32], w: u32, h: u32) -> Result<()> {
    let n = w as usize * h as usize;
    if d.len() != n {
        return Err(Error::mismatch(
            at,
            format!("{name} has {} values, the {w}×{h} frame {n}", d.len()),
        ));
    }
    if let Some(i) = d.iter().position(|z| !z.is_finite() || *z < 0.0) {
        return Err(Error::invalid(
            at,
            format!(
                "{name} is {} at pixel (x {}, y {}): depths must be finite and ≥ 0 (0 = no depth; replace NaN by 0)",
                d[i],
                i % w as usize,
                i / w as usize
            ),
        ));
    }
    Ok(())
}

/// Checks a semantic input's own consistency (not its size against the frame: a dense map is
/// usually coarser than the image; region maps are checked against the frame by the
/// Perceiver, after any downscaling).
pub fn check_semantic(at: &PathBuf, s: &SemanticInput) -> Result<()> {
    match s {
        SemanticInput::Regions {
            width,
            height,
            region_ids,
            dim,
            features,
        } => {
            let n = *width as usize * *height as usize;
            if region_ids.len() != n {
                return Err(Error::mismatch(
                    at,
                    format!(
                        "region map has {} ids, its {width}×{height} size {n}",
                        region_ids.len()
                    ),
                ));
            }
            if *dim == 0 || !features.len().is_multiple_of(*dim) {
                return Err(Error::invalid(
                    at,
                    format!(
                        "region features: {} values are not rows of D = {dim}",
                        features.len()
                    ),
                ));
            }
            let regions = features.len() / dim;
            if let Some(id) = region_ids
                .iter()
                .find(|&&r| r != SemanticInput::BACKGROUND && r as usize >= regions)
            {
                return Err(Error::invalid(
                    at,
                    format!(
                        "region id {id} has no row in the {regions}-row feature table (background is {})",
                        SemanticInput::BACKGROUND
                    ),
                ));
            }
            finite_features(at, features)
        }
        SemanticInput::Dense {
            width,
            height,
            dim,
            features,
        } => {
            let n = *dim * *width as usize * *height as usize;
            if n == 0 || features.len() != n {
                return Err(Error::mismatch(
                    at,
                    format!(
                        "dense features have {} values, D × h × w = {dim} × {height} × {width} = {n}",
                        features.len()
                    ),
                ));
            }
            finite_features(at, features)
        }
    }
}

fn finite_features(at: &PathBuf, f: &[f32]) -> Result<()> {
    match f.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(Error::invalid(
            at,
            format!("semantic features: non-finite value {} at index {i}", f[i]),
        )),
        None => Ok(()),
    }
}

impl FrameArrays {
    /// The label frames from arrays carry in messages instead of a file name.
    pub fn source(&self) -> PathBuf {
        PathBuf::from(format!("frame {}", self.index))
    }

    /// Checks the arrays and builds the [`Frame`] the Perceiver takes.
    pub fn into_frame(self) -> Result<Frame> {
        let at = self.source();
        let (w, h) = (self.width, self.height);
        if w == 0 || h == 0 || w > crate::camera::MAX_SIDE || h > crate::camera::MAX_SIDE {
            return Err(Error::invalid(
                &at,
                format!(
                    "image size {w}×{h} is out of 1..={}",
                    crate::camera::MAX_SIDE
                ),
            ));
        }
        if !self.timestamp.is_finite() {
            return Err(Error::invalid(&at, "timestamp is not finite"));
        }
        let n3 = w as usize * h as usize * 3;
        let bytes = match self.rgb {
            None => return Err(Error::invalid(&at, "no colour image")),
            Some(RgbData::U8(v)) => v,
            Some(RgbData::F32(v)) => {
                if let Some(i) = v.iter().position(|c| !(0.0..=1.0).contains(c)) {
                    return Err(Error::invalid(
                        &at,
                        format!(
                            "rgb value {} at pixel (x {}, y {}) is outside [0, 1] (float colour is in [0, 1]; pass uint8 for 0..255)",
                            v[i],
                            (i / 3) % w as usize,
                            i / 3 / w as usize
                        ),
                    ));
                }
                v.iter().map(|c| (c * 255.0).round() as u8).collect()
            }
        };
        if bytes.len() != n3 {
            return Err(Error::mismatch(
                &at,
                format!("rgb has {} values, {w}×{h}×3 = {n3}", bytes.len()),
            ));
        }
        let rgb = image::RgbImage::from_raw(w, h, bytes)
            .ok_or_else(|| Error::Invariant("rgb buffer size checked above".into()))?;
        let image = |d: Vec<f32>| DepthImage {
            width: w,
            height: h,
            data: d,
        };
        if let Some(d) = &self.depth {
            check_depth(&at, "depth", d, w, h)?;
        }
        if let Some(d) = &self.prior_depth {
            check_depth(&at, "prior depth", d, w, h)?;
        }
        for (name, p) in [
            ("prior pose", &self.prior_pose),
            ("ground-truth pose", &self.gt_pose),
        ] {
            if let Some(p) = p {
                let m = p.to_homogeneous();
                if m.iter().any(|v| !v.is_finite()) {
                    return Err(Error::invalid(&at, format!("{name} is not finite")));
                }
            }
        }
        if let Some(s) = &self.semantic {
            check_semantic(&at, s)?;
        }
        let prior = (self.prior_depth.is_some() || self.prior_pose.is_some()).then(|| Prior {
            depth: self.prior_depth.map(image),
            confidence: None,
            pose: self.prior_pose,
        });
        Ok(Frame {
            index: self.index,
            timestamp: self.timestamp,
            rgb,
            depth: self.depth.map(image),
            gt_pose: self.gt_pose,
            prior,
            semantic: self.semantic,
            source: at,
            observed: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> FrameArrays {
        FrameArrays {
            index: 2,
            timestamp: 1.5,
            width: 4,
            height: 3,
            rgb: Some(RgbData::U8(vec![7; 36])),
            depth: Some(vec![1.0; 12]),
            ..FrameArrays::default()
        }
    }

    #[test]
    fn builds_a_frame() {
        let f = base().into_frame().unwrap();
        assert_eq!(f.rgb.dimensions(), (4, 3));
        assert_eq!(f.depth.unwrap().data.len(), 12);
        assert!(f.prior.is_none());
        let mut a = base();
        a.rgb = Some(RgbData::F32(vec![1.0; 36]));
        a.prior_depth = Some(vec![0.0; 12]);
        let f = a.into_frame().unwrap();
        assert_eq!(f.rgb.get_pixel(0, 0).0, [255; 3]);
        assert!(f.prior.unwrap().depth.is_some());
    }

    #[test]
    fn bad_arrays_are_named_errors() {
        let err = |a: FrameArrays| a.into_frame().unwrap_err().to_string();
        let mut a = base();
        a.depth = Some(vec![1.0; 11]);
        assert!(err(a).contains("frame 2: size mismatch: depth has 11 values"));
        let mut a = base();
        a.depth.as_mut().unwrap()[5] = f32::NAN;
        let e = err(a);
        assert!(e.contains("depth is NaN at pixel (x 1, y 1)"), "{e}");
        let mut a = base();
        a.rgb = Some(RgbData::F32(vec![2.0; 36]));
        assert!(err(a).contains("outside [0, 1]"));
        let mut a = base();
        a.rgb = Some(RgbData::U8(vec![0; 35]));
        assert!(err(a).contains("rgb has 35 values"));
        let mut a = base();
        a.semantic = Some(SemanticInput::Regions {
            width: 4,
            height: 3,
            region_ids: vec![3; 12],
            dim: 2,
            features: vec![0.5; 4],
        });
        assert!(err(a).contains("region id 3 has no row"));
        let mut a = base();
        a.semantic = Some(SemanticInput::Dense {
            width: 2,
            height: 2,
            dim: 3,
            features: vec![0.5; 11],
        });
        assert!(err(a).contains("dense features have 11 values"));
    }
}
