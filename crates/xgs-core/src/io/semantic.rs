//! Semantic inputs stored beside any layout, under `<root>/semantic/`, in the paper's two
//! pathways:
//!
//! - region-indexed: `regions/<stem>.png` (16-bit region id per pixel, 65535 = background) with
//!   `features/<stem>.npy` (float32, shape R × D: row r is region r's feature);
//! - dense: `dense/<stem>.npy` (float32, shape D × H_f × W_f, usually coarser than the image).
//!
//! Beside them, optionally: `encoder.txt` (one line: the encoder's name, carried into
//! `map.json`) and `negatives.npy` (float32, K × D: the canonical negative phrases' embeddings
//! from the same encoder, "object", "things", "stuff", "texture", which a run carries into its
//! map for `xgs query`); [`read_meta`] reads them.
//!
//! `<stem>` is the RGB file's stem; regions win when both exist. When the reader undistorts a
//! frame, region ids go through the same nearest remap (outside → background); dense maps are
//! left as they are (too coarse for the remap to matter). `.npy` files must be C-order float32.

use std::path::{Path, PathBuf};

use crate::camera::Undistorter;
use crate::io::frame::SemanticInput;
use crate::io::images::read_u16;
use crate::{Error, Result};

/// Where a sequence's semantic inputs live, opened once per sequence.
#[derive(Clone, Debug)]
pub struct SemanticSource {
    dir: PathBuf,
    /// D of the first file read and that file: every later frame must match it.
    first_dim: std::sync::Arc<std::sync::OnceLock<(usize, PathBuf)>>,
}

impl SemanticSource {
    /// `None` when `<root>/semantic` does not exist.
    pub fn open(root: &Path) -> Option<SemanticSource> {
        let dir = root.join("semantic");
        dir.is_dir().then_some(SemanticSource {
            dir,
            first_dim: Default::default(),
        })
    }

    /// Semantic inputs in the folder `dir` itself (laid out like `<root>/semantic`), which was
    /// named on purpose and so must exist.
    pub fn at(dir: &Path) -> Result<SemanticSource> {
        if !dir.is_dir() {
            return Err(Error::missing(dir, "semantic folder"));
        }
        Ok(SemanticSource {
            dir: dir.to_path_buf(),
            first_dim: Default::default(),
        })
    }

    /// Refuses a feature dimension that differs from the first file's.
    fn check_dim(&self, dim: usize, path: &Path) -> Result<()> {
        let (first, first_path) = self.first_dim.get_or_init(|| (dim, path.to_path_buf()));
        if *first != dim {
            return Err(Error::mismatch(
                path,
                format!(
                    "features have D = {dim}, but {} has D = {first} (D must not change between frames)",
                    first_path.display()
                ),
            ));
        }
        Ok(())
    }

