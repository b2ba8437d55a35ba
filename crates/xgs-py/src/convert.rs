//! Python values the Perceiver takes: configurations (None, a dict, a TOML path), intrinsics,
//! poses (4×4), images (NumPy), semantic inputs; and results going back (poses, metrics).

use std::path::PathBuf;

use nalgebra::{Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion};
use numpy::{PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use xgs_core::io::{RgbData, SemanticInput};
use xgs_core::{Intrinsics, Pose, SlamConfig};

use crate::errors::{self, value};

/// `None` → the defaults; a dict → the keys of `xgs config` (unknown keys and bad values are
/// `ValueError`s); a `str` or path → a TOML file.
pub fn config(py: Python<'_>, c: Option<&Bound<'_, PyAny>>) -> PyResult<SlamConfig> {
    let cfg = match c {
        None => SlamConfig::default(),
        Some(c) if c.is_none() => SlamConfig::default(),
        Some(c) if c.is_instance_of::<PyDict>() => {
            let text: String = py
                .import("json")?
                .call_method1("dumps", (c,))
                .map_err(|e| value(format!("config: not JSON-like ({e})")))?
                .extract()?;
            serde_json::from_str::<SlamConfig>(&text).map_err(|e| value(format!("config: {e}")))?
        }
        Some(c) => {
            let path: PathBuf = c.extract().map_err(|_| {
                PyTypeError::new_err("config: expected None, a dict or a path to a TOML file")
            })?;
            SlamConfig::read(&path).map_err(errors::core)?
        }
    };
    cfg.validate().map_err(errors::core)?;
    Ok(cfg)
}

/// `"rgbd"`, `"rgb_prior"` or `"rgb"`.
pub fn mode(s: &str) -> PyResult<xgs_core::Mode> {
    match s {
        "rgbd" => Ok(xgs_core::Mode::Rgbd),
        "rgb_prior" | "rgb-prior" => Ok(xgs_core::Mode::RgbPrior),
        "rgb" => Ok(xgs_core::Mode::Rgb),
        _ => Err(value(format!(
            "mode {s:?}: expected one of \"rgbd\", \"rgb_prior\", \"rgb\""
        ))),
    }
}

/// A dict of `fx, fy, cx, cy, width, height` (OpenCV: integer pixel centres), checked.
pub fn intrinsics(d: &Bound<'_, PyDict>) -> PyResult<Intrinsics> {
    let get = |k: &str| -> PyResult<Bound<'_, PyAny>> {
        d.get_item(k)?
            .ok_or_else(|| value(format!("intrinsics: missing {k:?}")))
    };
    let k = Intrinsics {
        fx: get("fx")?.extract()?,
        fy: get("fy")?.extract()?,
        cx: get("cx")?.extract()?,
        cy: get("cy")?.extract()?,
        width: get("width")?.extract()?,
        height: get("height")?.extract()?,
        distortion: None,
    };
    k.validate(PathBuf::from("intrinsics"))
        .map_err(errors::input)?;
    Ok(k)
}

pub fn intrinsics_dict<'py>(py: Python<'py>, k: &Intrinsics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("fx", k.fx)?;
    d.set_item("fy", k.fy)?;
    d.set_item("cx", k.cx)?;
    d.set_item("cy", k.cy)?;
    d.set_item("width", k.width)?;
    d.set_item("height", k.height)?;
    Ok(d)
}

/// A 4×4 camera-to-world matrix (float64 or float32): last row `0 0 0 1`, a rotation block.
pub fn pose(name: &str, a: &Bound<'_, PyAny>) -> PyResult<Pose> {
    let m: [[f64; 4]; 4] = a
        .extract()
        .map_err(|_| PyTypeError::new_err(format!("{name}: expected a 4×4 matrix")))?;
    let m = Matrix4::from_fn(|r, c| m[r][c]);
    if m.iter().any(|v| !v.is_finite()) {
        return Err(value(format!("{name}: non-finite value")));
    }
    if (m.row(3) - nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0))
        .abs()
        .max()
        > 1e-9
    {
        return Err(value(format!("{name}: last row must be [0, 0, 0, 1]")));
    }
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    if (r.transpose() * r - Matrix3::identity()).abs().max() > 1e-4 || r.determinant() < 0.0 {
        return Err(value(format!("{name}: the 3×3 block is not a rotation")));
    }
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Pose::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        q,
    ))
}

