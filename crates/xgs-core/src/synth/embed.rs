//! Per-class feature vectors for synthetic scenes: seeded random unit vectors, or a user table
//! read from JSON (`{"class": [floats], …}`), validated before any scene file is written.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

use crate::{Error, Result};

/// A class → embedding table with one dimension for all classes.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassEmbeddings {
    /// Embedding dimension, the same for every class.
    pub dim: usize,
    /// Class name → embedding.
    pub table: BTreeMap<String, Vec<f32>>,
    /// The file it came from (for messages); empty for generated tables.
    pub source: PathBuf,
}

impl ClassEmbeddings {
    /// Reads and validates a JSON table: non-empty, equal dimensions ≥ 1, finite values.
    pub fn read(path: &Path) -> Result<ClassEmbeddings> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let table: BTreeMap<String, Vec<f32>> = serde_json::from_str(&text).map_err(|e| {
            Error::corrupt(path, format!("expected {{\"class\": [numbers], …}}: {e}"))
        })?;
        Self::from_table(table, path)
    }

    /// Validates an in-memory table; `source` names it in errors.
    pub fn from_table(table: BTreeMap<String, Vec<f32>>, source: &Path) -> Result<ClassEmbeddings> {
        let Some(dim) = table.values().next().map(Vec::len) else {
            return Err(Error::invalid(source, "no classes"));
        };
        if dim == 0 {
            return Err(Error::invalid(source, "embeddings have dimension 0"));
        }
        for (class, v) in &table {
            if v.len() != dim {
                return Err(Error::mismatch(
                    source,
                    format!(
                        "class '{class}' has {} values, the first class has {dim}",
                        v.len()
                    ),
                ));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(Error::invalid(
                    source,
                    format!("class '{class}' has a non-finite value"),
                ));
            }
        }
        Ok(ClassEmbeddings {
            dim,
            table,
            source: source.to_path_buf(),
        })
    }

    /// Seeded random unit vectors of dimension `dim`, one per class; the same class and seed
    /// give the same vector whatever the other classes are.
    pub fn random(classes: &[String], dim: usize, seed: u64) -> ClassEmbeddings {
        let mut table = BTreeMap::new();
        for class in classes {
            let h = class.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
                (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
            });
            let mut rng = StdRng::seed_from_u64(seed ^ h);
            let v: Vec<f64> = (0..dim.max(1))
                .map(|_| StandardNormal.sample(&mut rng))
                .collect();
            let n = v.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
            table.insert(class.clone(), v.iter().map(|x| (x / n) as f32).collect());
        }
        ClassEmbeddings {
            dim: dim.max(1),
            table,
            source: PathBuf::new(),
        }
    }

    /// Errors, naming the file, unless every class in `classes` has an embedding.
    pub fn check_covers(&self, classes: &[String]) -> Result<()> {
        let missing: Vec<&str> = classes
            .iter()
            .filter(|c| !self.table.contains_key(*c))
            .map(String::as_str)
            .collect();
        if missing.is_empty() {
            Ok(())
        } else {
            Err(Error::invalid(
                &self.source,
                format!("no embedding for scene class(es) {}", missing.join(", ")),
            ))
        }
    }

    /// The embedding of `class`, if the table has it.
    pub fn get(&self, class: &str) -> Option<&[f32]> {
        self.table.get(class).map(Vec::as_slice)
    }
}
