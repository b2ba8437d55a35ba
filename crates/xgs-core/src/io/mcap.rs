//! MCAP (ROS 2) sequences: colour frames in stamp order with depth and ground truth
//! associated by nearest header stamp.
//!
//! Opening makes one streaming index pass (topics, stamps, poses, the first CameraInfo; no
//! pixels kept), chooses topics by schema and image encoding unless options name them, then a
//! background thread re-reads the file and decodes frames a little ahead of the consumer. An
//! ambiguous choice is an [`Error::Invalid`] that lists the candidates and names the option
//! to set. With plumb_bob distortion in CameraInfo, colour (bilinear) and depth (nearest) are
//! undistorted to the same camera matrix unless [`McapOptions::undistort`] is off. Ground
//! truth from TF takes the transform of one child frame as camera-to-world, without composing
//! a TF tree. Priors and semantic inputs come from folders named in the options, keyed by
//! [`frame_stem`] (the colour stamp), and go through the same undistortion as depth.

#[cfg(test)]
mod bad_input;
mod guard;
mod index;
mod options;
// Pixel decoders the fuzz targets drive directly; not an API.
#[doc(hidden)]
pub mod pixels;
mod select;
#[cfg(test)]
mod side_inputs_tests;
mod stream;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod undistort_tests;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, sync_channel};

pub use options::{McapOptions, McapTopics, frame_stem};

use index::{Kind, Source, TopicIndex};
use select::Selector;
use stream::{Planned, Worker};

use crate::camera::Intrinsics;
use crate::io::frame::{Frame, Layout, Sequence};
use crate::io::prior::{DEFAULT_PRIOR_DEPTH_SCALE, PriorSource};
use crate::io::semantic::SemanticSource;
use crate::{Error, Result};

/// The topics a sequence reads, for messages.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct McapSelection {
    /// Colour images.
    pub rgb: String,
    /// Depth images.
    pub depth: Option<String>,
    /// The camera.
    pub camera_info: String,
    /// Ground-truth poses.
    pub pose: Option<String>,
    /// The TF child frame of the camera, for TF ground truth.
    pub tf_child_frame: Option<String>,
}

/// Frames of an MCAP file, decoded lazily (see the module docs).
pub struct McapSequence {
    intrinsics: Intrinsics,
    selection: McapSelection,
    len: usize,
    rx: Receiver<Result<Frame>>,
    yielded: usize,
    done: bool,
    name: PathBuf,
}

/// Opens an MCAP file as a sequence.
pub fn open_mcap(path: &Path, opts: &McapOptions) -> Result<McapSequence> {
    McapSequence::open(Source::File(path.to_path_buf()), path, opts)
}

/// `(topic, schema name, message count)` of every topic with messages, sorted by topic.
pub fn list_topics(path: &Path) -> Result<Vec<(String, String, u64)>> {
    index::counts(&Source::File(path.to_path_buf()), path)
}

impl McapSequence {
    /// Reads an MCAP held in memory; `name` only names it in errors and frames.
    pub fn from_bytes(
        bytes: impl Into<Arc<[u8]>>,
        name: &Path,
        opts: &McapOptions,
    ) -> Result<McapSequence> {
        McapSequence::open(Source::Bytes(bytes.into()), name, opts)
    }

    /// The topics this sequence reads.
    pub fn selection(&self) -> &McapSelection {
        &self.selection
    }

