//! Map files: the standard 3DGS PLY, its semantic extension and the `map.json` manifest.
//!
//! A map folder holds `map.ply` (3DGS PLY, semantic codebook logits as `sem_*` properties),
//! `codebook.npy` (L×D float32, only with semantics), optionally `supervision.npy` (N×1: how
//! often each Gaussian's logits were supervised) and `negatives.npy` (K×D: the negative
//! phrases' embeddings of the map's encoder), and `map.json`, which says what the others are.
//! The manifest is written last, so a folder with a manifest is complete.

mod data;
pub mod ply;

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::io::npy::{read_npy_f32, write_npy_f32};
use crate::io::write_atomic;
use crate::{Error, Result};

pub use data::{MapData, Semantic};
pub use ply::{PlyOptions, read_ply, read_ply_from_bytes, write_ply, write_ply_with};

/// The manifest version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;
/// The canonical negative phrases of the Thinker's contrastive relevance (LangSplat's set);
/// `negatives.npy` holds their embeddings in this order.
pub const CANONICAL_NEGATIVES: [&str; 4] = ["object", "things", "stuff", "texture"];
/// Default number of semantic codewords (the paper's L).
pub const DEFAULT_CODEWORDS: usize = 64;

/// The map's Gaussians in a map folder.
pub const PLY_NAME: &str = "map.ply";
/// The manifest in a map folder.
pub const MANIFEST_NAME: &str = "map.json";
/// The semantic codebook in a map folder (only with semantics).
pub const CODEBOOK_NAME: &str = "codebook.npy";
/// Per-Gaussian supervision counts in a map folder (optional, with semantics).
pub const SUPERVISION_NAME: &str = "supervision.npy";
/// The negative phrases' embeddings in a map folder (optional, with semantics; `xgs query`
/// reads them by default).
pub const NEGATIVES_NAME: &str = "negatives.npy";
/// The convention `map.json` states for the map and the run's trajectories.
pub const COORDINATES: &str = "world frame of the run's first camera pose (the ground truth's when the sequence has it); poses camera-to-world; camera axes OpenCV (x right, y down, z forward); metres";

/// `map.json`'s `semantic` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SemanticManifest {
    /// Codewords L (`sem_*` properties per Gaussian).
    pub codewords: usize,
    /// Embedding dimension D.
    pub dim: usize,
    /// The encoder the embeddings come from.
    pub encoder: String,
    /// The codebook's file name, relative to the map folder.
    pub codebook: String,
    /// The supervision counts' file name (N×1 float32), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supervision: Option<String>,
    /// The negative phrases' embeddings (K×D float32), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub negatives: Option<String>,
}

/// `map.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`FORMAT_VERSION`] of the writer.
    pub format_version: u32,
    /// How to read positions and poses: [`COORDINATES`].
    #[serde(default)]
    pub coordinates: String,
    /// Gaussians in the PLY.
    pub num_gaussians: usize,
    /// Spherical-harmonics degree of the PLY.
    pub sh_degree: u32,
    /// The PLY's file name, relative to the map folder.
    pub ply: String,
    /// The semantic side, `None` for a colour-only map.
    pub semantic: Option<SemanticManifest>,
    /// `xgs <version>`.
    pub created_by: String,
}

/// Writes `map.ply`, `codebook.npy` (with semantics) and `map.json` into `dir` (created if
/// needed), each atomically, the manifest last.
pub fn write_map(dir: &Path, map: &MapData) -> Result<()> {
    write_map_with(dir, map, &PlyOptions::default())
}

/// [`write_map`] with PLY options.
pub fn write_map_with(dir: &Path, map: &MapData, ply: &PlyOptions) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let g = &map.gaussians;
    let semantic = match &map.semantic {
        None => None,
        Some(s) => {
            let l = g.channels as usize;
            let path = dir.join(CODEBOOK_NAME);
            if l == 0 || s.dim == 0 || s.codebook.len() != l * s.dim {
                return Err(Error::mismatch(
                    &path,
                    format!(
                        "codebook has {} values; need L·D = {l}·{}",
                        s.codebook.len(),
                        s.dim
                    ),
                ));
            }
            write_npy_f32(&path, &s.codebook, l, s.dim)?;
            let supervision = match &s.supervision {
                Some(v) => {
                    let p = dir.join(SUPERVISION_NAME);
                    if v.len() != g.len() {
                        return Err(Error::mismatch(
                            &p,
                            format!("{} supervision counts for {} Gaussians", v.len(), g.len()),
                        ));
                    }
                    write_npy_f32(&p, v, v.len(), 1)?;
                    Some(SUPERVISION_NAME.to_string())
                }
                None => None,
            };
            let negatives = match &s.negatives {
                Some(v) => {
                    let p = dir.join(NEGATIVES_NAME);
                    if v.is_empty() || !v.len().is_multiple_of(s.dim) {
                        return Err(Error::mismatch(
                            &p,
                            format!("{} values is not K×{} negatives", v.len(), s.dim),
                        ));
                    }
                    write_npy_f32(&p, v, v.len() / s.dim, s.dim)?;
                    Some(NEGATIVES_NAME.to_string())
                }
                None => None,
            };
            Some(SemanticManifest {
                codewords: l,
                dim: s.dim,
                encoder: s.encoder.clone(),
                codebook: CODEBOOK_NAME.into(),
                supervision,
                negatives,
            })
        }
    };
    write_ply_with(&dir.join(PLY_NAME), map, ply)?;
    let manifest = Manifest {
        format_version: FORMAT_VERSION,
        coordinates: COORDINATES.into(),
        num_gaussians: g.len(),
        sh_degree: g.sh_degree,
        ply: PLY_NAME.into(),
        semantic,
        created_by: format!("xgs {}", env!("CARGO_PKG_VERSION")),
    };
    let manifest_path = dir.join(MANIFEST_NAME);
    let json =
        serde_json::to_string_pretty(&manifest).map_err(|e| Error::serde(&manifest_path, e))?;
    write_atomic(&manifest_path, json.as_bytes())
}

