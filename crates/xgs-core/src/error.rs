//! The one error type of xgs-core. Every variant that comes from user data names the file.

use std::path::{Path, PathBuf};

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file or folder that should exist does not.
    #[error("{}: not found{}", path.display(), fmt_detail(detail))]
    Missing { path: PathBuf, detail: String },
    /// A file exists but cannot be decoded (truncated, wrong format, bad syntax).
    #[error("{}: corrupt: {detail}", path.display())]
    Corrupt { path: PathBuf, detail: String },
    /// Sizes disagree (RGB vs depth, a table vs its header, …).
    #[error("{}: size mismatch: {detail}", path.display())]
    Mismatch { path: PathBuf, detail: String },
    /// Decodes, but the values are unusable (NaN, empty, unsorted, bad intrinsics, …).
    #[error("{}: invalid: {detail}", path.display())]
    Invalid { path: PathBuf, detail: String },
    /// An operating-system error reading or writing a file.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A bad configuration value (not tied to one file).
    #[error("config: {0}")]
    Config(String),
    /// The GPU failed (no adapter, a device loss, a readback).
    #[error("GPU: {0}")]
    Gpu(#[from] xgs_raster::GpuError),
}

fn fmt_detail(d: &str) -> String {
    if d.is_empty() {
        String::new()
    } else {
        format!(" ({d})")
    }
}

impl Error {
    pub fn missing(path: impl AsRef<Path>, detail: impl Into<String>) -> Self {
        Error::Missing {
            path: path.as_ref().to_path_buf(),
            detail: detail.into(),
        }
    }
    pub fn corrupt(path: impl AsRef<Path>, detail: impl Into<String>) -> Self {
        Error::Corrupt {
            path: path.as_ref().to_path_buf(),
            detail: detail.into(),
        }
    }
    pub fn mismatch(path: impl AsRef<Path>, detail: impl Into<String>) -> Self {
        Error::Mismatch {
            path: path.as_ref().to_path_buf(),
            detail: detail.into(),
        }
    }
    pub fn invalid(path: impl AsRef<Path>, detail: impl Into<String>) -> Self {
        Error::Invalid {
            path: path.as_ref().to_path_buf(),
            detail: detail.into(),
        }
    }
    /// Wraps an I/O error; a missing file becomes [`Error::Missing`].
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        if source.kind() == std::io::ErrorKind::NotFound {
            Error::missing(path, "")
        } else {
            Error::Io {
                path: path.as_ref().to_path_buf(),
                source,
            }
        }
    }
    /// The file the error is about, if any.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Error::Missing { path, .. }
            | Error::Corrupt { path, .. }
            | Error::Mismatch { path, .. }
            | Error::Invalid { path, .. }
            | Error::Io { path, .. } => Some(path),
            Error::Config(_) | Error::Gpu(_) => None,
        }
    }
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, then a rename, so a reader
/// never sees half a file and a failed write leaves no output.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}
