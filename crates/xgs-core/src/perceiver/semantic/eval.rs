//! Evaluating and showing distilled semantics: per-pixel argmax class of decoded features
//! (cosine against class embeddings), mean IoU against ground-truth classes, and the semantic
//! panel of `renders/` (class colours when classes are known, else a 3-component PCA).

use std::path::Path;

use crate::io::frame::SemanticInput;
use crate::{Error, Result};

/// `semantic/classes.json` of synthetic scenes: the class of each instance (region id).
#[derive(Clone, Debug, serde::Deserialize)]
pub struct ClassList {
    pub instances: Vec<String>,
    pub classes: Vec<String>,
}

impl ClassList {
    pub fn read(path: &Path) -> Result<ClassList> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let c: ClassList = serde_json::from_str(&text)
            .map_err(|e| Error::corrupt(path, format!("expected {{instances, classes}}: {e}")))?;
        if let Some(bad) = c.instances.iter().find(|i| !c.classes.contains(i)) {
            return Err(Error::invalid(
                path,
                format!("instance class '{bad}' not in classes"),
            ));
        }
        Ok(c)
    }

    /// Class index of every region id.
    pub fn class_of_region(&self) -> Vec<usize> {
        self.instances
            .iter()
            .map(|i| self.classes.iter().position(|c| c == i).unwrap_or(0))
            .collect()
    }

    /// Class embeddings (`C × D`) read off a region table (row r = instance r's feature);
    /// `None` when a class has no row in it.
    pub fn embeddings(&self, input: &SemanticInput) -> Option<(usize, Vec<f32>)> {
        let SemanticInput::Regions { dim, features, .. } = input else {
            return None;
        };
        let d = *dim;
        let of = self.class_of_region();
        let mut out = vec![f32::NAN; self.classes.len() * d];
        for (r, &c) in of.iter().enumerate() {
            if let Some(row) = features.get(r * d..(r + 1) * d) {
                out[c * d..(c + 1) * d].copy_from_slice(row);
            }
        }
        out.iter().all(|v| v.is_finite()).then_some((d, out))
    }
}

/// Argmax over classes of cos(feature, class embedding) per sample (on every core: a
/// full-resolution view at D = 512 is 150M multiply-adds per class).
pub fn argmax_classes(features: &[f32], classes: &[f32], dim: usize) -> Vec<usize> {
    let dim = dim.max(1);
    let c = classes.len() / dim;
    let unit: Vec<f32> = (0..c)
        .flat_map(|k| {
            let e = &classes[k * dim..(k + 1) * dim];
            let norm = e.iter().map(|v| v * v).sum::<f32>().sqrt().max(1e-12);
            e.iter().map(move |v| v / norm)
        })
        .collect();
    let argmax = |f: &[f32]| {
        (0..c)
            .map(|k| {
                let e = &unit[k * dim..(k + 1) * dim];
                f.iter().zip(e).map(|(a, b)| a * b).sum::<f32>()
            })
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map_or(0, |m| m.0)
    };
    let samples = features.len() / dim;
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let per = samples.div_ceil(threads).max(4096);
    let mut out = vec![0usize; samples];
    std::thread::scope(|s| {
        for (o, f) in out
            .chunks_mut(per)
            .zip(features[..samples * dim].chunks(per * dim))
        {
            s.spawn(move || {
                for (o, f) in o.iter_mut().zip(f.chunks_exact(dim)) {
                    *o = argmax(f);
                }
            });
        }
    });
    out
}

/// Per-class intersection and union counts, accumulated over frames.
#[derive(Clone, Debug, Default)]
pub struct IouCounts {
    pub intersection: Vec<u64>,
    pub union: Vec<u64>,
}

impl IouCounts {
    /// Adds one frame: `pred` per pixel, `truth` per pixel (`None` = unlabelled, skipped).
    pub fn add(&mut self, pred: &[usize], truth: &[Option<usize>], classes: usize) {
        self.intersection.resize(classes, 0);
        self.union.resize(classes, 0);
        for (&p, t) in pred.iter().zip(truth) {
            let Some(t) = *t else { continue };
            if p == t {
                self.intersection[t] += 1;
                self.union[t] += 1;
            } else {
                self.union[t] += 1;
                if p < classes {
                    self.union[p] += 1;
                }
            }
        }
    }