/// A file named by the manifest, kept inside the map folder.
fn member(dir: &Path, manifest: &Path, name: &str) -> Result<std::path::PathBuf> {
    let p = Path::new(name);
    if name.is_empty()
        || p.is_absolute()
        || p.components()
            .any(|c| matches!(c, std::path::Component::ParentDir))
    {
        return Err(Error::invalid(
            manifest,
            format!("file name '{name}' must be relative, inside the map folder"),
        ));
    }
    Ok(dir.join(p))
}

/// Reads a map folder written by [`write_map`], checking the manifest against the files.
pub fn read_map(dir: &Path) -> Result<MapData> {
    let mpath = dir.join(MANIFEST_NAME);
    let text = std::fs::read_to_string(&mpath).map_err(|e| Error::io(&mpath, e))?;
    let version: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| Error::corrupt(&mpath, e.to_string()))?;
    match version.get("format_version").and_then(|v| v.as_u64()) {
        Some(v) if v == FORMAT_VERSION as u64 => {}
        Some(v) => {
            return Err(Error::invalid(
                &mpath,
                format!("format_version {v}; this xgs reads {FORMAT_VERSION}"),
            ));
        }
        None => return Err(Error::invalid(&mpath, "no format_version")),
    }
    let manifest: Manifest =
        serde_json::from_value(version).map_err(|e| Error::corrupt(&mpath, e.to_string()))?;
    let ply_path = member(dir, &mpath, &manifest.ply)?;
    let mut map = read_ply(&ply_path)?;
    let g = &map.gaussians;
    if g.len() != manifest.num_gaussians || g.sh_degree != manifest.sh_degree {
        return Err(Error::mismatch(
            &ply_path,
            format!(
                "{} Gaussians of SH degree {}, manifest says {} of degree {}",
                g.len(),
                g.sh_degree,
                manifest.num_gaussians,
                manifest.sh_degree
            ),
        ));
    }
    if let Some(s) = &manifest.semantic {
        let cpath = member(dir, &mpath, &s.codebook)?;
        let (rows, cols, codebook) = read_npy_f32(&cpath)?;
        if rows != s.codewords || cols != s.dim {
            return Err(Error::mismatch(
                &cpath,
                format!(
                    "codebook is {rows}×{cols}, manifest says {}×{}",
                    s.codewords, s.dim
                ),
            ));
        }
        if g.channels as usize != s.codewords {
            return Err(Error::mismatch(
                &ply_path,
                format!(
                    "{} sem_* properties, manifest says {} codewords",
                    g.channels, s.codewords
                ),
            ));
        }
        if codebook.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(&cpath, "non-finite codebook value"));
        }
        let supervision = match &s.supervision {
            Some(name) => {
                let p = member(dir, &mpath, name)?;
                let (rows, cols, v) = read_npy_f32(&p)?;
                if rows != g.len() || cols != 1 || v.iter().any(|x| !x.is_finite()) {
                    return Err(Error::mismatch(
                        &p,
                        format!("{rows}×{cols}, need {}×1 finite counts", g.len()),
                    ));
                }
                Some(v)
            }
            None => None,
        };
        let negatives = match &s.negatives {
            Some(name) => {
                let p = member(dir, &mpath, name)?;
                let (rows, cols, v) = read_npy_f32(&p)?;
                if rows == 0 || cols != s.dim || v.iter().any(|x| !x.is_finite()) {
                    return Err(Error::mismatch(
                        &p,
                        format!("{rows}×{cols}, need K×{} finite values", s.dim),
                    ));
                }
                Some(v)
            }
            None => None,
        };
        map.semantic = Some(Semantic {
            dim: s.dim,
            encoder: s.encoder.clone(),
            codebook,
            supervision,
            negatives,
        });
    }
    Ok(map)
}

#[cfg(test)]
mod ply_compat_tests;
#[cfg(test)]
mod tests;