    /// The semantic input of the frame whose RGB file has `stem`, checked against the RGB size.
    pub fn load(
        &self,
        stem: &str,
        (width, height): (u32, u32),
        undistorter: Option<&Undistorter>,
    ) -> Result<Option<SemanticInput>> {
        let regions = self.dir.join("regions").join(format!("{stem}.png"));
        let dense = self.dir.join("dense").join(format!("{stem}.npy"));
        if regions.is_file() {
            let (w, h, mut ids) = read_u16(&regions)?;
            if (w, h) != (width, height) {
                return Err(Error::mismatch(
                    &regions,
                    format!("regions are {w}×{h}, RGB is {width}×{height}"),
                ));
            }
            let feat_path = self.dir.join("features").join(format!("{stem}.npy"));
            if !feat_path.is_file() {
                return Err(Error::missing(
                    &feat_path,
                    format!("feature table for {}", regions.display()),
                ));
            }
            let (shape, features) = read_npy_f32(&feat_path)?;
            let [rows, dim] = shape[..] else {
                return Err(Error::invalid(
                    &feat_path,
                    format!("expected a 2-D R×D table, found shape {shape:?}"),
                ));
            };
            if dim == 0 {
                return Err(Error::invalid(&feat_path, "feature dimension D is 0"));
            }
            self.check_dim(dim, &feat_path)?;
            if let Some(i) = ids
                .iter()
                .position(|&id| id != SemanticInput::BACKGROUND && usize::from(id) >= rows)
            {
                let id = ids.get(i).copied().unwrap_or_default();
                return Err(Error::invalid(
                    &regions,
                    format!(
                        "region id {id} at pixel ({}, {}) but {} has {rows} rows",
                        i % w as usize,
                        i / w as usize,
                        feat_path.display()
                    ),
                ));
            }
            if let Some(u) = undistorter {
                ids = u.remap_nearest(&ids, SemanticInput::BACKGROUND, &regions)?;
            }
            Ok(Some(SemanticInput::Regions {
                width,
                height,
                region_ids: ids,
                dim,
                features,
            }))
        } else if dense.is_file() {
            let (shape, features) = read_npy_f32(&dense)?;
            let [dim, h, w] = shape[..] else {
                return Err(Error::invalid(
                    &dense,
                    format!("expected a 3-D D×H×W array, found shape {shape:?}"),
                ));
            };
            let (Ok(wu), Ok(hu)) = (u32::try_from(w), u32::try_from(h)) else {
                return Err(Error::invalid(&dense, "feature map too large"));
            };
            if dim == 0 || w == 0 || h == 0 {
                return Err(Error::invalid(
                    &dense,
                    format!("empty feature map, shape {shape:?}"),
                ));
            }
            if wu > width || hu > height {
                return Err(Error::mismatch(
                    &dense,
                    format!("dense map is {wu}×{hu}, larger than the {width}×{height} image"),
                ));
            }
            self.check_dim(dim, &dense)?;
            Ok(Some(SemanticInput::Dense {
                width: wu,
                height: hu,
                dim,
                features,
            }))
        } else {
            Ok(None)
        }
    }
}

