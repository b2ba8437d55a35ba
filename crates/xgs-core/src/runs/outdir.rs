//! The output folder policy of a whole run (`xgs run --out`, Python's `xgs.run` and
//! `Perceiver.save`): a folder holding an earlier run is refused unless `force` (which removes
//! only what xgs writes there) or `resume`; a folder that cannot be made or written is
//! reported in words before any work. Callers name their own flags in the messages
//! ([`Spelling`]).

use std::io::ErrorKind;
use std::path::{Path, PathBuf};

use crate::perceiver::files::checkpoint::CHECKPOINT_DIR;
use crate::perceiver::files::run_files::{
    KEYFRAMES_NAME, METRICS_NAME, REPORT_NAME, TRAJECTORY_NAME,
};
use crate::perceiver::online::run::MAP_DIR;

/// Where a run renders the built-in scene when no sequence is given (input, not a result:
/// kept by `force` and not counted as an earlier run).
pub const SYNTHETIC_INPUT: &str = "synthetic-input";

/// Everything a run writes into its output folder; `force` removes these and nothing else.
pub const WRITTEN: [&str; 7] = [
    TRAJECTORY_NAME,
    KEYFRAMES_NAME,
    METRICS_NAME,
    REPORT_NAME,
    MAP_DIR,
    "renders",
    CHECKPOINT_DIR,
];

/// How the caller spells its options in messages.
#[derive(Clone, Copy, Debug)]
pub struct Spelling {
    /// The output folder option (`--out`).
    pub out: &'static str,
    /// The option that replaces an earlier run (`--force`).
    pub force: &'static str,
    /// The option that continues one (`--resume`).
    pub resume: &'static str,
}

impl Spelling {
    /// The command line's flags.
    pub const CLI: Spelling = Spelling {
        out: "--out",
        force: "--force",
        resume: "--resume",
    };
    /// Python's keyword arguments.
    pub const PYTHON: Spelling = Spelling {
        out: "out",
        force: "force=True",
        resume: "resume=True",
    };
}

/// Why an output folder cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum OutDirError {
    /// A file stands where the folder (or one of its parents) should be.
    #[error("{0}")]
    FileInTheWay(String),
    /// `resume` without a checkpoint in the folder.
    #[error("{0}")]
    NoCheckpoint(String),
    /// The folder holds an earlier run (or anything else) and neither `force` nor `resume`.
    #[error("{0}")]
    InUse(String),
    /// `force` and `resume` together.
    #[error("{0}")]
    Conflict(String),
    /// The folder cannot be made, read, cleared or written.
    #[error("{0}")]
    Io(String),
    /// Writing the built-in scene into the folder failed.
    #[error("writing the synthetic scene to {}: {source}", dir.display())]
    Scene {
        /// `OUT/synthetic-input`.
        dir: PathBuf,
        /// What failed.
        source: crate::Error,
    },
}

/// An I/O error in words, without the "(os error N)" tail.
pub fn reason(e: &std::io::Error) -> String {
    match e.kind() {
        ErrorKind::PermissionDenied => "permission denied".into(),
        ErrorKind::NotFound => "no such file or folder (the parent cannot hold new folders)".into(),
        ErrorKind::ReadOnlyFilesystem => "read-only file system".into(),
        ErrorKind::StorageFull => "no space left on the device".into(),
        k => k.to_string(),
    }
}

