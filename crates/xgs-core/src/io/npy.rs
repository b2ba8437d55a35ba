//! 2-D float32 `.npy` tables (C order): the codebook and semantic tables of a map folder,
//! relevance scores, prompt and negative embeddings. Here, below the map and the semantic
//! readers, because both read and write them.

use std::path::Path;

use crate::io::write_atomic;
use crate::{Error, Result};

fn npy_bytes(data: &[f32], rows: usize, cols: usize) -> std::io::Result<Vec<u8>> {
    use npyz::WriterBuilder;
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut w = npyz::WriteOptions::<f32>::new()
            .default_dtype()
            .shape(&[rows as u64, cols as u64])
            .writer(&mut buf)
            .begin_nd()?;
        w.extend(data.iter().copied())?;
        w.finish()?;
    }
    Ok(buf.into_inner())
}

/// Writes `<name>.npy` (float32, row-major) atomically.
pub fn write_npy_f32(path: &Path, data: &[f32], rows: usize, cols: usize) -> Result<()> {
    if data.len() != rows * cols {
        return Err(Error::mismatch(
            path,
            format!("{} values for a {rows}×{cols} table", data.len()),
        ));
    }
    let bytes = npy_bytes(data, rows, cols).map_err(|e| Error::io(path, e))?;
    write_atomic(path, &bytes)
}

/// Reads a 2-D float32 `.npy`, returning `(rows, cols, data)`.
pub fn read_npy_f32(path: &Path) -> Result<(usize, usize, Vec<f32>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(|e| Error::corrupt(path, e.to_string()))?;
    let shape = npy.shape().to_vec();
    let [rows, cols] = shape[..] else {
        return Err(Error::mismatch(
            path,
            format!("expected a 2-D array, shape is {shape:?}"),
        ));
    };
    if npy.order() != npyz::Order::C {
        return Err(Error::invalid(
            path,
            "Fortran-order arrays are not supported",
        ));
    }
    let expected = rows
        .checked_mul(cols)
        .filter(|&n| n.saturating_mul(4) <= bytes.len() as u64);
    if expected.is_none() {
        return Err(Error::mismatch(
            path,
            format!("shape {shape:?} is larger than the file"),
        ));
    }
    let data: Vec<f32> = npy
        .into_vec()
        .map_err(|e| Error::corrupt(path, e.to_string()))?;
    if data.len() as u64 != rows * cols {
        return Err(Error::mismatch(
            path,
            format!("{} values for shape {shape:?}", data.len()),
        ));
    }
    Ok((rows as usize, cols as usize, data))
}
