//! `xgs.Map`: a map folder (map.ply + codebook.npy + map.json) in memory, its arrays as NumPy,
//! decoding and rendering.

use std::path::PathBuf;
use std::sync::Mutex;

use numpy::{PyArrayDyn, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use xgs_core::map::{MapData, Semantic, read_map, write_map};
use xgs_core::thinker::{self, Prompt, Thinker};
use xgs_raster::{Gaussians, SH_C0};

use crate::arrays::{flat, matrix, out, out_u32, vector};
use crate::camera::Camera;
use crate::errors::{self, value};
use crate::gpu::with_gpu;

/// A Gaussian map, optionally semantic (per-Gaussian codebook logits plus the L×D codebook).
///
/// Arrays come back as new float32 NumPy arrays (copies; the map is immutable from Python).
#[pyclass(module = "xgs", frozen)]
pub struct Map {
    pub data: MapData,
    /// The map on the GPU for queries, uploaded on the first one.
    thinker: Mutex<Option<Thinker>>,
    /// The map on the GPU for renders (codebook weights as features), uploaded on the first.
    render_gaussians: Mutex<Option<xgs_raster::GpuGaussians>>,
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

impl Map {
    pub fn new(data: MapData) -> Map {
        Map {
            data,
            thinker: Mutex::new(None),
            render_gaussians: Mutex::new(None),
        }
    }

    /// Runs `f` on this map's Thinker (uploading the map on first use), GIL released.
    fn with_thinker<T: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut Thinker) -> xgs_core::Result<T> + Send,
    ) -> PyResult<T> {
        self.semantic()?;
        with_gpu(py, |g| {
            let mut guard = self.thinker.lock().unwrap_or_else(|p| p.into_inner());
            if guard.is_none() {
                *guard = Some(Thinker::new(&g.ctx, &self.data)?);
            }
            match guard.as_mut() {
                Some(t) => f(t),
                None => Err(xgs_core::Error::Invariant("Thinker not ready".into())),
            }
        })
    }

    fn prompt(
        &self,
        embedding: &PyReadonlyArray1<'_, f32>,
        negatives: &PyReadonlyArray2<'_, f32>,
    ) -> PyResult<Prompt> {
        let d = self.semantic()?.dim;
        let e = vector("embedding", embedding, Some(d))?;
        let (_, _, n) = matrix("negatives", negatives, None, Some(d))?;
        Prompt::new(&e, &n).map_err(errors::core)
    }

    fn n(&self) -> usize {
        self.data.gaussians.len()
    }
    fn semantic(&self) -> PyResult<&Semantic> {
        self.data
            .semantic
            .as_ref()
            .ok_or_else(|| value("the map has no semantics (no logits/codebook)"))
    }
}

#[pymethods]
impl Map {
    /// The splat viewer with this map as one self-contained HTML page (what `xgs.view` shows);
    /// at most `max_gaussians` of them (those of largest opacity × size²).
    #[pyo3(signature = (max_gaussians=500_000))]
    fn viewer_page(&self, py: Python<'_>, max_gaussians: usize) -> String {
        py.detach(|| {
            let scene = xgs_core::view::build_scene(
                &self.data,
                xgs_core::view::SceneParts {
                    title: "map".into(),
                    max_gaussians,
                    ..Default::default()
                },
            );
            xgs_core::view::standalone_html(&scene)
        })
    }

