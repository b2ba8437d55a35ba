//! What `xgs view PATH` (and the report) show: a run folder, a map folder or a PLY file read
//! into a [`ViewScene`], with whatever the folder holds besides the map (trajectory,
//! keyframes, the run's camera, the sequence's ground truth and class names, an `xgs query`
//! relevance). Here, above the run's files, rather than in [`crate::view`], which only turns
//! a map into the viewer's bytes and pages.

use std::path::{Path, PathBuf};

use super::run_files::{KEYFRAMES_NAME, METRICS_NAME, TRAJECTORY_NAME, read_keyframes};
use crate::io::npy::read_npy_f32;
use crate::io::trajectory::Trajectory;
use crate::map::{MapData, read_map, read_ply};
use crate::view::{CameraMeta, SceneParts, ViewScene, build_scene, report_cap};
use crate::{Error, Result};

/// What `PATH` of `xgs view` is.
#[derive(Clone, Debug, PartialEq)]
pub enum ViewSource {
    /// A run folder (`map/`, `trajectory.txt`, …).
    Run(PathBuf),
    /// A map folder (`map.json`, `map.ply`).
    MapFolder(PathBuf),
    /// A PLY file (xgs's or another 3DGS tool's).
    Ply(PathBuf),
}

impl ViewSource {
    /// Tells a run folder, a map folder and a PLY file apart.
    pub fn detect(path: &Path) -> Result<ViewSource> {
        if path.is_file() {
            return Ok(ViewSource::Ply(path.to_path_buf()));
        }
        if !path.is_dir() {
            return Err(Error::missing(path, "no such file or folder"));
        }
        if path.join("map").join(crate::map::PLY_NAME).is_file() {
            Ok(ViewSource::Run(path.to_path_buf()))
        } else if path.join(crate::map::PLY_NAME).is_file() {
            Ok(ViewSource::MapFolder(path.to_path_buf()))
        } else {
            Err(Error::missing(
                path,
                "neither a run folder (map/map.ply) nor a map folder (map.ply): nothing to view",
            ))
        }
    }

    /// The folder whose files may be served beside the viewer.
    pub fn root(&self) -> PathBuf {
        match self {
            ViewSource::Run(p) | ViewSource::MapFolder(p) => p.clone(),
            ViewSource::Ply(p) => p
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .map_or_else(|| PathBuf::from("."), Path::to_path_buf),
        }
    }
}

fn read_map_folder(dir: &Path) -> Result<MapData> {
    if dir.join(crate::map::MANIFEST_NAME).is_file() {
        read_map(dir)
    } else {
        read_ply(&dir.join(crate::map::PLY_NAME))
    }
}

/// `xgs query`'s relevance beside a map (`MAP/query/relevance.npy`), if it is there and fits.
fn read_relevance(map_dir: &Path, n: usize) -> Result<Option<Vec<f32>>> {
    let p = map_dir.join("query").join("relevance.npy");
    if !p.is_file() {
        return Ok(None);
    }
    let (rows, cols, v) = read_npy_f32(&p)?;
    if rows != n || cols != 1 {
        return Err(Error::mismatch(
            &p,
            format!("{rows}×{cols} relevance values for a map of {n} Gaussians"),
        ));
    }
    Ok(Some(v))
}

/// The `classes` of a `semantic/classes.json` (empty when absent or unreadable: the legend is
/// a nicety, not a reason to refuse the map).
fn read_class_names(path: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Vec::new();
    };
    serde_json::from_str::<serde_json::Value>(&text)
        .ok()
        .and_then(|v| {
            v.get("classes")?
                .as_array()?
                .iter()
                .map(|c| c.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default()
}

/// The ground truth and class names of a run's sequence, when its folder is still where
/// `metrics.json` says and holds them (a TUM-style `groundtruth.txt`, `semantic/classes.json`).
fn sequence_extras(run: &Path) -> (Option<Trajectory>, Vec<String>, Option<CameraMeta>) {
    let Ok(m) = super::run_files::read_metrics(&run.join(METRICS_NAME)) else {
        return (None, Vec::new(), None);
    };
    let camera = m.camera.as_ref().map(CameraMeta::from);
    let Some(info) = m.run else {
        return (None, Vec::new(), camera);
    };
    let mut seq = PathBuf::from(&info.sequence);
    if seq.is_relative() && !seq.exists() {
        seq = run.join(&info.sequence);
    }
    let gt = Trajectory::read_tum(&seq.join("groundtruth.txt")).ok();
    let classes = read_class_names(&seq.join("semantic").join("classes.json"));
    (gt, classes, camera)
}

/// How many Gaussians a scene may hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cap {
    /// Every drawable one (`xgs view`: the browser gets them chunk by chunk).
    All,
    /// The report's: [`report_cap`].
    Report,
    /// At most this many.
    Max(usize),
}

impl Cap {
    fn of(self, map: &MapData) -> usize {
        match self {
            Cap::All => usize::MAX,
            Cap::Report => report_cap(map),
            Cap::Max(n) => n,
        }
    }
}

/// Reads what `source` points at into a scene. A PLY that does not parse is an error naming
/// it; a run folder's optional files (trajectory, keyframes, metrics) are read when present.
pub fn load_scene(source: &ViewSource, cap: Cap) -> Result<ViewScene> {
    load_scene_with(source, cap, None)
}

/// [`load_scene`] with the ground truth given (the report has it in memory, whatever the
/// sequence's layout) rather than looked for beside the sequence.
pub fn load_scene_with(
    source: &ViewSource,
    cap: Cap,
    ground_truth: Option<Trajectory>,
) -> Result<ViewScene> {
    let (map, mut parts) = match source {
        ViewSource::Ply(p) => (read_ply(p)?, SceneParts::default()),
        ViewSource::MapFolder(d) => (read_map_folder(d)?, SceneParts::default()),
        ViewSource::Run(d) => {
            let map = read_map_folder(&d.join("map"))?;
            let opt = |name: &str| Some(d.join(name)).filter(|p| p.is_file());
            let trajectory = opt(TRAJECTORY_NAME)
                .map(|p| Trajectory::read_tum(&p))
                .transpose()?;
            let keyframes = opt(KEYFRAMES_NAME)
                .map(|p| read_keyframes(&p))
                .transpose()?
                .unwrap_or_default()
                .into_iter()
                .map(|k| (k.frame, k.pose))
                .collect();
            let (ground_truth, classes, camera) = sequence_extras(d);
            let parts = SceneParts {
                trajectory,
                ground_truth,
                keyframes,
                camera,
                classes,
                ..SceneParts::default()
            };
            (map, parts)
        }
    };
    let map_dir = match source {
        ViewSource::Run(d) => Some(d.join("map")),
        ViewSource::MapFolder(d) => Some(d.clone()),
        ViewSource::Ply(_) => None,
    };
    if let Some(d) = map_dir {
        parts.relevance = read_relevance(&d, map.gaussians.len())?;
    }
    parts.title = match source {
        ViewSource::Run(p) | ViewSource::MapFolder(p) | ViewSource::Ply(p) => {
            p.display().to_string()
        }
    };
    if ground_truth.is_some() {
        parts.ground_truth = ground_truth;
    }
    parts.max_gaussians = cap.of(&map);
    Ok(build_scene(&map, parts))
}
