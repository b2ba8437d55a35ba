//! Pinhole intrinsics with OpenCV radial-tangential distortion (k1, k2, p1, p2, k3), and
//! [`look_at`], the camera pose that looks from a point at another (synthetic scenes, the
//! Thinker's views, Python's `Camera.look_at`).
//!
//! Pixel convention is OpenCV's: integer pixel coordinates are pixel centres, so the centre of
//! the top-left pixel is (0, 0). Undistortion keeps the same camera matrix (as `cv::undistort`
//! does by default), so an undistorted frame uses the same fx, fy, cx, cy with no distortion.

use std::path::Path;
use std::sync::Arc;

use nalgebra::{Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::depth::DepthImage;
use crate::error::Source;
use crate::se3::{Pose, to_gpu_extrinsics};
use crate::{Error, Result};

/// Camera-to-world pose looking from `eye` at `target`, OpenCV axes, world z up.
pub fn look_at(eye: Point3<f64>, target: Point3<f64>) -> Pose {
    let f = (target - eye).normalize();
    let r = f.cross(&Vector3::z()).normalize();
    let d = f.cross(&r);
    let m = Matrix3::from_columns(&[r, d, f]);
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    Pose::from_parts(eye.coords.into(), rot)
}

/// A GPU camera looking from `camera_to_world` with pinhole `intrinsics` (distortion is ignored:
/// frames reach the GPU already undistorted). The principal point moves by +0.5 px: here pixel
/// centres are at integers (OpenCV), in the rasterizer at `n + 0.5`, so pixel `(u, v)` of an
/// image and of a render look along the same ray.
pub fn to_gpu_camera(
    camera_to_world: &Pose,
    intrinsics: &Intrinsics,
    near: f32,
    far: f32,
) -> xgs_raster::Camera {
    let (rotation, translation) = to_gpu_extrinsics(camera_to_world);
    xgs_raster::Camera {
        rotation,
        translation,
        fx: intrinsics.fx as f32,
        fy: intrinsics.fy as f32,
        cx: (intrinsics.cx + 0.5) as f32,
        cy: (intrinsics.cy + 0.5) as f32,
        width: intrinsics.width,
        height: intrinsics.height,
        near,
        far,
    }
}

/// A pinhole camera (OpenCV conventions: integer pixel centres, x right, y down), with optional radial-tangential distortion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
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
    /// OpenCV order (k1, k2, p1, p2, k3); `None` for an undistorted pinhole.
    #[serde(default)]
    pub distortion: Option<[f64; 5]>,
}

/// Larger images than this per side are refused: a typo in a config would otherwise ask for
/// gigabytes of remap table.
pub const MAX_SIDE: u32 = 1 << 15;

impl Intrinsics {
    /// Checks that the values are usable: fx, fy positive and finite, cx, cy and the distortion
    /// coefficients finite, sizes in 1..=[`MAX_SIDE`]. `at` (a file or a frame) is named in the
    /// error.
    pub fn validate(&self, at: impl Into<Source>) -> Result<()> {
        let at = at.into();
        let bad = |what: String| Err(Error::invalid(&at, format!("bad intrinsics: {what}")));
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} = {v} (must be positive and finite)"));
            }
        }
        for (name, v) in [("cx", self.cx), ("cy", self.cy)] {
            if !v.is_finite() {
                return bad(format!("{name} = {v} (must be finite)"));
            }
        }
        for (name, v) in [("width", self.width), ("height", self.height)] {
            if v == 0 || v > MAX_SIDE {
                return bad(format!("{name} = {v} (must be in 1..={MAX_SIDE})"));
            }
        }
        if let Some(d) = self.distortion
            && d.iter().any(|c| !c.is_finite())
        {
            return bad(format!("distortion {d:?} has a non-finite coefficient"));
        }
        Ok(())
    }

    /// True when there is a non-zero distortion coefficient.
    pub fn has_distortion(&self) -> bool {
        self.distortion.is_some_and(|d| d.iter().any(|&c| c != 0.0))
    }

    /// The same camera without distortion (what an undistorted image has).
    pub fn pinhole(&self) -> Intrinsics {
        Intrinsics {
            distortion: None,
            ..*self
        }
    }

    /// The camera of the images shrunk by the integer factor `f` (1 or 0: unchanged); an error
    /// naming `at` (the images' sequence) when `f` does not divide both sides.
    pub fn downscaled(&self, f: u32, at: &Path) -> Result<Intrinsics> {
        let f = f.max(1);
        if !self.width.is_multiple_of(f) || !self.height.is_multiple_of(f) {
            return Err(Error::Config(format!(
                "downscale = {f} does not divide the {}×{} images of {}",
                self.width,
                self.height,
                at.display()
            )));
        }
        Ok(self.scaled_to(self.width / f, self.height / f))
    }

    /// The camera of the image resampled to `width × height`. Pixel centres are aligned as an
    /// area resize aligns them: `c' = (c + ½)·s − ½`.
    pub fn scaled_to(&self, width: u32, height: u32) -> Intrinsics {
        let sx = f64::from(width) / f64::from(self.width);
        let sy = f64::from(height) / f64::from(self.height);
        Intrinsics {
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
            width,
            height,
            distortion: self.distortion,
        }
    }
}

