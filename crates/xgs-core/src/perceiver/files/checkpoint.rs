//! Checkpoints for `xgs run --resume DIR`: everything a killed run needs to continue, in
//! `DIR/checkpoint/`.
//!
//! The folder holds the map (`map/`, the standard map format), `trajectory.txt` (TUM, frames
//! tracked so far), `keyframes.txt` (every keyframe so far), `touched.bin` (the window's
//! per-Gaussian touched counts, so covisibility works right after resuming) and `state.json`
//! (format version, frame to resume from, config hash, the run's source — sequence, stride,
//! frame limit, prior folder — the tracker's recent losses, the window, the metrics so far).
//! With semantics, the map carries the logits, the codebook and the supervision counts (the map
//! format's own files), and `semantic/` the rest of the semantic phase's state: `counts.npy`
//! (the EMA cluster sizes N, 1×L), `sums.npy` (the EMA sums M, L×D) and `reservoir.npy` (R×D).
//! It is written into `checkpoint.tmp/` and swapped in by renames, so `checkpoint/` is always
//! a complete checkpoint; a crash between the two renames leaves `checkpoint.old/`, which
//! [`read_checkpoint`] falls back to.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::metrics::Metrics;
use super::run_files::{KeyframeRecord, keyframes_to_string, read_keyframes};
use crate::io::trajectory::Trajectory;
use crate::io::write_atomic;
use crate::map::{MapData, read_map, write_map};
use crate::perceiver::config::{KeyframeConfig, SlamConfig};
use crate::perceiver::frame::keyframes::{Keyframe, KeyframeWindow};
use crate::se3::Pose;
use crate::{Error, Result};

/// The `state.json` version this build writes and reads.
pub const CHECKPOINT_VERSION: u32 = 2;
/// The checkpoint's folder inside the output folder.
pub const CHECKPOINT_DIR: &str = "checkpoint";
const TMP_DIR: &str = "checkpoint.tmp";
const OLD_DIR: &str = "checkpoint.old";
const STATE: &str = "state.json";
const MAP: &str = "map";
const TRAJ: &str = "trajectory.txt";
const KFS: &str = "keyframes.txt";
const TOUCHED: &str = "touched.bin";
const SEMANTIC: &str = "semantic";

/// A resumable run state.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// The map at the checkpoint.
    pub map: MapData,
    /// Poses of frames `0..next_frame` that were tracked.
    pub trajectory: Trajectory,
    /// Window keyframes, newest first, with their touched counts.
    pub window: Vec<Keyframe>,
    /// Every keyframe so far, in insertion order.
    pub keyframes: Vec<KeyframeRecord>,
    /// The first frame the resumed run processes.
    pub next_frame: usize,
    /// [`SlamConfig::hash_hex`] of the config the run used.
    pub config_hash: String,
    /// What the run read; a resume must read the same.
    pub source: RunSource,
    /// The tracker's recent final losses (its divergence test's history), oldest first.
    pub tracking_losses: Vec<f32>,
    /// Metrics so far (timers, lost frames).
    pub metrics: Metrics,
    /// The semantic phase's state beyond the map's logits and codebook, when semantics ran.
    pub semantic: Option<SemanticCheckpoint>,
}

/// The semantic phase's EMA state and reservoir (the map holds logits, codebook, supervision).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SemanticCheckpoint {
    /// EMA cluster sizes N, `L`.
    pub counts: Vec<f32>,
    /// EMA sums M, `L × D`.
    pub sums: Vec<f32>,
    /// Recent features for dead-code restarts, `R × D`.
    pub reservoir: Vec<f32>,
}

fn write_semantic(dir: &Path, map: &MapData, s: &SemanticCheckpoint) -> Result<()> {
    let dim = map.semantic.as_ref().map(|m| m.dim).ok_or_else(|| {
        Error::Invariant("a semantic checkpoint of a map without semantics".into())
    })?;
    let l = s.counts.len();
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    crate::io::npy::write_npy_f32(&dir.join("counts.npy"), &s.counts, 1, l)?;
    crate::io::npy::write_npy_f32(&dir.join("sums.npy"), &s.sums, l, dim)?;
    let r = s.reservoir.len() / dim.max(1);
    crate::io::npy::write_npy_f32(&dir.join("reservoir.npy"), &s.reservoir, r, dim)
}

