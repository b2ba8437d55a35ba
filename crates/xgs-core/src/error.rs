//! The one error type of xgs-core. Every variant that comes from user data names where the
//! problem is: a file, or a frame of the stream when the frame has no file of its own.

use std::fmt;
use std::path::{Path, PathBuf};

/// `Result` with xgs-core's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Where a problem in the input is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Source {
    /// A file or folder.
    File(PathBuf),
    /// A frame of the stream (0-based position), once it is decoded and its file is behind it.
    Frame(usize),
}

impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Source::File(p) => write!(f, "{}", p.display()),
            Source::Frame(i) => write!(f, "frame {i}"),
        }
    }
}

impl From<&Source> for Source {
    fn from(s: &Source) -> Self {
        s.clone()
    }
}

impl<P: AsRef<Path>> From<P> for Source {
    fn from(p: P) -> Self {
        Source::File(p.as_ref().to_path_buf())
    }
}

/// Everything that can go wrong in xgs-core.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file or folder that should exist does not.
    #[error("{at}: not found{}", fmt_detail(detail))]
    Missing {
        /// The missing file or folder.
        at: Source,
        /// What it was needed for, or empty.
        detail: String,
    },
    /// A file exists but cannot be decoded (truncated, wrong format, bad syntax).
    #[error("{at}: corrupt: {detail}")]
    Corrupt {
        /// The file.
        at: Source,
        /// What is wrong, with a line or byte position where there is one.
        detail: String,
    },
    /// Sizes disagree (RGB vs depth, a table vs its header, …).
    #[error("{at}: size mismatch: {detail}")]
    Mismatch {
        /// The file or frame.
        at: Source,
        /// Both sizes.
        detail: String,
    },
    /// Decodes, but the values are unusable (NaN, empty, unsorted, bad intrinsics, …).
    #[error("{at}: invalid: {detail}")]
    Invalid {
        /// The file or frame.
        at: Source,
        /// Which value and why.
        detail: String,
    },
    /// An operating-system error reading or writing a file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A bad configuration value or argument (not tied to one file).
    #[error("config: {0}")]
    Config(String),
    /// A value xgs writes could not be encoded as JSON (a bug: xgs's own types always encode).
    #[error("{}: cannot encode as JSON: {source}", path.display())]
    Serde {
        /// The file being written.
        path: PathBuf,
        /// serde_json's error.
        #[source]
        source: serde_json::Error,
    },
    /// xgs broke one of its own invariants (arrays of one map disagree, a keyframe it stored
    /// is gone): a bug in xgs, not a problem with the input.
    #[error("internal error (a bug in xgs, please report it): {0}")]
    Invariant(String),
    /// A worker thread (mapping, semantic targets) stopped before answering; the error it
    /// stopped with, if any, was returned or printed before this one.
    #[error("the {0} stopped unexpectedly")]
    Thread(String),
    /// A run stopped by an error at `frame` after writing a checkpoint and the outputs of the
    /// frames before it (`metrics.json` says `"partial": true`); `--resume` continues there.
    #[error("frame {frame}: {cause}; a checkpoint and the outputs of the {frame} frames before it (metrics.json says \"partial\": true) are in {}", out.display())]
    Stopped {
        /// The frame (0-based, in stream order) whose processing failed.
        frame: usize,
        /// The run's output folder.
        out: PathBuf,
        /// The error.
        cause: Box<Error>,
    },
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
    /// [`Error::Missing`] at a file (or a [`Source`]).
    pub fn missing(at: impl Into<Source>, detail: impl Into<String>) -> Self {
        Error::Missing {
            at: at.into(),
            detail: detail.into(),
        }
    }
    /// [`Error::Corrupt`] at a file (or a [`Source`]).
    pub fn corrupt(at: impl Into<Source>, detail: impl Into<String>) -> Self {
        Error::Corrupt {
            at: at.into(),
            detail: detail.into(),
        }
    }
    /// [`Error::Mismatch`] at a file or a frame.
    pub fn mismatch(at: impl Into<Source>, detail: impl Into<String>) -> Self {
        Error::Mismatch {
            at: at.into(),
            detail: detail.into(),
        }
    }
    /// [`Error::Invalid`] at a file or a frame.
    pub fn invalid(at: impl Into<Source>, detail: impl Into<String>) -> Self {
        Error::Invalid {
            at: at.into(),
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
    /// [`Error::Serde`] for the file being written at `path`.
    pub fn serde(path: impl AsRef<Path>, source: serde_json::Error) -> Self {
        Error::Serde {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }
    /// Where the error is, if it is about the input or a file.
    pub fn at(&self) -> Option<Source> {
        match self {
            Error::Missing { at, .. }
            | Error::Corrupt { at, .. }
            | Error::Mismatch { at, .. }
            | Error::Invalid { at, .. } => Some(at.clone()),
            Error::Io { path, .. } | Error::Serde { path, .. } => Some(Source::File(path.clone())),
            Error::Stopped { cause, .. } => cause.at(),
            Error::Config(_) | Error::Invariant(_) | Error::Thread(_) | Error::Gpu(_) => None,
        }
    }
    /// The file the error is about, if any (`None` for one about a frame).
    pub fn path(&self) -> Option<&Path> {
        match self {
            Error::Missing { at, .. }
            | Error::Corrupt { at, .. }
            | Error::Mismatch { at, .. }
            | Error::Invalid { at, .. } => match at {
                Source::File(p) => Some(p),
                Source::Frame(_) => None,
            },
            Error::Io { path, .. } | Error::Serde { path, .. } => Some(path),
            Error::Stopped { cause, .. } => cause.path(),
            Error::Config(_) | Error::Invariant(_) | Error::Thread(_) | Error::Gpu(_) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sources_name_a_file_or_a_frame() {
        let f = Error::invalid("seq/rgb/1.png", "NaN depth");
        assert_eq!(f.to_string(), "seq/rgb/1.png: invalid: NaN depth");
        assert_eq!(f.path(), Some(Path::new("seq/rgb/1.png")));
        let k = Error::mismatch(Source::Frame(12), "RGB 4×2, depth 8×2");
        assert_eq!(k.to_string(), "frame 12: size mismatch: RGB 4×2, depth 8×2");
        assert_eq!(k.at(), Some(Source::Frame(12)));
        assert_eq!(k.path(), None, "a frame is not a file");
        assert_eq!(
            Error::missing("a/b", "").to_string(),
            "a/b: not found",
            "no empty parentheses"
        );
    }

    #[test]
    fn new_variants_say_what_failed() {
        // JSON object keys must be strings: a map keyed by byte vectors cannot be encoded.
        let key = std::collections::HashMap::from([(vec![1u8], 0)]);
        let e = serde_json::to_string(&key).unwrap_err();
        let s = Error::serde("out/metrics.json", e);
        let msg = s.to_string();
        assert!(
            msg.starts_with("out/metrics.json: cannot encode as JSON: "),
            "{msg}"
        );
        assert!(
            std::error::Error::source(&s).is_some(),
            "keeps serde's error"
        );
        assert_eq!(s.path(), Some(Path::new("out/metrics.json")));

        let i = Error::Invariant("compact: 3 keep flags for 4 Gaussians".into());
        assert_eq!(
            i.to_string(),
            "internal error (a bug in xgs, please report it): compact: 3 keep flags for 4 Gaussians"
        );
        assert_eq!(i.at(), None);

        let t = Error::Thread("mapping thread".into());
        assert_eq!(t.to_string(), "the mapping thread stopped unexpectedly");
        assert_eq!(t.path(), None);
    }

    #[test]
    fn io_not_found_becomes_missing() {
        let e = Error::io("x.txt", std::io::Error::from(std::io::ErrorKind::NotFound));
        assert!(matches!(e, Error::Missing { .. }), "{e:?}");
        let e = Error::io(
            "x.txt",
            std::io::Error::from(std::io::ErrorKind::PermissionDenied),
        );
        assert!(matches!(e, Error::Io { .. }), "{e:?}");
        assert_eq!(e.path(), Some(Path::new("x.txt")));
    }
}