/// Applies OpenCV radial-tangential distortion to normalised coordinates `(x, y) = (X/Z, Y/Z)`.
pub fn distort(k: &[f64; 5], x: f64, y: f64) -> (f64, f64) {
    let [k1, k2, p1, p2, k3] = *k;
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    (
        x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
        y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
    )
}

/// Jacobian of [`distort`], row-major `[[∂xd/∂x, ∂xd/∂y], [∂yd/∂x, ∂yd/∂y]]`.
fn distort_jacobian(k: &[f64; 5], x: f64, y: f64) -> [[f64; 2]; 2] {
    let [k1, k2, p1, p2, k3] = *k;
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    // ∂radial/∂(r²) · 2.
    let dr = 2.0 * k1 + r2 * (4.0 * k2 + 6.0 * k3 * r2);
    [
        [
            radial + dr * x * x + 2.0 * p1 * y + 6.0 * p2 * x,
            dr * x * y + 2.0 * p1 * x + 2.0 * p2 * y,
        ],
        [
            dr * x * y + 2.0 * p1 * x + 2.0 * p2 * y,
            radial + dr * y * y + 6.0 * p1 * y + 2.0 * p2 * x,
        ],
    ]
}

/// Inverts [`distort`] by Newton's method started at the distorted point. `None` when it does
/// not converge (far outside the region where the polynomial is invertible).
pub fn undistort_point(k: &[f64; 5], xd: f64, yd: f64) -> Option<(f64, f64)> {
    if !(xd.is_finite() && yd.is_finite()) {
        return None;
    }
    let (mut x, mut y) = (xd, yd);
    for _ in 0..50 {
        let (fx, fy) = distort(k, x, y);
        let (ex, ey) = (fx - xd, fy - yd);
        let [[a, b], [c, d]] = distort_jacobian(k, x, y);
        let det = a * d - b * c;
        if !det.is_finite() || det.abs() < 1e-12 {
            return None;
        }
        let dx = (d * ex - b * ey) / det;
        let dy = (a * ey - c * ex) / det;
        x -= dx;
        y -= dy;
        if !(x.is_finite() && y.is_finite()) {
            return None;
        }
        if dx.abs() + dy.abs() < 1e-15 * (1.0 + x.abs() + y.abs()) {
            break;
        }
    }
    let (fx, fy) = distort(k, x, y);
    ((fx - xd).abs() + (fy - yd).abs() < 1e-9).then_some((x, y))
}

/// A remap table computed once per camera: for each pixel of the undistorted image, where to
/// sample the distorted source image.
#[derive(Clone, Debug)]
pub struct Undistorter {
    intrinsics: Intrinsics,
    /// Source pixel coordinates per output pixel, row-major; NaN where the source has none.
    map: Vec<[f32; 2]>,
    /// Per output pixel: the source has it (what `undistort_rgb` does not leave black).
    observed: Arc<[bool]>,
}

