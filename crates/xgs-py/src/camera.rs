//! `xgs.Camera`: a pinhole camera with its world-to-camera pose (OpenCV axes: x right,
//! y down, z forward).

use nalgebra::{Matrix4, Point3};
use pyo3::prelude::*;

use crate::errors::value;

/// A pinhole camera: intrinsics in pixels, image size, and the world-to-camera pose as a 4×4
/// matrix (OpenCV axes: x right, y down, z forward).
#[pyclass(module = "xgs", frozen)]
#[derive(Clone)]
pub struct Camera {
    pub inner: xgs_raster::Camera,
}

fn check(c: &xgs_raster::Camera) -> PyResult<()> {
    let ok = [c.fx, c.fy, c.cx, c.cy, c.near, c.far]
        .iter()
        .chain(c.rotation.iter().flatten())
        .chain(&c.translation)
        .all(|v| v.is_finite());
    if !ok {
        return Err(value("camera: non-finite value"));
    }
    if c.width == 0 || c.height == 0 || c.width > 16384 || c.height > 16384 {
        return Err(value(format!(
            "camera: size {}×{} out of 1..=16384",
            c.width, c.height
        )));
    }
    if c.fx <= 0.0 || c.fy <= 0.0 {
        return Err(value("camera: fx and fy must be > 0"));
    }
    if !(c.near > 0.0 && c.far > c.near) {
        return Err(value("camera: need 0 < near < far"));
    }
    Ok(())
}

#[pymethods]
impl Camera {
    /// `Camera(width, height, fx, fy, cx, cy, world_to_camera=identity, near=0.01, far=1000)`.
    #[new]
    #[pyo3(signature = (width, height, fx, fy, cx, cy, world_to_camera=None, near=0.01, far=1000.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        width: u32,
        height: u32,
        fx: f32,
        fy: f32,
        cx: f32,
        cy: f32,
        world_to_camera: Option<[[f64; 4]; 4]>,
        near: f32,
        far: f32,
    ) -> PyResult<Camera> {
        let mut inner = xgs_raster::Camera::identity(width, height, fx, fy, cx, cy);
        inner.near = near;
        inner.far = far;
        if let Some(m) = world_to_camera {
            if m[3] != [0.0, 0.0, 0.0, 1.0] {
                return Err(value("world_to_camera: last row must be [0, 0, 0, 1]"));
            }
            inner.rotation = std::array::from_fn(|r| std::array::from_fn(|c| m[r][c] as f32));
            inner.translation = std::array::from_fn(|r| m[r][3] as f32);
            let rot = nalgebra::Matrix3::from_fn(|r, c| m[r][c]);
            if ((rot.transpose() * rot) - nalgebra::Matrix3::identity())
                .abs()
                .max()
                > 1e-4
            {
                return Err(value("world_to_camera: the 3×3 block is not a rotation"));
            }
        }
        check(&inner)?;
        Ok(Camera { inner })
    }

    /// A camera at `eye` looking at `target` (world z up), principal point at the centre.
    #[staticmethod]
    #[pyo3(signature = (eye, target, width, height, fx, fy=None))]
    fn look_at(
        eye: [f64; 3],
        target: [f64; 3],
        width: u32,
        height: u32,
        fx: f32,
        fy: Option<f32>,
    ) -> PyResult<Camera> {
        let (e, t) = (Point3::from(eye), Point3::from(target));
        if (t - e).norm() < 1e-9 || (t - e).normalize().z.abs() > 0.999_999 {
            return Err(value(
                "look_at: target must differ from eye and not be straight above or below it",
            ));
        }
        let pose = xgs_core::camera::look_at(e, t);
        let m: Matrix4<f64> = pose.inverse().to_homogeneous();
        let w2c: [[f64; 4]; 4] = std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]));
        Camera::new(
            width,
            height,
            fx,
            fy.unwrap_or(fx),
            width as f32 / 2.0,
            height as f32 / 2.0,
            Some(w2c),
            0.01,
            1000.0,
        )
    }

    #[getter]
    fn width(&self) -> u32 {
        self.inner.width
    }
    #[getter]
    fn height(&self) -> u32 {
        self.inner.height
    }
    /// `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`.
    #[getter]
    fn intrinsics(&self) -> [[f32; 3]; 3] {
        let c = &self.inner;
        [[c.fx, 0.0, c.cx], [0.0, c.fy, c.cy], [0.0, 0.0, 1.0]]
    }
    /// The 4×4 world-to-camera matrix.
    #[getter]
    fn world_to_camera(&self) -> [[f32; 4]; 4] {
        let (r, t) = (&self.inner.rotation, &self.inner.translation);
        [
            [r[0][0], r[0][1], r[0][2], t[0]],
            [r[1][0], r[1][1], r[1][2], t[1]],
            [r[2][0], r[2][1], r[2][2], t[2]],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }
    fn __repr__(&self) -> String {
        let c = &self.inner;
        format!(
            "Camera({}×{}, fx={}, fy={}, cx={}, cy={}, centre={:?})",
            c.width,
            c.height,
            c.fx,
            c.fy,
            c.cx,
            c.cy,
            c.center()
        )
    }
}
