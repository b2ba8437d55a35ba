//! NumPy ⇄ Rust: shape and finiteness checks on the way in, owned arrays on the way out.

use numpy::ndarray::{Array, Dimension, IxDyn};
use numpy::{IntoPyArray, PyArrayDyn, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::errors::value;

/// A `rows × cols` float32 array as a row-major Vec, checked: `cols` fixed when given, every
/// value finite.
pub fn matrix(
    name: &str,
    a: &PyReadonlyArray2<'_, f32>,
    rows: Option<usize>,
    cols: Option<usize>,
) -> PyResult<(usize, usize, Vec<f32>)> {
    let v = a.as_array();
    let (r, c) = v.dim();
    if rows.is_some_and(|n| n != r) || cols.is_some_and(|n| n != c) {
        let want = |o: Option<usize>| o.map(|n| n.to_string()).unwrap_or_else(|| "any".into());
        return Err(value(format!(
            "{name}: shape ({r}, {c}), expected ({}, {})",
            want(rows),
            want(cols)
        )));
    }
    let data: Vec<f32> = v.iter().copied().collect();
    finite(name, &data, c.max(1))?;
    Ok((r, c, data))
}

pub fn vector(name: &str, a: &PyReadonlyArray1<'_, f32>, len: Option<usize>) -> PyResult<Vec<f32>> {
    let v = a.as_array();
    if len.is_some_and(|n| n != v.len()) {
        return Err(value(format!(
            "{name}: length {}, expected {}",
            v.len(),
            len.unwrap_or_default()
        )));
    }
    let data: Vec<f32> = v.iter().copied().collect();
    finite(name, &data, 1)?;
    Ok(data)
}

pub fn finite(name: &str, data: &[f32], cols: usize) -> PyResult<()> {
    match data.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(value(format!(
            "{name}: non-finite value {} at row {}",
            data[i],
            i / cols
        ))),
        None => Ok(()),
    }
}

/// An owned float32 array of `shape` (the product must be `data.len()`).
pub fn out<'py>(
    py: Python<'py>,
    data: Vec<f32>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
    let a = Array::from_shape_vec(IxDyn(shape), data)
        .map_err(|e| value(format!("internal shape error: {e}")))?;
    debug_assert_eq!(a.raw_dim().ndim(), shape.len());
    Ok(a.into_pyarray(py))
}

pub fn out_u32<'py>(py: Python<'py>, data: Vec<u32>) -> Bound<'py, numpy::PyArray1<u32>> {
    data.into_pyarray(py)
}

pub fn flat<const N: usize>(v: &[[f32; N]]) -> Vec<f32> {
    v.iter().flatten().copied().collect()
}