    /// Reads a map folder written by `xgs run` or `Map.save`.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Map> {
        let data = py.detach(|| read_map(&path)).map_err(errors::core)?;
        Ok(Map::new(data))
    }

    /// Builds a map from arrays (all float32): positions (N,3); scales (N,3) in world units,
    /// > 0; rotations (N,4) quaternions w,x,y,z; opacities (N,) in [0,1]; colours (N,3) RGB in
    /// [0,1]; optionally logits (N,L) with codebook (L,D) and the encoder's name.
    #[staticmethod]
    #[pyo3(signature = (positions, scales, rotations, opacities, colours, logits=None, codebook=None, encoder="unknown"))]
    #[allow(clippy::too_many_arguments)]
    fn from_arrays(
        positions: PyReadonlyArray2<'_, f32>,
        scales: PyReadonlyArray2<'_, f32>,
        rotations: PyReadonlyArray2<'_, f32>,
        opacities: PyReadonlyArray1<'_, f32>,
        colours: PyReadonlyArray2<'_, f32>,
        logits: Option<PyReadonlyArray2<'_, f32>>,
        codebook: Option<PyReadonlyArray2<'_, f32>>,
        encoder: &str,
    ) -> PyResult<Map> {
        let (n, _, pos) = matrix("positions", &positions, None, Some(3))?;
        let (_, _, sc) = matrix("scales", &scales, Some(n), Some(3))?;
        let (_, _, rot) = matrix("rotations", &rotations, Some(n), Some(4))?;
        let op = vector("opacities", &opacities, Some(n))?;
        let (_, _, col) = matrix("colours", &colours, Some(n), Some(3))?;
        if let Some(i) = sc.iter().position(|&s| s <= 0.0) {
            return Err(value(format!(
                "scales: value {} at row {} is not > 0",
                sc[i],
                i / 3
            )));
        }
        if let Some(i) = op.iter().position(|&o| !(0.0..=1.0).contains(&o)) {
            return Err(value(format!(
                "opacities: value {} at row {i} is outside [0, 1]",
                op[i]
            )));
        }
        if let Some(i) = rot
            .chunks_exact(4)
            .position(|q| q.iter().map(|v| v * v).sum::<f32>() < 1e-12)
        {
            return Err(value(format!("rotations: row {i} is a zero quaternion")));
        }
        let mut g = Gaussians::default();
        let (channels, semantic) = match (&logits, &codebook) {
            (None, None) => (0, None),
            (Some(z), Some(e)) => {
                let (_, l, z) = matrix("logits", z, Some(n), None)?;
                let (_, d, e) = matrix("codebook", e, Some(l), None)?;
                if l == 0 || d == 0 {
                    return Err(value(
                        "logits/codebook: need L ≥ 1 codewords of dimension D ≥ 1",
                    ));
                }
                g.features = z;
                let s = Semantic {
                    dim: d,
                    encoder: encoder.to_owned(),
                    codebook: e,
                    ..Default::default()
                };
                (l as u32, Some(s))
            }
            _ => {
                return Err(value(
                    "logits and codebook go together: give both or neither",
                ));
            }
        };
        g.channels = channels;
        for i in 0..n {
            let o = op[i].clamp(1e-6, 1.0 - 1e-6);
            g.means.push([pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]]);
            g.quats
                .push([rot[4 * i], rot[4 * i + 1], rot[4 * i + 2], rot[4 * i + 3]]);
            g.log_scales
                .push([sc[3 * i].ln(), sc[3 * i + 1].ln(), sc[3 * i + 2].ln()]);
            g.opacity_logits.push((o / (1.0 - o)).ln());
            g.sh.push(std::array::from_fn(|c| (col[3 * i + c] - 0.5) / SH_C0));
        }
        Ok(Map::new(MapData {
            gaussians: g,
            semantic,
        }))
    }

    /// Writes the map folder (map.ply, codebook.npy with semantics, map.json), each file
    /// atomically, the manifest last.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| write_map(&path, &self.data))
            .map_err(errors::core)
    }

    fn __len__(&self) -> usize {
        self.n()
    }

    fn __repr__(&self) -> String {
        match &self.data.semantic {
            Some(s) => format!(
                "Map({} Gaussians, L={} codewords, D={}, encoder={:?})",
                self.n(),
                self.data.gaussians.channels,
                s.dim,
                s.encoder
            ),
            None => format!("Map({} Gaussians, no semantics)", self.n()),
        }
    }

    /// Number of codewords L (0 without semantics).
    #[getter]
    fn codewords(&self) -> usize {
        if self.data.semantic.is_some() {
            self.data.gaussians.channels as usize
        } else {
            0
        }
    }

    /// Embedding dimension D (0 without semantics).
    #[getter]
    fn dim(&self) -> usize {
        self.data.semantic.as_ref().map_or(0, |s| s.dim)
    }

    /// The encoder the embeddings come from (None without semantics).
    #[getter]
    fn encoder(&self) -> Option<String> {
        self.data.semantic.as_ref().map(|s| s.encoder.clone())
    }

    /// (N, 3) Gaussian centres.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        out(py, flat(&self.data.gaussians.means), &[self.n(), 3])
    }

    /// (N, 3) scales in world units (exp of the stored log-scales).
    #[getter]
    fn scales<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let v = flat(&self.data.gaussians.log_scales)
            .into_iter()
            .map(f32::exp)
            .collect();
        out(py, v, &[self.n(), 3])
    }

    /// (N, 4) rotations as stored, quaternions w, x, y, z (not necessarily unit).
    #[getter]
    fn rotations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        out(py, flat(&self.data.gaussians.quats), &[self.n(), 4])
    }

    /// (N,) opacities in [0, 1] (sigmoid of the stored logits).
    #[getter]
    fn opacities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let v = self
            .data
            .gaussians
            .opacity_logits
            .iter()
            .map(|&x| sigmoid(x))
            .collect();
        out(py, v, &[self.n()])
    }

    /// (N, 3) base colours (the SH degree-0 term, `0.5 + C0·sh₀`), RGB.
    #[getter]
    fn colours<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let g = &self.data.gaussians;
        let k = g.sh_coeffs();
        let v = (0..self.n())
            .flat_map(|i| g.sh[i * k].map(|c| 0.5 + SH_C0 * c))
            .collect();
        out(py, v, &[self.n(), 3])
    }

    /// (N, K, 3) spherical-harmonics coefficients as stored, K = (degree + 1)².
    #[getter]
    fn sh<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let g = &self.data.gaussians;
        out(py, flat(&g.sh), &[self.n(), g.sh_coeffs(), 3])
    }

    /// (N, L) codebook logits z (raises ValueError without semantics).
    #[getter]
    fn logits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        self.semantic()?;
        let g = &self.data.gaussians;
        out(py, g.features.clone(), &[self.n(), g.channels as usize])
    }

    /// (L, D) codebook E (raises ValueError without semantics).
    #[getter]
    fn codebook<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let s = self.semantic()?;
        out(
            py,
            s.codebook.clone(),
            &[self.data.gaussians.channels as usize, s.dim],
        )
    }

    /// (N, L) codebook weights w = softmax(z).
    fn codebook_weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let l = self
            .semantic()
            .map(|_| self.data.gaussians.channels as usize)?;
        let w = py
            .detach(|| thinker::codebook_weights(&self.data))
            .map_err(errors::core)?;
        out(py, w, &[self.n(), l])
    }

    /// (N, D) decoded features f̂ = Eᵀ softmax(z); with `normalize`, f̂ / (‖f̂‖ + 1e-6).
    #[pyo3(signature = (normalize=false))]
    fn decode_features<'py>(
        &self,
        py: Python<'py>,
        normalize: bool,
    ) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let d = self.semantic()?.dim;
        let mut f = py
            .detach(|| thinker::decode_features(&self.data))
            .map_err(errors::core)?;
        if normalize {
            for row in f.chunks_exact_mut(d) {
                let n = row.iter().map(|v| v * v).sum::<f32>().sqrt() + thinker::NORM_EPS;
                row.iter_mut().for_each(|v| *v /= n);
            }
        }
        out(py, f, &[self.n(), d])
    }

    /// Renders the map seen by `camera` on the GPU. Returns a dict of float32 arrays: `rgb`
    /// (H,W,3), `depth` (H,W; 0 where nothing is seen), `alpha` (H,W) and, for a semantic map,
    /// `weights` (H,W,L), the splatted codebook weights w(x); with `decode=True` also
    /// `features` (H,W,D) = Eᵀw(x) (large: H·W·D floats).
    #[pyo3(signature = (camera, decode=false))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        camera: &Camera,
        decode: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let cam = camera.inner;
        let r = with_gpu(py, |g| {
            let mut guard = self
                .render_gaussians
                .lock()
                .unwrap_or_else(|p| p.into_inner());
            if guard.is_none() {
                *guard = Some(thinker::upload_weights(&g.ctx, &self.data)?);
            }
            match guard.as_ref() {
                Some(gg) => thinker::render_map(&mut g.renderer, gg, &cam),
                None => Err(xgs_core::Error::Invariant("render upload missing".into())),
            }
        })?;
        let (h, w) = (r.height as usize, r.width as usize);
        let dict = PyDict::new(py);
        dict.set_item("rgb", out(py, flat(&r.rgb), &[h, w, 3])?)?;
        dict.set_item("depth", out(py, r.depth, &[h, w])?)?;
        dict.set_item("alpha", out(py, r.alpha, &[h, w])?)?;
        if let Some(s) = &self.data.semantic {
            let l = r.codewords;
            if decode {
                let d = s.dim;
                let feats =
                    py.detach(|| thinker::decode::decode_weights(&r.weights, l, &s.codebook, d));
                dict.set_item("features", out(py, feats, &[h, w, d])?)?;
            }
            dict.set_item("weights", out(py, r.weights, &[h, w, l])?)?;
        }
        Ok(dict)
    }

    /// (N,) relevance of every Gaussian to a prompt: `min` over the negatives of
    /// softmax(τ·[f̃·t⁺, f̃·t⁻])₀, τ = 10, f̃ the normalised decoded feature. `embedding` is
    /// the prompt's (D,) embedding, `negatives` (K, D) those of the negative phrases (both
    /// normalised here), from the map's encoder.
    fn relevance<'py>(
        &self,
        py: Python<'py>,
        embedding: PyReadonlyArray1<'_, f32>,
        negatives: PyReadonlyArray2<'_, f32>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let p = self.prompt(&embedding, &negatives)?;
        let r = self.with_thinker(py, |t| t.relevance(&p))?;
        out(py, r, &[self.n()])
    }

    /// The prompt's calibrated relevance threshold δ(p): midway between the margin over the
    /// negatives of the map's best-matching codeword and that of its rival (the best codeword
    /// of another concept), as a relevance, at least 0.5. `relevance(...) > threshold(...)` is
    /// the prompt's mask (docs/semantics.md).
    fn threshold(
        &self,
        py: Python<'_>,
        embedding: PyReadonlyArray1<'_, f32>,
        negatives: PyReadonlyArray2<'_, f32>,
    ) -> PyResult<f32> {
        let p = self.prompt(&embedding, &negatives)?;
        self.with_thinker(py, |t| t.threshold(&p, thinker::Threshold::Calibrated))
    }

    /// The pixel relevance map R(x) seen by `camera`: a dict of `relevance` (H,W; 0 where the
    /// splatted weights sum below 0.5), `rgb` (H,W,3) and `alpha` (H,W).
    fn relevance_image<'py>(
        &self,
        py: Python<'py>,
        camera: &Camera,
        embedding: PyReadonlyArray1<'_, f32>,
        negatives: PyReadonlyArray2<'_, f32>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = self.prompt(&embedding, &negatives)?;
        let cam = camera.inner;
        let img = self.with_thinker(py, |t| t.relevance_image(&p, &cam))?;
        let (h, w) = (img.height as usize, img.width as usize);
        let dict = PyDict::new(py);
        dict.set_item("relevance", out(py, img.relevance, &[h, w])?)?;
        dict.set_item("rgb", out(py, flat(&img.rgb), &[h, w, 3])?)?;
        dict.set_item("alpha", out(py, img.alpha, &[h, w])?)?;
        Ok(dict)
    }

    /// The `m` Gaussians of highest entropy H = −Σₖ pₖ ln pₖ of p = softmax(z) over the L
    /// codewords (ties: lower index first), as a token sequence for a VLM: a dict of
    /// `indices` (M,) uint32, `entropy` (M,), `positions` (M,3), `features` (M,D) decoded.
    fn entropy_tokens<'py>(&self, py: Python<'py>, m: usize) -> PyResult<Bound<'py, PyDict>> {
        let t = self.with_thinker(py, |t| t.entropy_tokens(m))?;
        let k = t.indices.len();
        let dict = PyDict::new(py);
        dict.set_item("indices", out_u32(py, t.indices))?;
        dict.set_item("entropy", out(py, t.entropy, &[k])?)?;
        dict.set_item("positions", out(py, flat(&t.positions), &[k, 3])?)?;
        dict.set_item("features", out(py, t.features, &[k, t.dim])?)?;
        Ok(dict)
    }
}