/// Checks (and creates) the output folder; with `force`, removes an earlier run's outputs.
pub fn prepare(out: &Path, force: bool, resume: bool, say: Spelling) -> Result<(), OutDirError> {
    let shown = out.display();
    if force && resume {
        return Err(OutDirError::Conflict(format!(
            "{} and {} exclude each other",
            say.force, say.resume
        )));
    }
    if let Some(f) = out.ancestors().find(|a| a.exists() && !a.is_dir()) {
        return Err(OutDirError::FileInTheWay(if f == out {
            format!("{} {shown}: {shown} is a file, not a folder", say.out)
        } else {
            format!(
                "cannot create output folder {shown}: {} is a file",
                f.display()
            )
        }));
    }
    if resume {
        let state = out.join(CHECKPOINT_DIR);
        if !state.is_dir() {
            return Err(OutDirError::NoCheckpoint(format!(
                "{r}: there is no checkpoint to resume in {shown} (no {} folder); run without {r} to start afresh",
                state.display(),
                r = say.resume
            )));
        }
        return check_writable(out);
    }
    if !out.exists() {
        std::fs::create_dir_all(out).map_err(|e| {
            OutDirError::Io(format!(
                "cannot create output folder {shown}: {}",
                reason(&e)
            ))
        })?;
        return check_writable(out);
    }
    let mut entries: Vec<String> = std::fs::read_dir(out)
        .map_err(|e| OutDirError::Io(format!("cannot read output folder {shown}: {}", reason(&e))))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != SYNTHETIC_INPUT)
        .collect();
    if !entries.is_empty() {
        if !force {
            entries.sort();
            let more = if entries.len() > 4 { ", …" } else { "" };
            entries.truncate(4);
            return Err(OutDirError::InUse(format!(
                "output folder {shown} is not empty ({}{more}): pass {} to replace an earlier run's outputs there, {} to continue a stopped run, or choose another {}",
                entries.join(", "),
                say.force,
                say.resume,
                say.out
            )));
        }
        for name in WRITTEN {
            let p = out.join(name);
            let r = if p.is_dir() {
                std::fs::remove_dir_all(&p)
            } else if p.exists() {
                std::fs::remove_file(&p)
            } else {
                Ok(())
            };
            r.map_err(|e| {
                OutDirError::Io(format!(
                    "{}: cannot remove {}: {}",
                    say.force,
                    p.display(),
                    reason(&e)
                ))
            })?;
        }
    }
    check_writable(out)
}

/// A folder that exists can still refuse files (read-only mount, permissions).
fn check_writable(out: &Path) -> Result<(), OutDirError> {
    let probe = out.join(".xgs-write-check");
    std::fs::write(&probe, b"").map_err(|e| {
        OutDirError::Io(format!(
            "cannot write into output folder {}: {}",
            out.display(),
            reason(&e)
        ))
    })?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Whether `out` holds a finished run: `metrics.json` not partial, the trajectory and
/// `map/map.json` written, no checkpoint left (batches skip such folders).
pub fn is_complete(out: &Path) -> bool {
    let partial = std::fs::read_to_string(out.join(METRICS_NAME))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .map(|m| m.get("partial").and_then(|p| p.as_bool()).unwrap_or(false));
    partial == Some(false)
        && out.join(TRAJECTORY_NAME).is_file()
        && out.join(MAP_DIR).join("map.json").is_file()
        && !out.join(CHECKPOINT_DIR).exists()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_earlier_runs_unless_force_and_force_keeps_other_files() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        prepare(&out, false, false, Spelling::CLI).unwrap();
        std::fs::write(out.join(REPORT_NAME), "old").unwrap();
        std::fs::write(out.join("mine.txt"), "keep").unwrap();
        let e = prepare(&out, false, false, Spelling::PYTHON).unwrap_err();
        assert!(matches!(e, OutDirError::InUse(_)), "{e}");
        assert!(e.to_string().contains("force=True"), "{e}");
        prepare(&out, true, false, Spelling::CLI).unwrap();
        assert!(!out.join(REPORT_NAME).exists() && out.join("mine.txt").exists());
        let e = prepare(&out, false, true, Spelling::CLI).unwrap_err();
        assert!(matches!(e, OutDirError::NoCheckpoint(_)), "{e}");
        assert!(e.to_string().starts_with("--resume: "), "{e}");
        let e = prepare(&out.join("mine.txt"), false, false, Spelling::CLI).unwrap_err();
        assert!(matches!(e, OutDirError::FileInTheWay(_)), "{e}");
        assert!(matches!(
            prepare(&out, true, true, Spelling::CLI),
            Err(OutDirError::Conflict(_))
        ));
        assert!(!is_complete(&out));
    }
}
