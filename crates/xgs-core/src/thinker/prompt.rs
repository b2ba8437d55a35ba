//! A text prompt as the contrastive relevance uses it: the positive embedding and the negative
//! phrases' embeddings, each L2-normalised, all of the map's dimension D.

use crate::{Error, Result};

/// A text prompt as embeddings: the positive phrase and the negatives of the contrastive relevance.
#[derive(Clone, Debug, PartialEq)]
pub struct Prompt {
    /// Embedding dimension D.
    pub dim: usize,
    /// `t⁺`, normalised.
    pub positive: Vec<f32>,
    /// `t⁻ₙ`, each normalised, `negatives.len() / dim` of them (at least one).
    pub negatives: Vec<f32>,
}

fn normalised(what: &str, v: &[f32]) -> Result<Vec<f32>> {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(Error::Config(format!("{what}: value {i} is not finite")));
    }
    let n = v.iter().map(|&x| f64::from(x).powi(2)).sum::<f64>().sqrt();
    if n < 1e-12 {
        return Err(Error::Config(format!("{what}: the embedding is zero")));
    }
    Ok(v.iter().map(|&x| (f64::from(x) / n) as f32).collect())
}

impl Prompt {
    /// `positive` is one D-vector; `negatives` is `K×D` row-major, `K ≥ 1`.
    pub fn new(positive: &[f32], negatives: &[f32]) -> Result<Prompt> {
        let dim = positive.len();
        if dim == 0 {
            return Err(Error::Config("prompt embedding is empty".into()));
        }
        if negatives.is_empty() || !negatives.len().is_multiple_of(dim) {
            return Err(Error::Config(format!(
                "negatives: {} values is not a whole number (≥ 1) of {dim}-dimensional embeddings",
                negatives.len()
            )));
        }
        let positive = normalised("prompt embedding", positive)?;
        let mut neg = Vec::with_capacity(negatives.len());
        for (k, n) in negatives.chunks_exact(dim).enumerate() {
            neg.extend(normalised(&format!("negative {k}"), n)?);
        }
        Ok(Prompt {
            dim,
            positive,
            negatives: neg,
        })
    }

    /// Number of negative phrases.
    pub fn num_negatives(&self) -> usize {
        self.negatives.len() / self.dim
    }

    /// Checks the prompt against a map's embedding dimension.
    pub fn check_dim(&self, dim: usize) -> Result<()> {
        if self.dim != dim {
            return Err(Error::Config(format!(
                "prompt embeddings are {}-dimensional, the map's codebook is {dim}-dimensional",
                self.dim
            )));
        }
        Ok(())
    }
}

/// Reads embeddings from a `.npy` file: a 1-D array (one embedding) or a 2-D `K×D` array, of
/// float32 or float64, C order. Returns `(K, D, values)`.
pub fn read_embeddings(path: &std::path::Path) -> Result<(usize, usize, Vec<f32>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(|e| Error::corrupt(path, e.to_string()))?;
    let shape = npy.shape().to_vec();
    let (rows, cols) = match shape[..] {
        [d] => (1, d),
        [k, d] => (k, d),
        _ => {
            return Err(Error::mismatch(
                path,
                format!("expected a 1-D or 2-D array, shape is {shape:?}"),
            ));
        }
    };
    if npy.order() != npyz::Order::C {
        return Err(Error::invalid(
            path,
            "Fortran-order arrays are not supported",
        ));
    }
    if rows == 0 || cols == 0 || rows.saturating_mul(cols).saturating_mul(4) > bytes.len() as u64 {
        return Err(Error::mismatch(
            path,
            format!("shape {shape:?} is empty or larger than the file"),
        ));
    }
    let descr = npy.header().dtype().descr();
    let data: Vec<f32> = if descr.ends_with("f8") {
        npy.into_vec::<f64>()
            .map_err(|e| Error::corrupt(path, e.to_string()))?
            .into_iter()
            .map(|v| v as f32)
            .collect()
    } else {
        npy.into_vec::<f32>()
            .map_err(|e| Error::corrupt(path, format!("{e} (need float32 or float64)")))?
    };
    if data.len() as u64 != rows * cols {
        return Err(Error::mismatch(
            path,
            format!("{} values for shape {shape:?}", data.len()),
        ));
    }
    if data.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(path, "non-finite value"));
    }
    Ok((rows as usize, cols as usize, data))
}
