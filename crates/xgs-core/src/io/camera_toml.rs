//! `camera.toml`: the camera description any sequence folder may carry (and a generic folder
//! must). Other tools write it too, so the format is fixed here:
//!
//! ```toml
//! fx = 517.3
//! fy = 516.5
//! cx = 318.6
//! cy = 255.3
//! width = 640
//! height = 480
//! distortion = [0.26, -0.95, -0.005, 0.0026, 1.16]   # optional, OpenCV order k1 k2 p1 p2 k3
//! depth_scale = 5000.0                                 # optional, depth units per metre
//! prior_depth_scale = 5000.0                           # optional, for 16-bit PNG depth priors
//! ```
//!
//! `distortion` may have 4 entries (k3 = 0) or 5. Pixel coordinates follow OpenCV (integer =
//! pixel centre). Unknown keys are ignored so that writers may add their own.

use std::path::Path;

use serde::Deserialize;

use crate::camera::Intrinsics;
use crate::{Error, Result};

/// The file name looked for in a sequence root.
pub const FILE_NAME: &str = "camera.toml";

/// `camera.toml`: the camera of a generic image folder.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct CameraToml {
    /// Focal length along x (pixels).
    pub fx: f64,
    /// Focal length along y (pixels).
    pub fy: f64,
    /// Principal point x (pixels).
    pub cx: f64,
    /// Principal point y (pixels).
    pub cy: f64,
    /// Image width (pixels).
    pub width: u32,
    /// Image height (pixels).
    pub height: u32,
    /// OpenCV distortion (k1, k2, p1, p2[, k3]).
    #[serde(default)]
    pub distortion: Option<Vec<f64>>,
    /// Depth PNG units per metre.
    #[serde(default)]
    pub depth_scale: Option<f64>,
    /// Prior depth PNG units per metre.
    #[serde(default)]
    pub prior_depth_scale: Option<f64>,
}

impl CameraToml {
    /// Reads and validates `path`: TOML syntax or type errors are [`Error::Corrupt`], unusable
    /// values [`Error::Invalid`].
    pub fn read(path: &Path) -> Result<CameraToml> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(&text, path)
    }

    /// Parses and validates TOML text; `path` names the source in errors.
    pub fn parse(text: &str, path: &Path) -> Result<CameraToml> {
        let cam: CameraToml =
            toml::from_str(text).map_err(|e| Error::corrupt(path, e.to_string()))?;
        cam.intrinsics(path)?.validate(path)?;
        for (name, v) in [
            ("depth_scale", cam.depth_scale),
            ("prior_depth_scale", cam.prior_depth_scale),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err(Error::invalid(
                    path,
                    format!("{name} = {v} (must be positive and finite)"),
                ));
            }
        }
        Ok(cam)
    }

    /// The camera, distortion normalised to five coefficients.
    pub fn intrinsics(&self, path: &Path) -> Result<Intrinsics> {
        let distortion = match self.distortion.as_deref() {
            None => None,
            Some([k1, k2, p1, p2]) => Some([*k1, *k2, *p1, *p2, 0.0]),
            Some([k1, k2, p1, p2, k3]) => Some([*k1, *k2, *p1, *p2, *k3]),
            Some(other) => {
                return Err(Error::invalid(
                    path,
                    format!(
                        "distortion has {} coefficients, expected 4 or 5",
                        other.len()
                    ),
                ));
            }
        };
        Ok(Intrinsics {
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            width: self.width,
            height: self.height,
            distortion,
        })
    }

    /// Reads `<root>/camera.toml` if it exists.
    pub fn find(root: &Path) -> Result<Option<CameraToml>> {
        let path = root.join(FILE_NAME);
        if path.is_file() {
            Self::read(&path).map(Some)
        } else {
            Ok(None)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "fx = 517.3\nfy = 516.5\ncx = 318.6\ncy = 255.3\nwidth = 640\nheight = 480\n\
                        distortion = [0.26, -0.95, -0.005, 0.0026, 1.16]\ndepth_scale = 5000.0\n";

    #[test]
    fn parses_the_documented_format() {
        let c = CameraToml::parse(GOOD, Path::new("camera.toml")).unwrap();
        let k = c.intrinsics(Path::new("x")).unwrap();
        assert_eq!((k.fx, k.width, k.height), (517.3, 640, 480));
        assert_eq!(k.distortion, Some([0.26, -0.95, -0.005, 0.0026, 1.16]));
        assert_eq!(c.depth_scale, Some(5000.0));
        let minimal = "fx=1\nfy=1\ncx=0\ncy=0\nwidth=2\nheight=2\nextra_key='ignored'\ndistortion=[0.1,0,0,0]";
        let m = CameraToml::parse(minimal, Path::new("c")).unwrap();
        assert_eq!(
            m.intrinsics(Path::new("c")).unwrap().distortion,
            Some([0.1, 0.0, 0.0, 0.0, 0.0])
        );
    }

    #[test]
    fn bad_files_name_the_file() {
        let p = Path::new("seq/camera.toml");
        let corrupt = [
            "fx = ",
            "fx = 1\nfy = 1\ncx = 0\ncy = 0\nwidth = -5\nheight = 2",
            "fy = 1",
            "fx = 'a'",
        ];
        for text in corrupt {
            let e = CameraToml::parse(text, p).unwrap_err();
            assert!(matches!(e, Error::Corrupt { .. }), "{text}: {e}");
            assert!(e.to_string().starts_with("seq/camera.toml"), "{e}");
        }
        let base = "fy = 1\ncx = 0\ncy = 0\nwidth = 2\nheight = 2\n";
        let invalid = [
            format!("fx = 0\n{base}"),
            format!("fx = nan\n{base}"),
            format!("fx = 1\n{}", base.replace("width = 2", "width = 0")),
            format!("fx = 1\n{base}distortion = [1, 2]"),
            format!("fx = 1\n{base}depth_scale = -1"),
            format!("fx = 1\n{base}prior_depth_scale = 0"),
        ];
        for text in &invalid {
            let e = CameraToml::parse(text, p).unwrap_err();
            assert!(matches!(e, Error::Invalid { .. }), "{text}: {e}");
            assert!(e.to_string().starts_with("seq/camera.toml"), "{e}");
        }
        let e = CameraToml::read(Path::new("/nonexistent/camera.toml")).unwrap_err();
        assert!(matches!(e, Error::Missing { .. }));
    }
}