    fn open(src: Source, name: &Path, opts: &McapOptions) -> Result<McapSequence> {
        if !(opts.max_dt.is_finite() && opts.max_dt >= 0.0) {
            return Err(Error::Config(format!(
                "mcap max_dt must be a non-negative number, got {}",
                opts.max_dt
            )));
        }
        if opts.stride == 0 {
            return Err(Error::Config("mcap stride must be at least 1".into()));
        }
        if opts.max_frames == Some(0) {
            return Err(Error::Config("mcap max_frames must be at least 1".into()));
        }
        let topics = index::build(&src, name)?;
        let sel = Selector {
            name,
            topics: &topics,
        };
        let rgb = sel.rgb(opts)?;
        let depth = sel.depth(opts)?;
        let info = sel.camera_info(opts, &rgb.topic)?;
        let (pose, child, track) = sel.ground_truth(opts)?;
        for t in [Some(rgb), depth, Some(info), pose].into_iter().flatten() {
            if let Some(e) = &t.error {
                return Err(Error::corrupt(name, format!("topic {}: {e}", t.topic)));
            }
        }
        let raw = intrinsics(name, info)?;
        let undistort = opts.undistort && raw.has_distortion();
        // The frames carry the camera they are delivered in.
        let intrinsics = if undistort { raw.pinhole() } else { raw };
        let plan: Vec<Planned> = rgb
            .images
            .iter()
            .map(|&(stamp, ordinal)| Planned {
                stamp,
                rgb: ordinal,
                depth: depth.and_then(|d| {
                    let i = stream::nearest(&d.images, stamp, opts.max_dt)?;
                    d.images.get(i).map(|&(_, o)| o)
                }),
                gt: track.and_then(|tr| stream::pose_at(tr, stamp, opts.max_dt)),
            })
            // Skipped frames are left out of the plan, so their messages are never held.
            .step_by(opts.stride)
            .take(opts.max_frames.unwrap_or(usize::MAX))
            .collect();
        let selection = McapSelection {
            rgb: rgb.topic.clone(),
            depth: depth.map(|d| d.topic.clone()),
            camera_info: info.topic.clone(),
            pose: pose.map(|p| p.topic.clone()),
            tf_child_frame: child,
        };
        let len = plan.len();
        let prior = match &opts.prior_dir {
            Some(d) => Some(PriorSource::at(d, DEFAULT_PRIOR_DEPTH_SCALE, opts.max_dt)?),
            None => None,
        };
        let semantic = match &opts.semantic_dir {
            Some(d) => Some(SemanticSource::at(d)?),
            None => None,
        };
        let worker = Worker {
            src,
            name: name.to_path_buf(),
            rgb_topic: rgb.topic.clone(),
            rgb_kind: rgb.kind,
            depth_topic: selection.depth.clone(),
            depth_kind: depth.map_or(Kind::Other, |d| d.kind),
            intrinsics: raw,
            undistort,
            plan,
            prior,
            semantic,
        };
        // Two frames of prefetch: decoding overlaps the consumer without holding much.
        let (tx, rx) = sync_channel(2);
        std::thread::Builder::new()
            .name("xgs-mcap".into())
            .spawn(move || worker.run(tx))
            .map_err(|e| Error::io(name, e))?;
        Ok(McapSequence {
            intrinsics,
            selection,
            len,
            rx,
            yielded: 0,
            done: false,
            name: name.to_path_buf(),
        })
    }
}

impl Iterator for McapSequence {
    type Item = Result<Frame>;

    fn next(&mut self) -> Option<Result<Frame>> {
        if self.done {
            return None;
        }
        match self.rx.recv() {
            Ok(item) => {
                self.yielded += 1;
                self.done = item.is_err() || self.yielded == self.len;
                Some(item)
            }
            Err(_) => {
                self.done = true;
                (self.yielded < self.len).then(|| {
                    Err(Error::corrupt(
                        &self.name,
                        format!(
                            "decoder stopped after {} of {} frames",
                            self.yielded, self.len
                        ),
                    ))
                })
            }
        }
    }
}

impl Sequence for McapSequence {
    fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }
    fn layout(&self) -> Layout {
        Layout::Mcap
    }
    fn len_hint(&self) -> Option<usize> {
        Some(self.len)
    }
}

fn intrinsics(name: &Path, info: &TopicIndex) -> Result<Intrinsics> {
    let ci = info.camera_info.as_ref().ok_or_else(|| {
        Error::invalid(
            name,
            format!("CameraInfo topic {} has no messages", info.topic),
        )
    })?;
    let k = ci.k;
    let (fx, fy, cx, cy) = (k[0], k[4], k[2], k[5]);
    if ![fx, fy, cx, cy].iter().all(|v| v.is_finite())
        || fx <= 0.0
        || fy <= 0.0
        || ci.width == 0
        || ci.height == 0
    {
        return Err(Error::invalid(
            name,
            format!(
                "{}: unusable CameraInfo (fx {fx}, fy {fy}, cx {cx}, cy {cy}, {}x{})",
                info.topic, ci.width, ci.height
            ),
        ));
    }
    let model = ci.distortion_model.as_str();
    let distortion = if ci.d.iter().all(|&v| v == 0.0) {
        None
    } else if ci.d.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(
            name,
            format!("{}: non-finite distortion", info.topic),
        ));
    } else if model == "plumb_bob"
        || (model == "rational_polynomial" && ci.d.iter().skip(5).all(|&v| v == 0.0))
    {
        let mut d = [0.0; 5];
        d.iter_mut().zip(&ci.d).for_each(|(o, &v)| *o = v);
        Some(d)
    } else {
        return Err(Error::invalid(
            name,
            format!(
                "{}: distortion model '{model}' with D = {:?} is not supported (plumb_bob only)",
                info.topic, ci.d
            ),
        ));
    };
    Ok(Intrinsics {
        fx,
        fy,
        cx,
        cy,
        width: ci.width,
        height: ci.height,
        distortion,
    })
}