fn read_semantic(dir: &Path, map: &MapData) -> Result<Option<SemanticCheckpoint>> {
    if !dir.is_dir() {
        return Ok(None);
    }
    let Some(sem) = &map.semantic else {
        return Err(Error::mismatch(
            dir,
            "semantic state for a map without semantics",
        ));
    };
    let l = map.gaussians.channels as usize;
    let read = |name: &str, rows: Option<usize>| -> Result<Vec<f32>> {
        let p = dir.join(name);
        let (r, c, v) = crate::io::npy::read_npy_f32(&p)?;
        let want_cols = if name == "counts.npy" { l } else { sem.dim };
        if c != want_cols || rows.is_some_and(|n| n != r) || v.iter().any(|x| !x.is_finite()) {
            return Err(Error::mismatch(
                &p,
                format!(
                    "{r}×{c}, need {}×{want_cols} finite values",
                    rows.map_or("R".into(), |n| n.to_string())
                ),
            ));
        }
        Ok(v)
    };
    Ok(Some(SemanticCheckpoint {
        counts: read("counts.npy", Some(1))?,
        sums: read("sums.npy", Some(l))?,
        reservoir: read("reservoir.npy", None)?,
    }))
}

/// Where a run's frames come from, as far as a resume must match it: a different sequence,
/// stride, frame limit or prior would silently mix two runs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSource {
    /// The sequence as given (made absolute when possible); `None` for the built-in scene.
    pub sequence: Option<String>,
    /// Frames the sequence reports up front (after stride and the frame limit), when known.
    pub frames: Option<usize>,
    /// The reader's stride.
    pub stride: usize,
    /// The reader's frame limit.
    pub max_frames: Option<usize>,
    /// The prior folder the reader attaches (`None`: no prior folder).
    pub prior_dir: Option<String>,
    /// The simulated-prior settings (`--simulate-prior`), if any.
    pub simulated_prior: Option<String>,
}

