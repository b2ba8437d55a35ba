//! What every reader shares once it has listed its frames: decoding one frame (RGB, depth,
//! prior, semantics), checking sizes, undistorting, and streaming the list through the
//! prefetch worker with the stride / frame limit of [`OpenOptions`].

use std::path::{Path, PathBuf};

use crate::camera::{Intrinsics, Undistorter};
use crate::io::images::{read_depth_png, read_rgb};
use crate::io::options::OpenOptions;
use crate::io::prefetch::{Prefetch, Streamed};
use crate::io::prior::PriorSource;
use crate::io::semantic::SemanticSource;
use crate::io::{Frame, Layout};
use crate::se3::Pose;
use crate::{Error, Result};

/// One frame as listed by a reader, before anything is decoded.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameSpec {
    pub timestamp: f64,
    pub rgb: PathBuf,
    pub depth: Option<PathBuf>,
    pub gt_pose: Option<Pose>,
}

/// Decodes frames for one sequence.
pub struct FrameLoader {
    /// The camera of the (possibly resized) images as stored, distortion included.
    camera: Intrinsics,
    undistorter: Option<Undistorter>,
    depth_scale: f64,
    /// Resample RGB of this stored size to the camera size (ScanNet: colour is larger than
    /// depth); RGB of any other size is a mismatch, not silently resampled.
    resize_rgb_from: Option<(u32, u32)>,
    prior: Option<PriorSource>,
    semantic: Option<SemanticSource>,
}

impl FrameLoader {
    /// `camera_source` names where the intrinsics came from, for a validation error.
    /// `depth_scale` is the layout's value; the options' override wins over it.
    pub fn new(
        camera: Intrinsics,
        camera_source: &Path,
        depth_scale: f64,
        prior_depth_scale: f64,
        root: &Path,
        opts: &OpenOptions,
    ) -> Result<FrameLoader> {
        camera.validate(camera_source)?;
        let depth_scale = opts.depth_scale.unwrap_or(depth_scale);
        if !(depth_scale.is_finite() && depth_scale > 0.0) {
            return Err(Error::invalid(
                camera_source,
                format!("depth scale {depth_scale} (must be positive)"),
            ));
        }
        let undistorter = if opts.undistort && camera.has_distortion() {
            Some(Undistorter::new(&camera, camera_source)?)
        } else {
            None
        };
        let prior = if opts.load_priors {
            match &opts.prior_dir {
                Some(dir) => Some(PriorSource::at(dir, prior_depth_scale, opts.max_dt)?),
                None => PriorSource::open(root, prior_depth_scale, opts.max_dt)?,
            }
        } else {
            None
        };
        let semantic = match (&opts.semantic_dir, opts.load_semantics) {
            (_, false) => None,
            (Some(dir), true) => Some(SemanticSource::at(dir)?),
            (None, true) => SemanticSource::open(root),
        };
        Ok(FrameLoader {
            camera,
            undistorter,
            depth_scale,
            resize_rgb_from: None,
            prior,
            semantic,
        })
    }

    /// Resample each RGB image, stored at `from` (width, height), to the camera size first.
    pub fn with_rgb_resize(mut self, from: (u32, u32)) -> Self {
        self.resize_rgb_from = Some(from);
        self
    }

    /// The camera of the frames this loader produces (distortion removed when it undistorts).
    pub fn output_intrinsics(&self) -> Intrinsics {
        if self.undistorter.is_some() {
            self.camera.pinhole()
        } else {
            self.camera
        }
    }

    pub fn load(&self, index: usize, spec: &FrameSpec) -> Result<Frame> {
        let size = (self.camera.width, self.camera.height);
        let mut rgb = read_rgb(&spec.rgb)?;
        if let Some(from) = self.resize_rgb_from {
            if rgb.dimensions() != from {
                return Err(Error::mismatch(
                    &spec.rgb,
                    format!(
                        "RGB is {}×{}, expected {}×{}",
                        rgb.width(),
                        rgb.height(),
                        from.0,
                        from.1
                    ),
                ));
            }
            rgb = image::imageops::resize(
                &rgb,
                size.0,
                size.1,
                image::imageops::FilterType::Triangle,
            );
        }
        if rgb.dimensions() != size {
            return Err(Error::mismatch(
                &spec.rgb,
                format!(
                    "RGB is {}×{}, camera is {}×{}",
                    rgb.width(),
                    rgb.height(),
                    size.0,
                    size.1
                ),
            ));
        }
        let mut depth = match &spec.depth {
            Some(p) => {
                let d = read_depth_png(p, self.depth_scale)?;
                if (d.width, d.height) != size {
                    return Err(Error::mismatch(
                        p,
                        format!(
                            "depth is {}×{}, RGB is {}×{}",
                            d.width, d.height, size.0, size.1
                        ),
                    ));
                }
                Some(d)
            }
            None => None,
        };
        if let Some(u) = &self.undistorter {
            rgb = u.undistort_rgb(&rgb, &spec.rgb)?;
            if let (Some(d), Some(p)) = (depth.as_mut(), spec.depth.as_ref()) {
                *d = u.undistort_depth(d, p)?;
            }
        }
        let stem = spec
            .rgb
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let und = self.undistorter.as_ref();
        let prior = match &self.prior {
            Some(p) => p.load(&stem, spec.timestamp, size, und)?,
            None => None,
        };
        let semantic = match &self.semantic {
            Some(s) => s.load(&stem, size, und)?,
            None => None,
        };
        Ok(Frame {
            index,
            timestamp: spec.timestamp,
            rgb,
            depth,
            gt_pose: spec.gt_pose,
            prior,
            semantic,
            source: spec.rgb.clone(),
            observed: self.undistorter.as_ref().map(Undistorter::observed),
        })
    }
}

/// Streams `specs` (after stride and frame limit) through a prefetch worker. `Frame::index` is
/// the position in the resulting stream. An empty selection is an error naming `root`.
pub fn stream(
    specs: Vec<FrameSpec>,
    loader: FrameLoader,
    opts: &OpenOptions,
    layout: Layout,
    root: &Path,
) -> Result<Streamed> {
    opts.validate()?;
    let total = specs.len();
    let specs: Vec<FrameSpec> = specs
        .into_iter()
        .step_by(opts.stride)
        .take(opts.max_frames.unwrap_or(usize::MAX))
        .collect();
    if specs.is_empty() {
        return Err(Error::invalid(
            root,
            format!("no frames to read ({total} listed before stride/limit)"),
        ));
    }
    let len = specs.len();
    let intrinsics = loader.output_intrinsics();
    let root_owned = root.to_path_buf();
    let iter = specs
        .into_iter()
        .enumerate()
        .map(move |(i, s)| loader.load(i, &s));
    let frames = Prefetch::spawn(iter, opts.prefetch, move |msg| {
        Err(Error::corrupt(
            &root_owned,
            format!("reader panicked: {msg}"),
        ))
    });
    Ok(Streamed::new(frames, intrinsics, layout, len))
}

/// Sorted file names in `dir` whose extension (lower-cased) is one of `exts`.
pub fn list_files(dir: &Path, exts: &[&str]) -> Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut out = Vec::new();
    for entry in rd {
        let path = entry.map_err(|e| Error::io(dir, e))?.path();
        let ok = path.is_file()
            && path
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| exts.iter().any(|x| x.eq_ignore_ascii_case(e)));
        if ok {
            out.push(path);
        }
    }
    out.sort();
    Ok(out)
}