/// Reads a C-order float32 `.npy`: its shape and values, all finite.
pub fn read_npy_f32(path: &Path) -> Result<(Vec<usize>, Vec<f32>)> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let file_len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    let npy = npyz::NpyFile::new(std::io::BufReader::new(file))
        .map_err(|e| Error::corrupt(path, format!("bad .npy header: {e}")))?;
    if npy.order() != npyz::Order::C {
        return Err(Error::invalid(
            path,
            "Fortran-order array (save it C-contiguous)",
        ));
    }
    let shape: Vec<usize> = npy
        .shape()
        .iter()
        .map(|&d| usize::try_from(d).unwrap_or(usize::MAX))
        .collect();
    let count = shape.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d));
    // Check against the file size before reading, so a lying header cannot make us reserve
    // an enormous buffer.
    match count {
        Some(n) if (n as u64).saturating_mul(4) <= file_len => {}
        _ => {
            return Err(Error::corrupt(
                path,
                format!("truncated: shape {shape:?} does not fit in {file_len} bytes"),
            ));
        }
    }
    let dtype = npy.dtype();
    let reader = npy
        .data::<f32>()
        .map_err(|e| Error::invalid(path, format!("expected float32, found {dtype:?}: {e}")))?;
    let values: Vec<f32> = reader
        .collect::<std::io::Result<_>>()
        .map_err(|e| Error::corrupt(path, format!("cannot read data: {e}")))?;
    if values.len() != count.unwrap_or(0) {
        return Err(Error::corrupt(
            path,
            format!("{} values for shape {shape:?}", values.len()),
        ));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(
            path,
            format!("non-finite value (NaN/inf) at flat index {i}"),
        ));
    }
    Ok((shape, values))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::io::images::test_util::*;
    use npyz::WriterBuilder;

    pub fn write_npy_f32(path: &Path, shape: &[u64], values: &[f32]) {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        let mut buf = vec![];
        let mut w = npyz::WriteOptions::new()
            .default_dtype()
            .shape(shape)
            .writer(&mut buf)
            .begin_nd()
            .unwrap();
        w.extend(values.iter().copied()).unwrap();
        w.finish().unwrap();
        std::fs::write(path, buf).unwrap();
    }

    #[test]
    fn loads_regions_and_dense() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        write_u16(&root.join("semantic/regions/a.png"), 6, 4, |x, _| {
            if x == 5 { 65535 } else { (x % 3) as u16 }
        });
        write_npy_f32(
            &root.join("semantic/features/a.npy"),
            &[3, 2],
            &[0.0, 1.0, 10.0, 11.0, 20.0, 21.0],
        );
        write_npy_f32(
            &root.join("semantic/dense/b.npy"),
            &[2, 2, 3],
            &(0..12).map(|i| i as f32).collect::<Vec<_>>(),
        );
        let src = SemanticSource::open(root).unwrap();
        match src.load("a", (6, 4), None).unwrap().unwrap() {
            SemanticInput::Regions {
                width,
                region_ids,
                dim,
                features,
                ..
            } => {
                assert_eq!((width, dim), (6, 2));
                assert_eq!(&region_ids[..6], &[0, 1, 2, 0, 1, 65535]);
                assert_eq!(features[2 * 2 + 1], 21.0);
            }
            other => panic!("{other:?}"),
        }
        match src.load("b", (6, 4), None).unwrap().unwrap() {
            SemanticInput::Dense {
                width,
                height,
                dim,
                features,
            } => {
                assert_eq!((width, height, dim, features.len()), (3, 2, 2, 12));
            }
            other => panic!("{other:?}"),
        }
        assert!(src.load("zzz", (6, 4), None).unwrap().is_none());
    }

    #[test]
    fn bad_semantics_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        let s = root.join("semantic");
        // NaN in a feature table.
        write_u16(&s.join("regions/nan.png"), 6, 4, |_, _| 0);
        write_npy_f32(&s.join("features/nan.npy"), &[1, 2], &[0.0, f32::NAN]);
        // Region id beyond the table.
        write_u16(&s.join("regions/big.png"), 6, 4, |x, _| x as u16);
        write_npy_f32(&s.join("features/big.npy"), &[3, 2], &[0.0; 6]);
        // Missing table, size mismatch, 8-bit regions, garbage png, wrong dtype, truncated npy.
        write_u16(&s.join("regions/nofeat.png"), 6, 4, |_, _| 0);
        write_u16(&s.join("regions/small.png"), 3, 4, |_, _| 0);
        write_npy_f32(&s.join("features/small.npy"), &[1, 2], &[0.0; 2]);
        std::fs::create_dir_all(s.join("regions")).unwrap();
        image::GrayImage::new(6, 4)
            .save(s.join("regions/eight.png"))
            .unwrap();
        write_garbage(&s.join("regions/junk.png"));
        write_npy_f32(&s.join("dense/wrongshape.npy"), &[2, 2], &[0.0; 4]);
        {
            let mut buf = vec![];
            let mut w = npyz::WriteOptions::new()
                .default_dtype()
                .shape(&[2, 2, 2])
                .writer(&mut buf)
                .begin_nd()
                .unwrap();
            w.extend([0f64; 8]).unwrap();
            w.finish().unwrap();
            std::fs::write(s.join("dense/f64.npy"), &buf).unwrap();
            write_npy_f32(&s.join("dense/trunc.npy"), &[4, 8, 8], &[0.0; 256]);
            let full = std::fs::read(s.join("dense/trunc.npy")).unwrap();
            std::fs::write(s.join("dense/trunc.npy"), &full[..full.len() - 100]).unwrap();
            std::fs::write(s.join("dense/header.npy"), b"\x93NUMPY garbage").unwrap();
        }
        let src = SemanticSource::open(root).unwrap();
        type Case = (&'static str, &'static str, fn(&Error) -> bool);
        let cases: [Case; 10] = [
            ("nan", "features/nan.npy", |e| {
                matches!(e, Error::Invalid { .. })
            }),
            ("big", "regions/big.png", |e| {
                matches!(e, Error::Invalid { .. })
            }),
            ("nofeat", "features/nofeat.npy", |e| {
                matches!(e, Error::Missing { .. })
            }),
            ("small", "regions/small.png", |e| {
                matches!(e, Error::Mismatch { .. })
            }),
            ("eight", "regions/eight.png", |e| {
                matches!(e, Error::Invalid { .. })
            }),
            ("junk", "regions/junk.png", |e| {
                matches!(e, Error::Corrupt { .. })
            }),
            ("wrongshape", "dense/wrongshape.npy", |e| {
                matches!(e, Error::Invalid { .. })
            }),
            ("f64", "dense/f64.npy", |e| {
                matches!(e, Error::Invalid { .. })
            }),
            ("trunc", "dense/trunc.npy", |e| {
                matches!(e, Error::Corrupt { .. })
            }),
            ("header", "dense/header.npy", |e| {
                matches!(e, Error::Corrupt { .. })
            }),
        ];
        for (stem, file, kind) in cases {
            let e = src.load(stem, (6, 4), None).unwrap_err();
            assert!(kind(&e), "{stem}: {e}");
            assert!(e.to_string().contains(file), "{stem}: {e}");
        }
    }

    #[test]
    fn dimension_must_not_change_and_dense_must_fit() {
        let dir = tempfile::tempdir().unwrap();
        let s = dir.path().join("semantic");
        write_npy_f32(&s.join("dense/a.npy"), &[3, 2, 2], &[0.0; 12]);
        write_npy_f32(&s.join("dense/b.npy"), &[4, 2, 2], &[0.0; 16]);
        write_npy_f32(&s.join("dense/big.npy"), &[3, 5, 2], &[0.0; 30]);
        let src = SemanticSource::open(dir.path()).unwrap();
        assert!(src.load("a", (6, 4), None).unwrap().is_some());
        let e = src.load("b", (6, 4), None).unwrap_err();
        assert!(matches!(e, Error::Mismatch { .. }), "{e}");
        assert!(
            e.to_string().contains("dense/b.npy") && e.to_string().contains("D = 4"),
            "{e}"
        );
        // A clone (the prefetch thread's) shares the first dimension.
        let e = src.clone().load("b", (6, 4), None).unwrap_err();
        assert!(e.to_string().contains("a.npy"), "{e}");
        let e = src.load("big", (6, 4), None).unwrap_err();
        assert!(e.to_string().contains("dense/big.npy"), "{e}");
    }
}

/// What a semantic folder says about its features besides the frames.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SemanticMeta {
    /// `encoder.txt`'s first line.
    pub encoder: Option<String>,
    /// `negatives.npy`: `(K, D, values)`.
    pub negatives: Option<(usize, usize, Vec<f32>)>,
}

/// Reads `dir/encoder.txt` and `dir/negatives.npy`, each when present.
pub fn read_meta(dir: &Path) -> Result<SemanticMeta> {
    let ep = dir.join("encoder.txt");
    let encoder = if ep.is_file() {
        let text = std::fs::read_to_string(&ep).map_err(|e| Error::io(&ep, e))?;
        let name = text.lines().next().unwrap_or_default().trim().to_string();
        if name.is_empty() {
            return Err(Error::invalid(&ep, "empty encoder name"));
        }
        Some(name)
    } else {
        None
    };
    let np = dir.join("negatives.npy");
    let negatives = if np.is_file() {
        let (k, d, v) = crate::io::npy::read_npy_f32(&np)?;
        if k == 0 || d == 0 || v.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid(
                &np,
                format!("{k}×{d}: need K, D ≥ 1 and finite values"),
            ));
        }
        Some((k, d, v))
    } else {
        None
    };
    Ok(SemanticMeta { encoder, negatives })
}