impl Undistorter {
    /// Builds the table; `path` names the camera's source in a validation error.
    pub fn new(intrinsics: &Intrinsics, path: &Path) -> Result<Undistorter> {
        intrinsics.validate(path)?;
        let k = intrinsics.distortion.unwrap_or([0.0; 5]);
        let (w, h) = (intrinsics.width, intrinsics.height);
        let mut map = Vec::with_capacity(w as usize * h as usize);
        for v in 0..h {
            for u in 0..w {
                let x = (f64::from(u) - intrinsics.cx) / intrinsics.fx;
                let y = (f64::from(v) - intrinsics.cy) / intrinsics.fy;
                let (xd, yd) = distort(&k, x, y);
                map.push([
                    (intrinsics.fx * xd + intrinsics.cx) as f32,
                    (intrinsics.fy * yd + intrinsics.cy) as f32,
                ]);
            }
        }
        let (wf, hf) = ((w - 1) as f32, (h - 1) as f32);
        let observed = map
            .iter()
            .map(|&[sx, sy]| sx >= 0.0 && sy >= 0.0 && sx <= wf && sy <= hf)
            .collect();
        Ok(Undistorter {
            intrinsics: *intrinsics,
            map,
            observed,
        })
    }

    /// Which output pixels an undistorted image observes (row-major): the rest map outside
    /// the sensor, are black in [`Undistorter::undistort_rgb`] and must not be fitted or scored.
    pub fn observed(&self) -> Arc<[bool]> {
        self.observed.clone()
    }

    /// The (distorted) camera this table was built for.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    fn check_size(&self, w: u32, h: u32, path: &Path) -> Result<()> {
        if (w, h) == (self.intrinsics.width, self.intrinsics.height) {
            Ok(())
        } else {
            Err(Error::mismatch(
                path,
                format!(
                    "image is {w}×{h}, camera is {}×{}",
                    self.intrinsics.width, self.intrinsics.height
                ),
            ))
        }
    }

    /// Undistorts an RGB image with bilinear sampling; pixels that map outside the source are
    /// black. `path` names the image in a size error.
    pub fn undistort_rgb(&self, img: &image::RgbImage, path: &Path) -> Result<image::RgbImage> {
        self.check_size(img.width(), img.height(), path)?;
        let (w, h) = (img.width(), img.height());
        let src = img.as_raw();
        let mut out = vec![0u8; src.len()];
        for ((o, &[sx, sy]), _) in out
            .chunks_exact_mut(3)
            .zip(&self.map)
            .zip(self.observed.iter())
            .filter(|(_, seen)| **seen)
        {
            let (x0, y0) = (sx.floor() as usize, sy.floor() as usize);
            let (x1, y1) = ((x0 + 1).min(w as usize - 1), (y0 + 1).min(h as usize - 1));
            let (ax, ay) = (sx - x0 as f32, sy - y0 as f32);
            let at = |x: usize, y: usize, c: usize| f32::from(src[(y * w as usize + x) * 3 + c]);
            for (c, oc) in o.iter_mut().enumerate() {
                let top = at(x0, y0, c) * (1.0 - ax) + at(x1, y0, c) * ax;
                let bot = at(x0, y1, c) * (1.0 - ax) + at(x1, y1, c) * ax;
                *oc = (top * (1.0 - ay) + bot * ay).round().clamp(0.0, 255.0) as u8;
            }
        }
        image::RgbImage::from_raw(w, h, out)
            .ok_or_else(|| Error::corrupt(path, "undistorted buffer size"))
    }

    /// Nearest-neighbour remap of any per-pixel table; `fill` where the source has no pixel.
    /// Nearest, never blended: depths or labels across an edge must not be averaged.
    pub fn remap_nearest<T: Copy>(&self, src: &[T], fill: T, path: &Path) -> Result<Vec<T>> {
        let (w, h) = (
            self.intrinsics.width as usize,
            self.intrinsics.height as usize,
        );
        if src.len() != w * h {
            return Err(Error::mismatch(
                path,
                format!("{} values, camera is {w}×{h}", src.len()),
            ));
        }
        Ok(self
            .map
            .iter()
            .map(|&[sx, sy]| {
                let (x, y) = (sx.round(), sy.round());
                if x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h {
                    src.get(y as usize * w + x as usize)
                        .copied()
                        .unwrap_or(fill)
                } else {
                    fill
                }
            })
            .collect())
    }

    /// Undistorts a depth map with nearest sampling (0 = invalid where the source has none).
    pub fn undistort_depth(&self, depth: &DepthImage, path: &Path) -> Result<DepthImage> {
        self.check_size(depth.width, depth.height, path)?;
        Ok(DepthImage {
            width: depth.width,
            height: depth.height,
            data: self.remap_nearest(&depth.data, 0.0, path)?,
        })
    }
}

#[cfg(test)]
#[path = "camera_tests.rs"]
mod tests;
