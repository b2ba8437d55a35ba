//! `xgs.open`: a sequence folder (TUM, Replica, ScanNet, generic, MCAP; detected) as an
//! iterator of frames as NumPy arrays, the inputs `Perceiver.process` takes; and `xgs.synth`,
//! the built-in synthetic scene written in any layout.

use std::path::PathBuf;
use std::sync::Mutex;

use numpy::IntoPyArray;
use numpy::ndarray::{Array2, Array3};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use xgs_core::io::{Layout, OpenOptions, SemanticInput, Sequence as CoreSequence};

use crate::convert;
use crate::errors::{self, value};

/// Frames of a sequence, read ahead on a worker thread.
#[pyclass(module = "xgs", frozen)]
pub struct Sequence {
    seq: Mutex<Box<dyn CoreSequence>>,
    path: PathBuf,
}

#[pymethods]
impl Sequence {
    /// The camera (fx, fy, cx, cy, width, height; OpenCV pixel centres), for `xgs.Perceiver`.
    #[getter]
    fn intrinsics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.seq.lock().unwrap_or_else(|p| p.into_inner());
        convert::intrinsics_dict(py, s.intrinsics())
    }

    /// The layout it was read as.
    #[getter]
    fn layout(&self) -> String {
        let s = self.seq.lock().unwrap_or_else(|p| p.into_inner());
        s.layout().to_string()
    }

    fn __len__(&self) -> PyResult<usize> {
        let s = self.seq.lock().unwrap_or_else(|p| p.into_inner());
        s.len_hint()
            .ok_or_else(|| pyo3::exceptions::PyTypeError::new_err("length not known up front"))
    }

    fn __iter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    /// The next frame as a dict: `index`, `timestamp`, `rgb` (H,W,3) uint8, and when the
    /// sequence has them `depth` (H,W) float32 metres, `gt_pose` (4×4 camera-to-world),
    /// `prior_depth`, `prior_pose`, `features` (what `Perceiver.process` takes: a region
    /// table `(ids (H,W) uint16, table (R,D))` or a dense `(D,h,w)` array).
    fn __next__<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let next = py.detach(|| {
            let mut s = self.seq.lock().unwrap_or_else(|p| p.into_inner());
            s.next()
        });
        let Some(frame) = next else { return Ok(None) };
        let f = frame.map_err(errors::input)?;
        let d = PyDict::new(py);
        let (w, h) = (f.rgb.width() as usize, f.rgb.height() as usize);
        d.set_item("index", f.index)?;
        d.set_item("timestamp", f.timestamp)?;
        let rgb = Array3::from_shape_vec((h, w, 3), f.rgb.into_raw())
            .map_err(|e| value(format!("internal: {e}")))?;
        d.set_item("rgb", rgb.into_pyarray(py))?;
        let img = |di: xgs_core::DepthImage| {
            Array2::from_shape_vec((di.height as usize, di.width as usize), di.data)
                .map_err(|e| value(format!("internal: {e}")))
        };
        if let Some(depth) = f.depth {
            d.set_item("depth", img(depth)?.into_pyarray(py))?;
        }
        if let Some(p) = f.gt_pose {
            d.set_item("gt_pose", convert::pose_matrix(&p))?;
        }
        if let Some(prior) = f.prior {
            if let Some(pd) = prior.depth {
                d.set_item("prior_depth", img(pd)?.into_pyarray(py))?;
            }
            if let Some(p) = prior.pose {
                d.set_item("prior_pose", convert::pose_matrix(&p))?;
            }
        }
        match f.semantic {
            Some(SemanticInput::Regions {
                width,
                height,
                region_ids,
                dim,
                features,
            }) => {
                let ids = Array2::from_shape_vec((height as usize, width as usize), region_ids)
                    .map_err(|e| value(format!("internal: {e}")))?;
                let rows = features.len() / dim.max(1);
                let table = Array2::from_shape_vec((rows, dim), features)
                    .map_err(|e| value(format!("internal: {e}")))?;
                d.set_item("features", (ids.into_pyarray(py), table.into_pyarray(py)))?;
            }
            Some(SemanticInput::Dense {
                width,
                height,
                dim,
                features,
            }) => {
                let a = Array3::from_shape_vec((dim, height as usize, width as usize), features)
                    .map_err(|e| value(format!("internal: {e}")))?;
                d.set_item("features", a.into_pyarray(py))?;
            }
            None => {}
        }
        Ok(Some(d))
    }

    fn __repr__(&self) -> String {
        let s = self.seq.lock().unwrap_or_else(|p| p.into_inner());
        let k = s.intrinsics();
        format!(
            "Sequence({}, {}, {}×{}, {} frames)",
            self.path.display(),
            s.layout(),
            k.width,
            k.height,
            s.len_hint().map_or("?".into(), |n| n.to_string())
        )
    }
}

/// Opens a sequence folder (or .mcap file); frames undistorted, priors and semantic inputs
/// attached when the folder has them.
#[pyfunction]
#[pyo3(signature = (path, max_frames=None, stride=1, semantics=true, prior_dir=None, semantic_dir=None))]
pub fn open(
    py: Python<'_>,
    path: PathBuf,
    max_frames: Option<usize>,
    stride: usize,
    semantics: bool,
    prior_dir: Option<PathBuf>,
    semantic_dir: Option<PathBuf>,
) -> PyResult<Sequence> {
    let opts = OpenOptions {
        max_frames,
        stride,
        load_semantics: semantics,
        prior_dir,
        semantic_dir,
        ..OpenOptions::default()
    };
    opts.validate().map_err(errors::core)?;
    let seq = py
        .detach(|| xgs_core::open_sequence(&path, &opts))
        .map_err(errors::input)?;
    Ok(Sequence {
        seq: Mutex::new(seq),
        path,
    })
}

/// Writes the built-in synthetic room (RGB, depth, ground truth, semantic inputs) into `out`
/// in `layout` ("tum", "replica", "scannet", "generic", "mcap"); returns the sequence path
/// (the folder, or the .mcap file).
#[pyfunction]
#[pyo3(signature = (out, width=96, height=72, frames=24, seed=0, layout="tum"))]
pub fn synth(
    py: Python<'_>,
    out: PathBuf,
    width: u32,
    height: u32,
    frames: usize,
    seed: u64,
    layout: &str,
) -> PyResult<PathBuf> {
    let layout = match layout {
        "tum" => Layout::Tum,
        "replica" => Layout::Replica,
        "scannet" => Layout::ScanNet,
        "generic" => Layout::Generic,
        "mcap" => Layout::Mcap,
        other => {
            return Err(value(format!(
                "layout {other:?}: one of \"tum\", \"replica\", \"scannet\", \"generic\", \"mcap\""
            )));
        }
    };
    let cfg = xgs_core::synth::SynthConfig {
        frames,
        seed,
        ..xgs_core::synth::SynthConfig::with_size(width, height)
    };
    py.detach(|| xgs_core::synth::write_scene_as(&out, &cfg, layout))
        .map_err(errors::core)?;
    Ok(match layout {
        Layout::Mcap => out.join("synth.mcap"),
        _ => out,
    })
}