pub fn pose_matrix(p: &Pose) -> [[f64; 4]; 4] {
    let m = p.to_homogeneous();
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

/// An H×W×3 image: uint8, or float32 in [0, 1]. Returns (width, height, data).
pub fn rgb(a: &Bound<'_, PyAny>) -> PyResult<(u32, u32, RgbData)> {
    let shape = |dims: &[usize]| -> PyResult<(u32, u32)> {
        match dims {
            [h, w, 3] => Ok((*w as u32, *h as u32)),
            _ => Err(value(format!(
                "rgb: shape {dims:?}, expected (height, width, 3)"
            ))),
        }
    };
    if let Ok(a) = a.extract::<PyReadonlyArray3<'_, u8>>() {
        let (w, h) = shape(a.shape())?;
        return Ok((w, h, RgbData::U8(a.as_array().iter().copied().collect())));
    }
    if let Ok(a) = a.extract::<PyReadonlyArray3<'_, f32>>() {
        let (w, h) = shape(a.shape())?;
        return Ok((w, h, RgbData::F32(a.as_array().iter().copied().collect())));
    }
    Err(type_error(
        "rgb",
        a,
        "a uint8 or float32 array of shape (H, W, 3)",
    ))
}

fn type_error(name: &str, a: &Bound<'_, PyAny>, want: &str) -> PyErr {
    let got = match a.getattr("dtype") {
        Ok(d) => format!(
            "an array of dtype {} and {} dimensions",
            d.str().map(|s| s.to_string()).unwrap_or_default(),
            a.getattr("ndim")
                .and_then(|n| n.extract::<usize>())
                .unwrap_or_default()
        ),
        Err(_) => a
            .get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_default(),
    };
    PyTypeError::new_err(format!("{name}: expected {want}, got {got}"))
}

/// An H×W float32 depth image in metres, which must match the colour image's (width, height).
pub fn depth(name: &str, a: &Bound<'_, PyAny>, (w, h): (u32, u32)) -> PyResult<Vec<f32>> {
    let a: PyReadonlyArray2<'_, f32> = a
        .extract()
        .map_err(|_| type_error(name, a, "a float32 array of shape (H, W) in metres"))?;
    let s = a.shape();
    if s != [h as usize, w as usize] {
        return Err(value(format!(
            "{name}: shape ({}, {}), the colour image is ({h}, {w})",
            s[0], s[1]
        )));
    }
    Ok(a.as_array().iter().copied().collect())
}

/// Semantic features: a float32 `D×h×w` array (a dense map), or a region table: a tuple of
/// region ids (H×W, an integer array, 65535 = background) and their features (R×D float32).
pub fn semantic(a: &Bound<'_, PyAny>) -> PyResult<SemanticInput> {
    if let Ok(t) = a.cast::<PyTuple>() {
        if t.len() != 2 {
            return Err(value(
                "features: a region table is a tuple (region_ids (H, W), features (R, D))",
            ));
        }
        let ids_obj = t.get_item(0)?;
        let np = a.py().import("numpy")?;
        // Any integer dtype: checked and converted by NumPy, out-of-range ids refused here.
        let is_int: bool = np
            .call_method1(
                "issubdtype",
                (ids_obj.getattr("dtype")?, np.getattr("integer")?),
            )
            .and_then(|b| b.extract())
            .unwrap_or(false);
        if !is_int {
            return Err(type_error(
                "features: region ids",
                &ids_obj,
                "an integer array of shape (H, W)",
            ));
        }
        let ids64: PyReadonlyArray2<'_, i64> = ids_obj
            .call_method1("astype", ("int64",))?
            .extract()
            .map_err(|_| {
                type_error("features: region ids", &ids_obj, "an array of shape (H, W)")
            })?;
        let (h, w) = (ids64.shape()[0], ids64.shape()[1]);
        let mut region_ids = Vec::with_capacity(w * h);
        for &v in ids64.as_array().iter() {
            if !(0..=u16::MAX as i64).contains(&v) {
                return Err(value(format!(
                    "features: region id {v} outside 0..=65535 (65535 = background)"
                )));
            }
            region_ids.push(v as u16);
        }
        let table_obj = t.get_item(1)?;
        let table: PyReadonlyArray2<'_, f32> = table_obj.extract().map_err(|_| {
            type_error(
                "features: region features",
                &table_obj,
                "a float32 array of shape (R, D)",
            )
        })?;
        let dim = table.shape()[1];
        return Ok(SemanticInput::Regions {
            width: w as u32,
            height: h as u32,
            region_ids,
            dim,
            features: table.as_array().iter().copied().collect(),
        });
    }
    let d: PyReadonlyArray3<'_, f32> = a.extract().map_err(|_| {
        type_error(
            "features",
            a,
            "a float32 array (D, h, w) or a tuple (region_ids (H, W), features (R, D))",
        )
    })?;
    let s = d.shape();
    Ok(SemanticInput::Dense {
        width: s[2] as u32,
        height: s[1] as u32,
        dim: s[0],
        features: d.as_array().iter().copied().collect(),
    })
}

/// A JSON-encodable value as the Python object `json.loads` makes of it.
pub fn json_to_py<'py>(py: Python<'py>, v: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(|e| value(format!("internal: {e}")))?;
    py.import("json")?.call_method1("loads", (text,))
}