impl RunSource {
    /// The source of `path` opened with `opts` (the prior folder resolved as the readers do:
    /// `opts.prior_dir`, else `prior/` beside the sequence when it exists).
    pub fn new(path: &Path, opts: &crate::io::OpenOptions) -> RunSource {
        let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
        let root = if abs.is_file() {
            abs.parent().map(Path::to_path_buf).unwrap_or_default()
        } else {
            abs.clone()
        };
        let prior_dir = if !opts.load_priors {
            None
        } else if let Some(d) = &opts.prior_dir {
            Some(std::path::absolute(d).unwrap_or_else(|_| d.clone()))
        } else {
            Some(root.join("prior")).filter(|d| d.is_dir())
        };
        RunSource {
            sequence: Some(abs.display().to_string()),
            frames: None,
            stride: opts.stride,
            max_frames: opts.max_frames,
            prior_dir: prior_dir.map(|d| d.display().to_string()),
            simulated_prior: None,
        }
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WindowEntry {
    frame: usize,
    stamp: f64,
    /// `tx ty tz qx qy qz qw`, camera-to-world (TUM order).
    pose: [f64; 7],
    touched: usize,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct State {
    format_version: u32,
    next_frame: usize,
    config_hash: String,
    source: RunSource,
    tracking_losses: Vec<f32>,
    trajectory_len: usize,
    window: Vec<WindowEntry>,
    metrics: Metrics,
    created_by: String,
}

fn pose_to_array(p: &Pose) -> [f64; 7] {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    [t.x, t.y, t.z, q.i, q.j, q.k, q.w]
}

fn pose_from_array(a: &[f64; 7], path: &Path) -> Result<Pose> {
    let q = nalgebra::Quaternion::new(a[6], a[3], a[4], a[5]);
    if a.iter().any(|x| !x.is_finite()) || q.norm() <= 1e-6 {
        return Err(Error::invalid(path, format!("bad window pose {a:?}")));
    }
    Ok(Pose::from_parts(
        nalgebra::Translation3::new(a[0], a[1], a[2]),
        nalgebra::UnitQuaternion::from_quaternion(q),
    ))
}

impl Checkpoint {
    /// Rebuilds the keyframe window under `cfg`.
    pub fn keyframe_window(&self, cfg: &KeyframeConfig) -> KeyframeWindow {
        let history = self.keyframes.iter().map(|k| k.frame).collect();
        KeyframeWindow::restore(cfg, self.window.clone(), history)
    }

    /// Errors ([`Error::Mismatch`] naming `state.json`) when `cfg` is not the config the
    /// checkpoint was written under.
    pub fn check_config(&self, dir: &Path, cfg: &SlamConfig) -> Result<()> {
        let h = cfg.hash_hex();
        if h == self.config_hash {
            Ok(())
        } else {
            Err(Error::mismatch(
                dir.join(CHECKPOINT_DIR).join(STATE),
                format!(
                    "written under config {}, resuming with {h}",
                    self.config_hash
                ),
            ))
        }
    }

    /// Errors ([`Error::Mismatch`] naming `state.json` and the first difference) when `source`
    /// is not what the checkpointed run read.
    pub fn check_source(&self, dir: &Path, source: &RunSource) -> Result<()> {
        let (a, b) = (&self.source, source);
        let differ = |what: &str, was: String, now: String| {
            Err(Error::mismatch(
                dir.join(CHECKPOINT_DIR).join(STATE),
                format!("the checkpointed run read {what} {was}, this one {now}"),
            ))
        };
        let show = |v: &Option<String>| v.clone().unwrap_or_else(|| "none".into());
        let count = |v: Option<usize>| v.map_or("all".into(), |n| n.to_string());
        if a.sequence != b.sequence {
            return differ("sequence", show(&a.sequence), show(&b.sequence));
        }
        if a.stride != b.stride {
            return differ("with stride", a.stride.to_string(), b.stride.to_string());
        }
        if a.max_frames != b.max_frames {
            return differ("max frames", count(a.max_frames), count(b.max_frames));
        }
        if a.frames != b.frames {
            return differ("a frame count of", count(a.frames), count(b.frames));
        }
        if a.prior_dir != b.prior_dir {
            return differ("prior folder", show(&a.prior_dir), show(&b.prior_dir));
        }
        if a.simulated_prior != b.simulated_prior {
            return differ(
                "simulated prior",
                show(&a.simulated_prior),
                show(&b.simulated_prior),
            );
        }
        Ok(())
    }
}

fn write_touched(path: &Path, window: &[Keyframe]) -> Result<()> {
    let mut b = Vec::new();
    for k in window {
        b.extend_from_slice(&(k.touched.len() as u64).to_le_bytes());
        for c in &k.touched {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    write_atomic(path, &b)
}

fn read_touched(path: &Path, lens: &[usize]) -> Result<Vec<Vec<u32>>> {
    let b = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let mut rest = b.as_slice();
    let mut out = Vec::with_capacity(lens.len());
    for (i, &want) in lens.iter().enumerate() {
        let bad = |d: String| Error::corrupt(path, format!("keyframe {i}: {d}"));
        let (head, tail) = rest
            .split_first_chunk::<8>()
            .ok_or_else(|| bad("truncated length".into()))?;
        let n = u64::from_le_bytes(*head) as usize;
        if n != want {
            return Err(bad(format!("{n} counts, state.json says {want}")));
        }
        let bytes = n
            .checked_mul(4)
            .filter(|&m| m <= tail.len())
            .ok_or_else(|| bad("truncated counts".into()))?;
        let (data, tail) = tail.split_at(bytes);
        out.push(
            data.chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        );
        rest = tail;
    }
    if !rest.is_empty() {
        return Err(Error::corrupt(
            path,
            format!("{} trailing bytes", rest.len()),
        ));
    }
    Ok(out)
}

/// Writes `ck` to `dir/checkpoint/` (through `checkpoint.tmp/` and renames).
pub fn write_checkpoint(dir: &Path, ck: &Checkpoint) -> Result<()> {
    let tmp = dir.join(TMP_DIR);
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
    write_map(&tmp.join(MAP), &ck.map)?;
    let traj_path = tmp.join(TRAJ);
    write_atomic(&traj_path, ck.trajectory.to_tum_string().as_bytes())?;
    write_atomic(
        &tmp.join(KFS),
        keyframes_to_string(&ck.keyframes).as_bytes(),
    )?;
    write_touched(&tmp.join(TOUCHED), &ck.window)?;
    if let Some(sem) = &ck.semantic {
        write_semantic(&tmp.join(SEMANTIC), &ck.map, sem)?;
    }
    let state = State {
        format_version: CHECKPOINT_VERSION,
        next_frame: ck.next_frame,
        config_hash: ck.config_hash.clone(),
        source: ck.source.clone(),
        tracking_losses: ck
            .tracking_losses
            .iter()
            .copied()
            .filter(|l| l.is_finite())
            .collect(),
        trajectory_len: ck.trajectory.len(),
        window: ck
            .window
            .iter()
            .map(|k| WindowEntry {
                frame: k.frame,
                stamp: k.stamp,
                pose: pose_to_array(&k.pose),
                touched: k.touched.len(),
            })
            .collect(),
        metrics: ck.metrics.sanitized(),
        created_by: format!("xgs {}", env!("CARGO_PKG_VERSION")),
    };
    let json =
        serde_json::to_string_pretty(&state).map_err(|e| Error::serde(tmp.join(STATE), e))?;
    // state.json last: a folder with it is complete.
    write_atomic(&tmp.join(STATE), json.as_bytes())?;

    let (cur, old) = (dir.join(CHECKPOINT_DIR), dir.join(OLD_DIR));
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(|e| Error::io(&old, e))?;
    }
    if cur.exists() {
        std::fs::rename(&cur, &old).map_err(|e| Error::io(&cur, e))?;
    }
    std::fs::rename(&tmp, &cur).map_err(|e| Error::io(&cur, e))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(|e| Error::io(&old, e))?;
    }
    Ok(())
}

/// The checkpoint folder `read_checkpoint` would read, if any.
pub fn checkpoint_path(dir: &Path) -> Option<PathBuf> {
    [CHECKPOINT_DIR, OLD_DIR]
        .iter()
        .map(|n| dir.join(n))
        .find(|p| p.join(STATE).is_file())
}

/// Reads and validates the checkpoint in `dir` (the run's output folder).
pub fn read_checkpoint(dir: &Path) -> Result<Checkpoint> {
    let ck = checkpoint_path(dir).unwrap_or_else(|| dir.join(CHECKPOINT_DIR));
    let state_path = ck.join(STATE);
    let text = std::fs::read_to_string(&state_path).map_err(|e| Error::io(&state_path, e))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| Error::corrupt(&state_path, e.to_string()))?;
    match value.get("format_version").and_then(|v| v.as_u64()) {
        Some(v) if v == CHECKPOINT_VERSION as u64 => {}
        Some(v) => {
            return Err(Error::invalid(
                &state_path,
                format!("checkpoint format version {v}; this build reads {CHECKPOINT_VERSION}"),
            ));
        }
        None => return Err(Error::corrupt(&state_path, "no format_version")),
    }
    let state: State =
        serde_json::from_value(value).map_err(|e| Error::corrupt(&state_path, e.to_string()))?;

    let map = read_map(&ck.join(MAP))?;
    let traj_path = ck.join(TRAJ);
    let traj_text = std::fs::read_to_string(&traj_path).map_err(|e| Error::io(&traj_path, e))?;
    let trajectory = if state.trajectory_len == 0 {
        Trajectory::default()
    } else {
        Trajectory::parse_tum(&traj_text, &traj_path)?
    };
    if trajectory.len() != state.trajectory_len {
        return Err(Error::mismatch(
            &traj_path,
            format!(
                "{} poses, state.json says {}",
                trajectory.len(),
                state.trajectory_len
            ),
        ));
    }
    let keyframes = read_keyframes(&ck.join(KFS))?;
    let lens: Vec<usize> = state.window.iter().map(|w| w.touched).collect();
    let touched = read_touched(&ck.join(TOUCHED), &lens)?;
    let mut window = Vec::with_capacity(state.window.len());
    for (w, t) in state.window.iter().zip(touched) {
        window.push(Keyframe {
            frame: w.frame,
            stamp: w.stamp,
            pose: pose_from_array(&w.pose, &state_path)?,
            touched: t,
        });
    }
    let semantic = read_semantic(&ck.join(SEMANTIC), &map)?;
    Ok(Checkpoint {
        semantic,
        map,
        trajectory,
        window,
        keyframes,
        next_frame: state.next_frame,
        config_hash: state.config_hash,
        source: state.source,
        tracking_losses: state.tracking_losses,
        metrics: state.metrics,
    })
}
