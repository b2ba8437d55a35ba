//! Opening a sequence without being told its layout: look at what the folder holds, pick the
//! reader, and pass it the shared [`OpenOptions`].

use std::path::Path;

use crate::io::camera_toml::FILE_NAME as CAMERA_TOML;
use crate::io::options::OpenOptions;
use crate::io::{Layout, Sequence, generic, replica, scannet, tum};
use crate::{Error, Result};

/// Which layout `path` holds, checked in this order: a `.mcap` file or a folder with exactly one;
/// TUM (`rgb.txt`); Replica (`results/` + `traj.txt`); ScanNet (`color/` + `intrinsic/`);
/// generic (`camera.toml`).
pub fn detect_layout(path: &Path) -> Result<Layout> {
    let is_mcap = |p: &Path| {
        p.extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
    };
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_file() {
        return if is_mcap(path) {
            Ok(Layout::Mcap)
        } else {
            Err(Error::invalid(
                path,
                "a file that is not .mcap; expected a sequence folder or an .mcap file",
            ))
        };
    }
    if path.join("rgb.txt").is_file() {
        return Ok(Layout::Tum);
    }
    if path.join("results").is_dir() && path.join("traj.txt").is_file() {
        return Ok(Layout::Replica);
    }
    if path.join("color").is_dir() && path.join("intrinsic").is_dir() {
        return Ok(Layout::ScanNet);
    }
    let rd = std::fs::read_dir(path).map_err(|e| Error::io(path, e))?;
    let mcaps = rd
        .filter_map(|e| e.ok())
        .filter(|e| is_mcap(&e.path()))
        .count();
    if mcaps == 1 {
        return Ok(Layout::Mcap);
    }
    if path.join(CAMERA_TOML).is_file() {
        return Ok(Layout::Generic);
    }
    Err(Error::invalid(
        path,
        format!(
            "unknown layout: looked for rgb.txt (TUM), results/ + traj.txt (Replica), color/ + intrinsic/ \
             (ScanNet), one .mcap file (found {mcaps}), camera.toml (generic image folder)"
        ),
    ))
}

/// The .mcap file itself, or the one .mcap file inside a folder.
fn mcap_file(path: &Path) -> Result<std::path::PathBuf> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    let entries = std::fs::read_dir(path).map_err(|e| Error::io(path, e))?;
    let mut found: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    match found.len() {
        1 => Ok(found.remove(0)),
        n => Err(Error::invalid(
            path,
            format!("expected one .mcap file, found {n}"),
        )),
    }
}

/// Opens the sequence at `path` (a folder in any supported layout, or an `.mcap` file) with
/// default [`OpenOptions`]: every frame, priors and semantic inputs attached when the folder has
/// them. The front door for reading data; [`open_sequence`] takes options.
///
/// ```no_run
/// let mut seq = xgs_core::io::open("data/rgbd_dataset_freiburg1_xyz")?;
/// println!("{} at {}×{}", seq.layout(), seq.intrinsics().width, seq.intrinsics().height);
/// for frame in seq.by_ref().take(3) {
///     let frame = frame?;
///     println!("{:.3} s: {}", frame.timestamp, frame.source.display());
/// }
/// # Ok::<(), xgs_core::Error>(())
/// ```
pub fn open(path: impl AsRef<Path>) -> Result<Box<dyn Sequence>> {
    open_sequence(path.as_ref(), &OpenOptions::default())
}

/// Opens the sequence at `path` with the reader its layout calls for.
pub fn open_sequence(path: &Path, opts: &OpenOptions) -> Result<Box<dyn Sequence>> {
    opts.validate()?;
    Ok(match detect_layout(path)? {
        Layout::Tum => Box::new(tum::open(path, opts)?),
        Layout::Replica => Box::new(replica::open(path, opts)?),
        Layout::ScanNet => Box::new(scannet::open(path, opts)?),
        Layout::Generic => Box::new(generic::open(path, opts)?),
        // Unnamed topics are chosen automatically (the reader says which option to set when
        // that is ambiguous).
        Layout::Mcap => {
            let file = mcap_file(path)?;
            // Side inputs live beside the recording, as they do beside a folder layout.
            let root = if path.is_dir() {
                path.to_path_buf()
            } else {
                file.parent().map(Path::to_path_buf).unwrap_or_default()
            };
            let beside = |on: bool, name: &str| {
                let d = root.join(name);
                (on && d.is_dir()).then_some(d)
            };
            let prior_dir = match &opts.prior_dir {
                Some(d) if opts.load_priors => Some(d.clone()),
                _ => beside(opts.load_priors, "prior"),
            };
            let t = opts.mcap_topics.clone();
            Box::new(super::mcap::open_mcap(
                &file,
                &super::mcap::McapOptions {
                    rgb_topic: t.rgb_topic,
                    depth_topic: t.depth_topic,
                    camera_info_topic: t.camera_info_topic,
                    pose_topic: t.pose_topic,
                    tf_child_frame: t.tf_child_frame,
                    max_dt: opts.max_dt,
                    undistort: opts.undistort,
                    stride: opts.stride,
                    max_frames: opts.max_frames,
                    prior_dir,
                    semantic_dir: match &opts.semantic_dir {
                        Some(d) if opts.load_semantics => Some(d.clone()),
                        _ => beside(opts.load_semantics, "semantic"),
                    },
                },
            )?)
        }
        Layout::Synthetic => {
            return Err(Error::invalid(
                path,
                "synthetic scenes are not opened from a folder",
            ));
        }
    })
}