    /// Mean IoU over the classes that occur (union > 0).
    pub fn miou(&self) -> Option<f64> {
        let ious: Vec<f64> = self
            .intersection
            .iter()
            .zip(&self.union)
            .filter(|(_, u)| **u > 0)
            .map(|(i, u)| *i as f64 / *u as f64)
            .collect();
        (!ious.is_empty()).then(|| ious.iter().sum::<f64>() / ious.len() as f64)
    }
}

/// A distinct colour per class.
pub fn class_colour(c: usize) -> [u8; 3] {
    const P: [[u8; 3]; 12] = [
        [230, 25, 75],
        [60, 180, 75],
        [255, 225, 25],
        [0, 130, 200],
        [245, 130, 48],
        [145, 30, 180],
        [70, 240, 240],
        [240, 50, 230],
        [210, 245, 60],
        [250, 190, 212],
        [0, 128, 128],
        [170, 110, 40],
    ];
    P[c % P.len()]
}

/// Colours of features (`P × D`) along their first three principal components (power
/// iteration with deflation), each stretched to [0, 255] over the image.
// Index loops mirror the power iteration's formulas.
#[allow(clippy::needless_range_loop)]
pub fn pca_colours(features: &[f32], dim: usize) -> Vec<[u8; 3]> {
    let n = features.len() / dim.max(1);
    if n == 0 {
        return Vec::new();
    }
    let mut mean = vec![0.0f64; dim];
    for f in features.chunks_exact(dim) {
        for (m, v) in mean.iter_mut().zip(f) {
            *m += *v as f64 / n as f64;
        }
    }
    let centred = |i: usize, d: usize| features[i * dim + d] as f64 - mean[d];
    // The components are fitted on at most ~2048 samples, then every sample is projected.
    let fit: Vec<usize> = (0..n).step_by(n.div_ceil(2048).max(1)).collect();
    let mut comps: Vec<Vec<f64>> = Vec::new();
    for k in 0..3 {
        let mut v: Vec<f64> = (0..dim)
            .map(|d| ((d * 7 + k * 13) % 11) as f64 - 5.0)
            .collect();
        for _ in 0..20 {
            let mut next = vec![0.0; dim];
            for &i in &fit {
                let p: f64 = (0..dim).map(|d| centred(i, d) * v[d]).sum();
                for d in 0..dim {
                    next[d] += p * centred(i, d);
                }
            }
            for c in &comps {
                let dot: f64 = next.iter().zip(c).map(|(a, b)| a * b).sum();
                for d in 0..dim {
                    next[d] -= dot * c[d];
                }
            }
            let norm = next.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm < 1e-12 {
                break;
            }
            v = next.iter().map(|x| x / norm).collect();
        }
        comps.push(v);
    }
    let proj: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let mut p = [0.0; 3];
            for (k, c) in comps.iter().enumerate() {
                p[k] = (0..dim).map(|d| centred(i, d) * c[d]).sum();
            }
            p
        })
        .collect();
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in &proj {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    proj.iter()
        .map(|p| {
            std::array::from_fn(|k| {
                (255.0 * (p[k] - lo[k]) / (hi[k] - lo[k]).max(1e-12)).round() as u8
            })
        })
        .collect()
}

/// Writes a `w × h` colour image as PNG, atomically.
pub fn write_panel(path: &Path, w: u32, h: u32, colours: &[[u8; 3]]) -> Result<()> {
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb(colours.get((y * w + x) as usize).copied().unwrap_or([0; 3]))
    });
    crate::perceiver::files::renders::write_png_atomic(path, &img)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn miou_counts_and_argmax() {
        let classes = [1.0, 0.0, 0.0, 1.0];
        let pred = argmax_classes(&[0.9, 0.1, -0.2, 2.0, 1.0, 0.9], &classes, 2);
        assert_eq!(pred, vec![0, 1, 0]);
        let mut c = IouCounts::default();
        c.add(&pred, &[Some(0), Some(1), Some(1)], 2);
        // class 0: I 1, U 2; class 1: I 1, U 2.
        assert_eq!(c.miou(), Some(0.5));
        let cols = pca_colours(&[0.0, 0.0, 1.0, 1.0, 2.0, 2.0], 2);
        assert_eq!(cols[0][0].min(cols[2][0]), 0);
        assert_eq!(cols[0][0].max(cols[2][0]), 255);
    }
}
