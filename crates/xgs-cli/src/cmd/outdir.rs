//! The `--out` folder policy of `xgs run`, checked before any work: a folder holding an earlier
//! run is refused unless `--force` (which removes only what xgs writes there) or `--resume`; a
//! folder that cannot be made or written is reported in words before the GPU is opened.

use std::io::ErrorKind;
use std::path::{Path, PathBuf};

use xgs_core::perceiver::run::MAP_DIR;
use xgs_core::slam::checkpoint::CHECKPOINT_DIR;
use xgs_core::slam::outputs::{KEYFRAMES_NAME, METRICS_NAME, REPORT_NAME, TRAJECTORY_NAME};

/// Where `xgs run` renders the built-in scene when no SEQ is given (input, not a result: kept
/// by `--force` and not counted as an earlier run).
pub const SYNTHETIC_INPUT: &str = "synthetic-input";

/// Everything a run writes into its output folder; `--force` removes these and nothing else.
pub const WRITTEN: [&str; 7] = [
    TRAJECTORY_NAME,
    KEYFRAMES_NAME,
    METRICS_NAME,
    REPORT_NAME,
    MAP_DIR,
    "renders",
    CHECKPOINT_DIR,
];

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

/// The first of `out` and its ancestors that exists and is not a folder.
fn file_in_the_way(out: &Path) -> Option<PathBuf> {
    out.ancestors()
        .find(|a| a.exists() && !a.is_dir())
        .map(Path::to_path_buf)
}

/// Checks (and creates) the output folder; with `force`, removes an earlier run's outputs.
pub fn prepare(out: &Path, force: bool, resume: bool) -> anyhow::Result<()> {
    let shown = out.display();
    if let Some(f) = file_in_the_way(out) {
        if f == out {
            anyhow::bail!("--out {shown}: {shown} is a file, not a folder");
        }
        anyhow::bail!(
            "cannot create output folder {shown}: {} is a file",
            f.display()
        );
    }
    if resume {
        let state = out.join(CHECKPOINT_DIR);
        if !state.is_dir() {
            anyhow::bail!(
                "--resume: there is no checkpoint to resume in {shown} (no {} folder); run without --resume to start afresh",
                state.display()
            );
        }
        return check_writable(out);
    }
    if !out.exists() {
        std::fs::create_dir_all(out)
            .map_err(|e| anyhow::anyhow!("cannot create output folder {shown}: {}", reason(&e)))?;
        return check_writable(out);
    }
    let entries: Vec<String> = std::fs::read_dir(out)
        .map_err(|e| anyhow::anyhow!("cannot read output folder {shown}: {}", reason(&e)))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != SYNTHETIC_INPUT)
        .collect();
    if !entries.is_empty() {
        if !force {
            let mut names = entries.clone();
            names.sort();
            names.truncate(4);
            anyhow::bail!(
                "output folder {shown} is not empty ({}{}): pass --force to replace an earlier run's outputs there, --resume to continue a stopped run, or choose another --out",
                names.join(", "),
                if entries.len() > 4 { ", …" } else { "" }
            );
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
                anyhow::anyhow!("--force: cannot remove {}: {}", p.display(), reason(&e))
            })?;
        }
    }
    check_writable(out)
}

/// A folder that exists can still refuse files (read-only mount, permissions).
fn check_writable(out: &Path) -> anyhow::Result<()> {
    let probe = out.join(".xgs-write-check");
    std::fs::write(&probe, b"").map_err(|e| {
        anyhow::anyhow!(
            "cannot write into output folder {}: {}",
            out.display(),
            reason(&e)
        )
    })?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}
